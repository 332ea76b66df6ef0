// Wire-format measurements on the default experiment's motion
// (config/experiments/coembodiment_weighted.toml: every Pose as `posesynth evaluate` computes it,
// user A replaying its headless clip, user B its recording):
//   - bytes per humanoid Pose on the wire (mean, max), each Pose in its own PoseFrame packet
//     (header and frame fields included) and all three in one packet, with acknowledgements
//     arriving 2 ticks late (each frame is a delta against the tick 2 before it);
//   - bytes per 3-point rig message (HMD and grips with controller inputs, from user A's clip);
//   - the live experiment (config/experiments/network/coembodiment_live.toml) as the server
//     computes it for two headless clients with tracked hands (live_motion.hpp): bytes per Pose
//     of the frame the server sends (all three Poses), acknowledgements 2 and 4 ticks late, against
//     the goal (<= 100 B on average), and per joint group how many joints change per Pose and
//     tick and how large their component differences are (what the joint code is fitted to);
//   - encode and decode time per Pose, and per live frame of three Poses (Google Benchmark).
//
//   ./build/tests/posesynth_net_bench                       (summary, then the timings)
//   ./build/tests/posesynth_net_bench --benchmark_filter=none   (summary only)

#include "../support/experiment_motion.hpp"
#include "live_motion.hpp"

#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <string>
#include <vector>

#ifndef POSESYNTH_SOURCE_DIR
#error "POSESYNTH_SOURCE_DIR must name the source root"
#endif

namespace {

using namespace posesynth;

constexpr double kSeconds = 20.0;  // of experiment time
constexpr size_t kAckDelay = 2;    // ticks

using Motion = test::ExperimentMotion;

const Motion& motion() {
    static const Motion m = test::experimentMotion(
        std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml", kSeconds);
    return m;
}

struct Sizes {
    size_t first = 0;  // the first (full) frame
    double meanAll = 0.0, meanDelta = 0.0;
    size_t maxDelta = 0;
    double meanFull = 0.0;  // every tick coded without a baseline
    size_t maxFull = 0;
};

// PoseFrame packets carrying the Poses `which`, acknowledgements kAckDelay ticks late.
Sizes measure(const Motion& m, const std::vector<size_t>& which) {
    std::vector<core::LayoutPtr> layouts;
    for (size_t i : which) layouts.push_back(m.ticks[0][i].layout);
    net::PoseFrameEncoder enc(layouts);
    net::PoseFrameDecoder dec(layouts);
    std::vector<core::Pose> got;
    for (size_t i : which) got.push_back(core::Pose::rest(m.ticks[0][i].layout));
    std::vector<core::Pose*> gotPtr;
    for (auto& p : got) gotPtr.push_back(&p);
    std::deque<std::optional<uint32_t>> acks(kAckDelay);
    Sizes s;
    size_t total = 0, deltas = 0, deltaTotal = 0, fullTotal = 0;
    std::vector<uint8_t> packet, full;
    for (size_t t = 0; t < m.ticks.size(); ++t) {
        std::vector<const core::Pose*> poses;
        for (size_t i : which) poses.push_back(&m.ticks[t][i]);
        enc.setFrame(static_cast<uint32_t>(t), poses);
        packet.clear();
        enc.encode({int64_t(t), int64_t(t)}, acks.front(), packet);
        acks.pop_front();
        full.clear();
        enc.encode({int64_t(t), int64_t(t)}, std::nullopt, full);
        net::PoseFrameInfo info;
        if (!dec.decode(packet, info, gotPtr)) std::abort();  // the tests cover this; never here
        acks.push_back(dec.newestTick());
        total += packet.size();
        fullTotal += full.size();
        s.maxFull = std::max(s.maxFull, full.size());
        if (t == 0) s.first = packet.size();
        if (info.baselineTick) {
            ++deltas;
            deltaTotal += packet.size();
            s.maxDelta = std::max(s.maxDelta, packet.size());
        }
    }
    s.meanAll = double(total) / double(m.ticks.size());
    s.meanDelta = deltas ? double(deltaTotal) / double(deltas) : 0.0;
    s.meanFull = double(fullTotal) / double(m.ticks.size());
    return s;
}

net::RigMessage rigMessage(const core::Rig& rig, size_t t) {
    net::RigMessage msg;
    msg.sequence = static_cast<uint32_t>(t);
    msg.sampleHostNs = 1'000'000'000'000 + int64_t(t) * 11'111'111;
    msg.displayHostNs = msg.sampleHostNs + 25'000'000;
    msg.poseAck = static_cast<uint32_t>(t > 2 ? t - 2 : 0);
    msg.rig = rig;
    // The clip has no controller inputs: give both controllers some, as a real user's would.
    const float phase = float(t) * 0.05f;
    for (size_t side = 0; side < 2; ++side) {
        core::ControllerInput& c = msg.rig.controllers[side];
        c.trigger = 0.5f + 0.5f * std::sin(phase + float(side));
        c.grip = 1.0f;
        c.thumbstickX = 0.3f * std::cos(phase);
        c.thumbstickY = -0.2f;
        c.primaryButton = (t / 30) % 2 == 0;
    }
    return msg;
}

void printSummary() {
    const Motion& m = motion();
    if (!m.error.empty()) {
        std::printf("motion: %s\n", m.error.c_str());
        return;
    }
    std::printf("PoseFrame sizes over %zu ticks (%.0f s at %.0f Hz) of the default experiment, acks %zu ticks late\n",
                m.ticks.size(), kSeconds, m.rate, kAckDelay);
    std::printf("%-24s %8s %10s %10s %9s %10s %9s\n", "packet", "first", "mean", "mean delta", "max delta", "mean full",
                "max full");
    auto row = [&](const std::string& name, const Sizes& s, double per) {
        std::printf("%-24s %8.1f %10.1f %10.1f %9.1f %10.1f %9.1f\n", name.c_str(), double(s.first) / per,
                    s.meanAll / per, s.meanDelta / per, double(s.maxDelta) / per, s.meanFull / per,
                    double(s.maxFull) / per);
    };
    std::vector<size_t> all;
    for (size_t i = 0; i < m.names.size(); ++i) {
        row("Pose '" + m.names[i] + "' alone", measure(m, {i}), 1.0);
        all.push_back(i);
    }
    row("all " + std::to_string(all.size()) + " in one, per Pose", measure(m, all), double(all.size()));

    size_t rigTotal = 0, rigMax = 0, rigMin = SIZE_MAX;
    std::vector<uint8_t> packet;
    for (size_t t = 0; t < m.firstUserRigs.size(); ++t) {
        packet.clear();
        net::encode(rigMessage(m.firstUserRigs[t], t), packet);
        rigTotal += packet.size();
        rigMax = std::max(rigMax, packet.size());
        rigMin = std::min(rigMin, packet.size());
    }
    std::printf("rig message, user A's 3 points + controller inputs: mean %.1f, min %zu, max %zu bytes\n",
                double(rigTotal) / double(std::max<size_t>(1, m.firstUserRigs.size())), rigMin, rigMax);
}

// --- the live experiment, two clients with tracked hands ----------------------------------------

constexpr size_t kLiveAckDelays[] = {2, 4};  // ticks: a loopback round trip, and a loaded or Wi-Fi one
constexpr double kEnetBytes = 10.0;          // ENet's share of a datagram of one unsequenced packet

const bench::LiveMotion& liveMotion(bool flexing) {
    static const bench::LiveMotion rigid = bench::liveMotion(
        std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml", kSeconds, false);
    static const bench::LiveMotion flex = bench::liveMotion(
        std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml", kSeconds, true);
    return flexing ? flex : rigid;
}

// What the deltas of a stream look like, per joint group of the humanoid (the anchor and the
// pelvis offset as two more rows): how many joints change per Pose and tick, and how large the
// differences of their rotation components are (|d| in classes 0, 1, 2-3, 4-7, 8-31, 32-255,
// more), against the baseline the receiver acknowledged.
struct DeltaStats {
    static constexpr size_t kClasses = 7;
    struct Row {
        std::string label;
        size_t joints = 0;
        double changed = 0.0;       // joints changed, summed over Poses and ticks
        double largestMoved = 0.0;  // of which the dropped component changed
        double classes[kClasses] = {};
    };
    std::vector<Row> rows;
    size_t samples = 0;  // Poses x ticks
};

size_t deltaClass(int32_t d) {
    const int32_t a = d < 0 ? -d : d;
    if (a == 0) return 0;
    if (a == 1) return 1;
    if (a <= 3) return 2;
    if (a <= 7) return 3;
    if (a <= 31) return 4;
    if (a <= 255) return 5;
    return 6;
}

void addRotation(DeltaStats::Row& row, const net::QuantRotation& v, const net::QuantRotation& b) {
    if (v == b) return;
    row.changed += 1.0;
    if (v.largest != b.largest) {
        row.largestMoved += 1.0;
        return;
    }
    for (int i = 0; i < 3; ++i) row.classes[deltaClass(v.c[i] - b.c[i])] += 1.0;
}

void addPosition(DeltaStats::Row& row, const net::QuantPosition& v, const net::QuantPosition& b) {
    if (v == b) return;
    row.changed += 1.0;
    for (int i = 0; i < 3; ++i) row.classes[deltaClass(v.c[i] - b.c[i])] += 1.0;
}

struct LiveSizes {
    double meanPerPose = 0.0;
    size_t maxPacket = 0;
    DeltaStats stats;
};

// All of the graph's Poses in one PoseFrame per tick (what the server sends every client),
// acknowledgements `ackDelay` ticks late; every packet is decoded and checked bit for bit.
LiveSizes measureLive(const bench::LiveMotion& m, size_t ackDelay) {
    std::vector<core::LayoutPtr> layouts;
    for (const core::Pose& p : m.ticks[0]) layouts.push_back(p.layout);
    net::PoseFrameEncoder enc(layouts);
    net::PoseFrameDecoder dec(layouts);
    std::vector<core::Pose> got, want;
    for (const auto& l : layouts) {
        got.push_back(core::Pose::rest(l));
        want.push_back(core::Pose::rest(l));
    }
    std::vector<core::Pose*> gotPtr;
    for (auto& p : got) gotPtr.push_back(&p);
    LiveSizes s;
    const core::PoseLayout& humanoid = *layouts[0];
    s.stats.rows.push_back({"anchor position", 1});
    s.stats.rows.push_back({"anchor rotation", 1});
    s.stats.rows.push_back({"pelvis offset", 1});
    for (const core::JointGroup& g : humanoid.groups()) s.stats.rows.push_back({g.label, g.count});
    std::vector<std::vector<net::QuantPose>> sent;  // [tick][pose]
    std::deque<std::optional<uint32_t>> acks(ackDelay);
    size_t total = 0;
    std::vector<uint8_t> packet;
    for (size_t t = 0; t < m.ticks.size(); ++t) {
        std::vector<const core::Pose*> poses;
        for (const core::Pose& p : m.ticks[t]) poses.push_back(&p);
        enc.setFrame(static_cast<uint32_t>(t), poses);
        sent.emplace_back();
        for (size_t i = 0; i < layouts.size(); ++i) sent.back().push_back(enc.quantised(i));
        packet.clear();
        enc.encode({int64_t(t), int64_t(t)}, acks.front(), packet);
        const std::optional<uint32_t> ack = acks.front();
        acks.pop_front();
        net::PoseFrameInfo info;
        if (!dec.decode(packet, info, gotPtr)) std::abort();  // the tests cover this; never here
        for (size_t i = 0; i < layouts.size(); ++i) {
            enc.reconstruct(i, want[i]);
            if (std::memcmp(want[i].joints.data(), got[i].joints.data(), got[i].joints.size() * sizeof(core::Quat)))
                std::abort();
        }
        acks.push_back(dec.newestTick());
        total += packet.size();
        s.maxPacket = std::max(s.maxPacket, packet.size());
        if (!info.baselineTick || !ack) continue;
        for (size_t i = 0; i < layouts.size(); ++i) {
            if (layouts[i]->groupCount() != humanoid.groupCount()) continue;
            const net::QuantPose& v = sent[t][i];
            const net::QuantPose& b = sent[*ack][i];
            addPosition(s.stats.rows[0], v.anchorPosition, b.anchorPosition);
            addRotation(s.stats.rows[1], v.anchorRotation, b.anchorRotation);
            addPosition(s.stats.rows[2], v.pelvisOffset, b.pelvisOffset);
            for (size_t g = 0; g < humanoid.groupCount(); ++g) {
                const core::JointGroup& group = humanoid.groups()[g];
                for (uint32_t j = group.first; j < group.first + group.count; ++j)
                    addRotation(s.stats.rows[3 + g], v.joints[j], b.joints[j]);
            }
            ++s.stats.samples;
        }
    }
    s.meanPerPose = double(total) / double(m.ticks.size()) / double(layouts.size());
    return s;
}

void printDeltaStats(const DeltaStats& d) {
    std::printf("  %-16s %6s %9s %8s   |component difference|: %6s %6s %6s %6s %6s %6s %6s\n", "part / group", "joints",
                "changed", "largest", "0", "1", "2-3", "4-7", "8-31", "32-255", "more");
    for (const DeltaStats::Row& r : d.rows) {
        double n = 0.0;
        for (double c : r.classes) n += c;
        std::printf("  %-16s %6zu %9.2f %8.3f   %22s", r.label.c_str(), r.joints, r.changed / double(d.samples),
                    r.largestMoved / double(d.samples), "");
        for (double c : r.classes) std::printf(" %5.1f%%", n > 0.0 ? 100.0 * c / n : 0.0);
        std::printf("\n");
    }
}

void printLiveSummary() {
    std::printf(
        "\nLive experiment (network/coembodiment_live.toml), 2 clients with tracked hands, all 3 Poses in one "
        "PoseFrame per tick, %.0f s at 90 Hz:\n",
        kSeconds);
    std::printf("%-44s %6s %14s %15s  %s\n", "hands", "ack", "mean per Pose", "max per packet",
                "goal: mean <= 100 B with the ENet share (ceiling 150)");
    for (bool flexing : {false, true}) {
        const bench::LiveMotion& m = liveMotion(flexing);
        if (!m.error.empty()) {
            std::printf("live motion: %s\n", m.error.c_str());
            return;
        }
        for (size_t delay : kLiveAckDelays) {
            const LiveSizes s = measureLive(m, delay);
            const double wire = s.meanPerPose + kEnetBytes / 3.0;
            std::printf(
                "%-44s %4zu t %12.1f B %13zu B  %s\n",
                flexing ? "tracked, every finger flexing and opening" : "tracked, still in the grip (sim headset)",
                delay, s.meanPerPose, s.maxPacket,
                wire <= 100.0   ? "met"
                : wire <= 150.0 ? "missed (within the ceiling)"
                                : "MISSED: over the ceiling");
            if (delay == kLiveAckDelays[0]) {
                std::printf("  changed per humanoid Pose and tick (mean), ack %zu ticks late:\n", delay);
                printDeltaStats(s.stats);
            }
        }
    }
    std::printf("(per Pose on the wire: add %.0f B of ENet per datagram, i.e. %.1f B per Pose)\n", kEnetBytes,
                kEnetBytes / 3.0);
}

// One humanoid Pose (the fused one) per iteration: quantise, then code against the tick 2 before.
void BM_PoseEncode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty()) {
        state.SkipWithError(m.error.c_str());
        return;
    }
    const size_t index = m.names.size() - 1;
    net::PoseFrameEncoder enc({m.ticks[0][index].layout});
    std::vector<uint8_t> packet;
    packet.reserve(2048);
    uint32_t tick = 0;
    size_t bytes = 0;
    for (auto _ : state) {
        const core::Pose* pose = &m.ticks[tick % m.ticks.size()][index];
        enc.setFrame(tick, std::span(&pose, 1));
        packet.clear();
        enc.encode({0, 0}, tick >= kAckDelay ? std::optional<uint32_t>(tick - kAckDelay) : std::nullopt, packet);
        bytes += packet.size();
        benchmark::DoNotOptimize(packet.data());
        ++tick;
    }
    state.counters["bytes"] = benchmark::Counter(double(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_PoseEncode);

void BM_PoseDecode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty()) {
        state.SkipWithError(m.error.c_str());
        return;
    }
    const size_t index = m.names.size() - 1;
    const std::vector<core::LayoutPtr> layouts{m.ticks[0][index].layout};
    std::vector<std::vector<uint8_t>> packets;
    {
        net::PoseFrameEncoder enc(layouts);
        for (uint32_t t = 0; t < m.ticks.size(); ++t) {
            const core::Pose* pose = &m.ticks[t][index];
            enc.setFrame(t, std::span(&pose, 1));
            packets.emplace_back();
            enc.encode({0, 0}, t >= kAckDelay ? std::optional<uint32_t>(t - kAckDelay) : std::nullopt, packets.back());
        }
    }
    auto dec = std::make_unique<net::PoseFrameDecoder>(layouts);
    core::Pose out = core::Pose::rest(layouts[0]);
    core::Pose* outPtr = &out;
    net::PoseFrameInfo info;
    size_t i = 0;
    for (auto _ : state) {
        if (i == packets.size()) {  // the ticks start again: a fresh receiver
            state.PauseTiming();
            dec = std::make_unique<net::PoseFrameDecoder>(layouts);
            i = 0;
            state.ResumeTiming();
        }
        if (!dec->decode(packets[i++], info, std::span(&outPtr, 1))) {
            state.SkipWithError("decode failed");
            break;
        }
        benchmark::DoNotOptimize(out.joints.data());
    }
}
BENCHMARK(BM_PoseDecode);

// The live experiment's frame of all three Poses (fingers flexing), coded against the tick 2
// before it: what the server does per client and tick (the encoder tries its mixes and codes).
void BM_LiveFrameEncode(benchmark::State& state) {
    const bench::LiveMotion& m = liveMotion(true);
    if (!m.error.empty()) {
        state.SkipWithError(m.error.c_str());
        return;
    }
    std::vector<core::LayoutPtr> layouts;
    for (const core::Pose& p : m.ticks[0]) layouts.push_back(p.layout);
    net::PoseFrameEncoder enc(layouts);
    std::vector<uint8_t> packet;
    packet.reserve(2048);
    uint32_t tick = 0;
    size_t bytes = 0;
    for (auto _ : state) {
        std::vector<const core::Pose*> poses;
        state.PauseTiming();
        for (const core::Pose& p : m.ticks[tick % m.ticks.size()]) poses.push_back(&p);
        if (tick % m.ticks.size() == 0) enc.reset();
        state.ResumeTiming();
        enc.setFrame(tick, poses);
        packet.clear();
        enc.encode({0, 0}, tick % m.ticks.size() >= 2 ? std::optional<uint32_t>(tick - 2) : std::nullopt, packet);
        bytes += packet.size();
        benchmark::DoNotOptimize(packet.data());
        ++tick;
    }
    state.counters["bytes"] = benchmark::Counter(double(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_LiveFrameEncode);

void BM_RigEncodeDecode(benchmark::State& state) {
    const Motion& m = motion();
    if (!m.error.empty() || m.firstUserRigs.empty()) {
        state.SkipWithError("no motion");
        return;
    }
    std::vector<net::RigMessage> msgs;
    for (size_t t = 0; t < std::min<size_t>(m.firstUserRigs.size(), 256); ++t)
        msgs.push_back(rigMessage(m.firstUserRigs[t], t));
    std::vector<uint8_t> packet;
    packet.reserve(512);
    net::RigMessage back;
    size_t i = 0, bytes = 0;
    for (auto _ : state) {
        packet.clear();
        net::encode(msgs[i++ % msgs.size()], packet);
        bytes += packet.size();
        benchmark::DoNotOptimize(net::decode(packet, back).isOk());
    }
    state.counters["bytes"] = benchmark::Counter(double(bytes), benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_RigEncodeDecode);

}  // namespace

int main(int argc, char** argv) {
    printSummary();
    printLiveSummary();
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
