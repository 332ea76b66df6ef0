// Orders of a study's trials per participant (study_order.hpp): Williams squares, seeded shuffles.
#include "posesynth/config/study_order.hpp"

#include <algorithm>
#include <charconv>

namespace posesynth::config {

std::vector<std::vector<size_t>> balancedLatinSquare(size_t n) {
    if (n == 0) return {};
    // First row 0, 1, n-1, 2, n-2, ...; row r adds r to every entry (mod n).
    std::vector<size_t> first;
    for (size_t low = 0, high = n - 1, j = 0; first.size() < n; ++j) {
        if (j == 0)
            first.push_back(low++);
        else if (j % 2 == 1)
            first.push_back(low++);
        else
            first.push_back(high--);
    }
    std::vector<std::vector<size_t>> rows;
    for (size_t r = 0; r < n; ++r) {
        std::vector<size_t> row;
        for (size_t c : first) row.push_back((c + r) % n);
        rows.push_back(std::move(row));
    }
    if (n % 2 == 1)
        for (size_t r = 0; r < n; ++r) rows.emplace_back(rows[r].rbegin(), rows[r].rend());
    return rows;
}

size_t latinRowFor(int64_t participant, size_t rows) {
    if (rows == 0) return 0;
    const int64_t m = int64_t(rows);
    return size_t((((participant - 1) % m) + m) % m);
}

namespace {
uint64_t splitmix64(uint64_t& state) {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
}  // namespace

uint64_t participantSeed(std::string_view participantId) {
    uint64_t h = 0xCBF29CE484222325ull;
    for (unsigned char c : participantId) h = (h ^ c) * 0x100000001B3ull;
    return splitmix64(h);
}

std::vector<size_t> seededPermutation(size_t n, uint64_t seed) {
    std::vector<size_t> out(n);
    for (size_t i = 0; i < n; ++i) out[i] = i;
    uint64_t state = seed;
    for (size_t i = n; i > 1; --i) {
        // Rejection sampling keeps every j equally likely.
        const uint64_t bound = uint64_t(i);
        const uint64_t limit = UINT64_MAX - UINT64_MAX % bound;
        uint64_t r = splitmix64(state);
        while (r >= limit) r = splitmix64(state);
        std::swap(out[i - 1], out[size_t(r % bound)]);
    }
    return out;
}

std::optional<int64_t> participantNumber(std::string_view participantId) {
    int64_t n = 0;
    const char* end = participantId.data() + participantId.size();
    const auto [ptr, ec] = std::from_chars(participantId.data(), end, n);
    if (participantId.empty() || ec != std::errc() || ptr != end || n < 1) return std::nullopt;
    return n;
}

namespace {

// The block's condition-trial slots refilled in `order` (indices into the block's trials).
void fill(const StudyBlock& block, size_t b, const std::vector<size_t>& order, StudyPlan& plan) {
    size_t next = 0;
    for (size_t i = 0; i < block.trials.size(); ++i) {
        const size_t pick = block.trials[i].kind == StudyTrial::Kind::Trial ? order[next++] : i;
        plan.trials.push_back({b, i, pick, &block.trials[pick], block.trials[pick].questionnaires});
    }
    if (!plan.trials.empty() && !block.trials.empty())
        for (const std::string& q : block.questionnaires) plan.trials.back().questionnaires.push_back(q);
}

std::vector<size_t> conditionSlots(const StudyBlock& block) {
    std::vector<size_t> slots;
    for (size_t i = 0; i < block.trials.size(); ++i)
        if (block.trials[i].kind == StudyTrial::Kind::Trial) slots.push_back(i);
    return slots;
}

}  // namespace

core::Result<StudyPlan> planStudy(const StudySpec& study, const std::string& participantId) {
    StudyPlan plan;
    if (study.ordering == StudySpec::Ordering::Latin) {
        const auto number = participantNumber(participantId);
        if (!number)
            return core::Result<StudyPlan>::failure(
                "ordering = \"latin\" needs a participant number (1, 2, ...), not '" + participantId + "'");
        const auto square = balancedLatinSquare(study.conditions.size());
        if (square.empty()) return core::Result<StudyPlan>::failure("ordering = \"latin\" needs conditions");
        plan.latinRow = latinRowFor(*number, square.size());
        plan.conditionOrder = square[plan.latinRow];
    }
    const uint64_t seed = participantSeed(participantId);
    for (size_t b = 0; b < study.blocks.size(); ++b) {
        const StudyBlock& block = study.blocks[b];
        const std::vector<size_t> slots = conditionSlots(block);
        std::vector<size_t> order = slots;
        if (study.ordering == StudySpec::Ordering::Random) {
            const std::vector<size_t> perm = seededPermutation(slots.size(), seed ^ (0x5851F42D4C957F2Dull * (b + 1)));
            for (size_t i = 0; i < slots.size(); ++i) order[i] = slots[perm[i]];
        } else if (study.ordering == StudySpec::Ordering::Latin) {
            order.clear();
            for (size_t c : plan.conditionOrder)
                for (size_t s : slots)
                    if (block.trials[s].condition == study.conditions[c].name) order.push_back(s);
            if (order.size() != slots.size())
                return core::Result<StudyPlan>::failure("block '" + block.name + "' does not fit the Latin square");
        }
        fill(block, b, order, plan);
    }
    return plan;
}

}  // namespace posesynth::config
