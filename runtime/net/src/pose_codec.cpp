#include "posesynth/net/pose_codec.hpp"

#include "joint_code.hpp"
#include "wire.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <initializer_list>

namespace posesynth::net {

uint32_t quantisePose(const core::Pose& pose, QuantPose& q) {
    assert(q.joints.size() == pose.joints.size());
    uint32_t clamped = 0;
    bool c = false;
    q.anchorPosition = quantisePosition(pose.anchorPosition, kWorldPositionBits, &c);
    clamped += c ? 1 : 0;
    c = false;
    q.anchorRotation = quantiseRotation(pose.anchorRotation, &c);
    clamped += c ? 1 : 0;
    c = false;
    q.pelvisOffset = quantisePosition(pose.pelvisOffset, kPelvisOffsetBits, &c);
    clamped += c ? 1 : 0;
    for (size_t j = 0; j < pose.joints.size(); ++j) {
        c = false;
        q.joints[j] = quantiseRotation(pose.joints[j], &c);
        clamped += c ? 1 : 0;
    }
    return clamped;
}

void dequantisePose(const QuantPose& q, core::Pose& out) {
    assert(q.joints.size() == out.joints.size());
    out.anchorPosition = dequantisePosition(q.anchorPosition);
    out.anchorRotation = dequantiseRotation(q.anchorRotation);
    out.pelvisOffset = dequantisePosition(q.pelvisOffset);
    for (size_t j = 0; j < q.joints.size(); ++j) out.joints[j] = dequantiseRotation(q.joints[j]);
}

namespace {

using namespace joint;

// A changed integer is sent as its difference from the baseline in a prefix code: '0' + 3 bits,
// '10' + 6 bits, '110' + 9 bits, '111' + the full difference. The widths fit the default
// experiment's motion at 90 Hz with acknowledgements a few ticks old (docs/network.md).
constexpr unsigned kDeltaBits[3] = {3, 6, 9};
constexpr unsigned kWorldDeltaBits = kWorldPositionBits + 1;
constexpr unsigned kPelvisDeltaBits = kPelvisOffsetBits + 1;

template <class W>
void writeDelta(W& w, int32_t d, unsigned fullBits) {
    for (unsigned cls = 0; cls < 3; ++cls) {
        if (fits(d, kDeltaBits[cls])) {
            w.bits((1u << cls) - 1, cls + 1);  // cls ones, then a zero
            w.signedBits(d, kDeltaBits[cls]);
            return;
        }
    }
    w.bits(7, 3);
    w.signedBits(d, fullBits);
}

int32_t readDelta(wire::In& in, unsigned fullBits, const char* field) {
    unsigned cls = 0;
    while (cls < 3 && in.flag(field)) ++cls;
    return static_cast<int32_t>(in.s(cls < 3 ? kDeltaBits[cls] : fullBits, field));
}

template <class W>
void writePositionDelta(W& w, const QuantPosition& v, const QuantPosition& base, unsigned fullBits) {
    for (int i = 0; i < 3; ++i) writeDelta(w, v.c[i] - base.c[i], fullBits);
}

bool readPositionDelta(wire::In& in, QuantPosition& v, unsigned bits, const char* field) {
    const int32_t hi = positionMax(bits);
    for (int i = 0; i < 3; ++i) {
        const int64_t value = int64_t{v.c[i]} + readDelta(in, bits + 1, field);
        if (!in.ok()) return false;
        if (value > hi || value < -hi - 1) {
            in.fail(std::string(field) + ": position " + std::to_string(value) + " outside the " +
                    std::to_string(bits) + "-bit range");
            return false;
        }
        v.c[i] = static_cast<int32_t>(value);
    }
    return true;
}

template <class W>
void writeRotationDelta(W& w, const QuantRotation& v, const QuantRotation& base) {
    if (v.largest == base.largest) {
        w.boolean(false);
        for (int i = 0; i < 3; ++i) writeDelta(w, v.c[i] - base.c[i], kRotationDeltaBits);
    } else {
        w.boolean(true);
        putRotation(w, v);
    }
}

bool readRotationDelta(wire::In& in, QuantRotation& v, const char* field) {
    if (in.flag(field)) {
        v = in.rotation(field);
        return in.ok();
    }
    for (int i = 0; i < 3; ++i) {
        const int32_t d = readDelta(in, kRotationDeltaBits, field);
        if (!in.ok() || !addToComponent(in, v, i, d, field)) return false;
    }
    return true;
}

// --- mixes: a Pose predicted from earlier Poses of its frame ----------------------------------
//
// A Pose that blends others of the same frame (a mixer's output: the shared body of a
// co-embodiment) moves by about the weighted sum of their moves. Its joints can then be coded
// against baseline + sum of weight x (source's value - source's baseline), per component, in
// integers (weights in 1/32), so that both sides predict exactly the same integers.
constexpr size_t kMaxMixSources = 2;
constexpr size_t kMixCandidates = 4;  // the encoder tries the nearest earlier Poses of the same shape
constexpr unsigned kMixWeightBits = 7;
constexpr unsigned kMixWeightShift = 5;  // weights in units of 1/32
constexpr unsigned kMixDistanceBits = 8;

struct Mix {
    size_t count = 0;  // 0: not mixed
    const QuantPose* value[kMaxMixSources] = {};
    const QuantPose* base[kMaxMixSources] = {};
    int32_t weight[kMaxMixSources] = {};
    uint32_t distance[kMaxMixSources] = {};  // Poses back in the frame
    bool parts = false;                      // the anchor and the pelvis offset are predicted too
};

int32_t predicted(const Mix& m, int32_t base, auto&& component) {
    int32_t sum = 0;
    for (size_t k = 0; k < m.count; ++k) sum += m.weight[k] * (component(*m.value[k]) - component(*m.base[k]));
    return base + ((sum + (1 << (kMixWeightShift - 1))) >> kMixWeightShift);
}

// A rotation's prediction from `base` (its baseline's), the sources' rotations picked by `pick`:
// the baseline's when a source's dropped component is not the baseline's, at its value or its
// baseline.
QuantRotation predictRotation(const Mix& m, const QuantRotation& base, auto&& pick) {
    for (size_t k = 0; k < m.count; ++k)
        if (pick(*m.value[k]).largest != base.largest || pick(*m.base[k]).largest != base.largest) return base;
    QuantRotation p = base;
    for (int c = 0; c < 3; ++c) {
        const int32_t moved = predicted(m, base.c[c], [&](const QuantPose& q) { return int32_t{pick(q).c[c]}; });
        p.c[c] = static_cast<int16_t>(std::clamp(moved, -kRotationMax, kRotationMax));
    }
    return p;
}

QuantRotation predict(const Mix& m, size_t j, const QuantRotation& base) {
    return predictRotation(m, base, [j](const QuantPose& q) -> const QuantRotation& { return q.joints[j]; });
}

// A position of `bits` bits, kept in its range.
QuantPosition predictPosition(const Mix& m, const QuantPosition& base, unsigned bits, auto&& pick) {
    QuantPosition p;
    for (int c = 0; c < 3; ++c) {
        const int32_t moved = predicted(m, base.c[c], [&](const QuantPose& q) { return pick(q).c[c]; });
        p.c[c] = std::clamp(moved, -positionMax(bits) - 1, positionMax(bits));
    }
    return p;
}

QuantRotation reference(const QuantRotation& base, size_t j, const Mix* mix) {
    return mix ? predict(*mix, j, base) : base;
}

// Joints of group g whose baseline is the rest rotation (identity: a finger's tip, a jaw), when
// the group has some, but not only such joints.
uint32_t jointsAtRest(const core::JointGroup& g, const QuantPose& base) {
    uint32_t n = 0;
    for (uint32_t j = g.first; j < g.first + g.count; ++j) n += base.joints[j] == kIdentityRotation ? 1 : 0;
    return n == g.count ? 0 : n;
}

// One group's joints against their references: 1 bit "changed" and, in a changed group, its
// code choice, then in a group of more than one joint 1 bit "every joint changed" and, when not,
// 1 bit "a joint at rest in the baseline changed" (when the group has such joints and others),
// then 1 bit per joint (but those at rest when none of them changed); each changed joint's
// difference follows its bit (or its group's).
template <class W>
void writeGroup(W& w, const core::JointGroup& g, const QuantPose& v, const QuantPose& base, const Mix* mix,
                bool largestBits, const GroupChoice& choice) {
    uint32_t changed = 0;
    bool restChanged = false;
    for (uint32_t j = g.first; j < g.first + g.count; ++j) {
        const bool c = v.joints[j] != reference(base.joints[j], j, mix);
        changed += c ? 1 : 0;
        restChanged = restChanged || (c && base.joints[j] == kIdentityRotation);
    }
    w.boolean(changed > 0);
    if (changed == 0) return;
    writeChoice(w, choice);
    const bool every = changed == g.count;
    if (g.count > 1) w.boolean(every);
    const bool restBits = every || jointsAtRest(g, base) == 0 || restChanged;
    if (!every && jointsAtRest(g, base) > 0) w.boolean(restChanged);
    const DeltaCode code = deltaCode(mix != nullptr, choice);
    for (uint32_t j = g.first; j < g.first + g.count; ++j) {
        const QuantRotation ref = reference(base.joints[j], j, mix);
        const bool jointChanged = v.joints[j] != ref;
        if (!every && (restBits || base.joints[j] != kIdentityRotation)) w.boolean(jointChanged);
        if (jointChanged) writeJointRotation(w, v.joints[j], ref, largestBits, code);
    }
}

// The fewest bits group g costs against its references (the baseline's, or the mix's
// prediction) and the choice of code that costs them (what writeGroup then writes), from one pass
// over the joints for every code. Masked, the usual mask is the one most changed joints have.
size_t groupCost(const core::JointGroup& g, const QuantPose& v, const QuantPose& base, const Mix* mix, bool largestBits,
                 GroupChoice& choice) {
    uint32_t changed = 0;
    bool restChanged = false;
    size_t common = 0;  // what every code spends: dropped-component bits, whole rotations
    size_t table = 0, components = 0, nonzero[kRiceChoices] = {};
    uint32_t masks[8] = {};
    const JointCode& codeTable = mix ? kMixedDeltaBits : kJointDeltaBits;
    const unsigned riceBase = mix ? kMixedRiceBase : kPlainRiceBase;
    for (uint32_t j = g.first; j < g.first + g.count; ++j) {
        const QuantRotation ref = reference(base.joints[j], j, mix);
        const QuantRotation& q = v.joints[j];
        if (q == ref) continue;
        ++changed;
        restChanged = restChanged || base.joints[j] == kIdentityRotation;
        if (largestBits) ++common;
        if (largestBits && q.largest != ref.largest) {
            common += kRotationBits;
            continue;
        }
        ++masks[changedMask(q, ref)];
        components += 3;
        for (int c = 0; c < 3; ++c) {
            const int32_t d = q.c[c] - ref.c[c];
            table += tableBits(d, codeTable);
            if (d != 0)
                for (unsigned r = 0; r < kRiceChoices; ++r) nonzero[r] += riceNonzeroBits(d, riceBase + r);
        }
    }
    choice = GroupChoice{};
    if (changed == 0) return 1;
    size_t structure = 1 + (g.count > 1 ? 1 : 0);
    if (changed < g.count) {
        const uint32_t atRest = jointsAtRest(g, base);
        structure += (atRest > 0 ? 1 : 0) + (restChanged || atRest == 0 ? g.count : g.count - atRest);
    }
    uint8_t usual = 7;
    for (uint8_t m = 1; m < 8; ++m)
        if (masks[m] > masks[usual]) usual = m;
    size_t maskBits = 0;
    for (uint8_t m = 0; m < 8; ++m) maskBits += masks[m] * (m == usual ? 1 : 1 + kMaskBits);
    size_t best = 1 + table;
    for (unsigned r = 0; r < kRiceChoices; ++r) {
        if (const size_t bits = 1 + kRiceChoiceBits + 1 + components + nonzero[r]; bits < best) {
            best = bits;
            choice = {1 + r, false, usual};
        }
    }
    for (unsigned r = 0; r < kRiceChoices; ++r) {
        if (const size_t bits = 1 + kRiceChoiceBits + 1 + kMaskBits + maskBits + nonzero[r]; bits < best) {
            best = bits;
            choice = {1 + r, true, usual};
        }
    }
    return structure + common + best;
}

// The cheapest way to send group g: against the baseline or (in a mixed Pose) the mix's
// prediction, in the table or a Rice code, masked or not. Returns its bits.
size_t chooseGroup(const core::JointGroup& g, const QuantPose& v, const QuantPose& base, const Mix* mix,
                   bool largestBits, const Mix*& groupMix, GroupChoice& choice) {
    groupMix = nullptr;
    size_t best = groupCost(g, v, base, nullptr, largestBits, choice);
    if (mix && best > 1) {
        GroupChoice mixed;
        if (const size_t bits = groupCost(g, v, base, mix, largestBits, mixed); bits < best) {
            best = bits;
            groupMix = mix;
            choice = mixed;
        }
    }
    return best;
}

bool anyLargestChanged(const QuantPose& v, const QuantPose& base) {
    for (size_t j = 0; j < v.joints.size(); ++j)
        if (v.joints[j].largest != base.joints[j].largest) return true;
    return false;
}

// What writeJoints writes for these joints.
size_t jointsBits(const core::PoseLayout& layout, const QuantPose& v, const QuantPose& base, const Mix* mix) {
    const bool largestBits = anyLargestChanged(v, base);
    size_t bits = 1;
    for (const core::JointGroup& g : layout.groups()) {
        const Mix* groupMix = nullptr;
        GroupChoice choice;
        bits += (mix ? 1 : 0) + chooseGroup(g, v, base, mix, largestBits, groupMix, choice);
    }
    return bits;
}

// The joints: 1 bit "a joint's dropped component changed", then per group (in a mixed Pose
// first 1 bit: the group is coded against the mix's prediction) the group's code, in whichever
// of its references and codes costs fewest bits.
void writeJoints(BitWriter& w, const core::PoseLayout& layout, const QuantPose& v, const QuantPose& base,
                 const Mix* mix) {
    const bool largestBits = anyLargestChanged(v, base);
    w.boolean(largestBits);
    for (const core::JointGroup& g : layout.groups()) {
        const Mix* groupMix = nullptr;
        GroupChoice choice;
        chooseGroup(g, v, base, mix, largestBits, groupMix, choice);
        if (mix) w.boolean(groupMix != nullptr);
        writeGroup(w, g, v, base, groupMix, largestBits, choice);
    }
}

// v holds the baseline's values on entry.
bool readJoints(wire::In& in, const core::PoseLayout& layout, QuantPose& v, const Mix* mix) {
    const bool largestBits = in.flag("dropped component bit");
    for (const core::JointGroup& g : layout.groups()) {
        const Mix* groupMix = mix && in.flag("group mix bit") ? mix : nullptr;
        if (!in.flag("group bit")) {
            // Unchanged: every joint is its reference (the prediction when mixed).
            if (groupMix)
                for (uint32_t j = g.first; j < g.first + g.count; ++j) v.joints[j] = predict(*groupMix, j, v.joints[j]);
            continue;
        }
        const DeltaCode code = deltaCode(groupMix != nullptr, readChoice(in));
        const bool every = g.count == 1 || in.flag("every joint bit");
        const bool restBits = every || jointsAtRest(g, v) == 0 || in.flag("rest joints bit");
        for (uint32_t j = g.first; j < g.first + g.count; ++j) {
            // v.joints[j] is still the baseline's here.
            const bool jointChanged = every || ((restBits || v.joints[j] != kIdentityRotation) && in.flag("joint bit"));
            v.joints[j] = reference(v.joints[j], j, groupMix);
            if (jointChanged && !readJointRotation(in, v.joints[j], largestBits, code)) return false;
        }
    }
    return in.ok();
}

// The mix header of Pose `index` (only a Pose with an earlier Pose of the same shape has one):
// 1 bit "mixed"; when mixed, 1 bit "two sources", then per source its distance back in the frame
// (8 bits) and its weight (7 bits, signed, in 1/32).
void writeMixHeader(BitWriter& w, const Mix& mix) {
    w.boolean(mix.count > 0);
    if (mix.count == 0) return;
    w.boolean(mix.count == 2);
    for (size_t k = 0; k < mix.count; ++k) {
        w.bits(mix.distance[k], kMixDistanceBits);
        w.signedBits(mix.weight[k], kMixWeightBits);
    }
    w.boolean(mix.parts);
}

size_t mixHeaderBits(const Mix& mix) {
    return mix.count == 0 ? 1 : 3 + mix.count * (kMixDistanceBits + kMixWeightBits);
}

// The frame's layouts, and per Pose the first Pose of the same layout shape (same groups and
// joints): a mix's sources are earlier Poses of its shape.
struct FrameShape {
    std::span<const core::LayoutPtr> layouts;
    std::span<const uint32_t> shapes;
};

std::vector<uint32_t> shapesOf(const std::vector<core::LayoutPtr>& layouts) {
    std::vector<uint32_t> shapes(layouts.size());
    for (size_t i = 0; i < layouts.size(); ++i) {
        shapes[i] = static_cast<uint32_t>(i);
        for (size_t s = 0; s < i; ++s) {
            if (layouts[s]->sameShape(*layouts[i]) && layouts[s]->jointCount() == layouts[i]->jointCount()) {
                shapes[i] = static_cast<uint32_t>(s);
                break;
            }
        }
    }
    return shapes;
}

bool mixable(const FrameShape& frame, size_t source, size_t index) {
    return frame.shapes[source] == frame.shapes[index];
}

bool hasMixSources(const FrameShape& frame, size_t index) {
    return frame.shapes[index] < index;
}

// Reads Pose `index`'s mix header; the sources are the decoded Poses `values` (earlier ones)
// and their baselines `bases`.
bool readMixHeader(wire::In& in, const FrameShape& frame, size_t index, const std::vector<QuantPose>& values,
                   const std::vector<QuantPose>& bases, Mix& mix) {
    mix = Mix{};
    if (!in.flag("mix bit")) return in.ok();
    mix.count = in.flag("mix source count") ? 2 : 1;
    for (size_t k = 0; k < mix.count; ++k) {
        const auto distance = static_cast<uint32_t>(in.u(kMixDistanceBits, "mix source"));
        mix.weight[k] = static_cast<int32_t>(in.s(kMixWeightBits, "mix weight"));
        if (!in.ok()) return false;
        if (distance == 0 || distance > index || !mixable(frame, index - distance, index)) {
            in.fail("Pose " + std::to_string(index) + ": mix source " + std::to_string(distance) +
                    " Poses back is not an earlier Pose of the same layout shape");
            return false;
        }
        mix.distance[k] = distance;
        mix.value[k] = &values[index - distance];
        mix.base[k] = &bases[index - distance];
    }
    mix.parts = in.flag("mix parts bit");
    return in.ok();
}

// The weights that fit Pose v's joint moves (against base) best as a sum of the sources' moves
// (least squares over the components whose dropped component matches), in 1/32; false when the
// sources do not move.
bool fitWeights(Mix& m, const QuantPose& v, const QuantPose& base) {
    double s[kMaxMixSources][kMaxMixSources] = {}, t[kMaxMixSources] = {};
    for (size_t j = 0; j < v.joints.size(); ++j) {
        const QuantRotation& b = base.joints[j];
        bool same = v.joints[j].largest == b.largest;
        for (size_t k = 0; k < m.count; ++k)
            same = same && m.value[k]->joints[j].largest == b.largest && m.base[k]->joints[j].largest == b.largest;
        if (!same) continue;
        for (int c = 0; c < 3; ++c) {
            double d[kMaxMixSources];
            for (size_t k = 0; k < m.count; ++k) d[k] = double(m.value[k]->joints[j].c[c] - m.base[k]->joints[j].c[c]);
            const double target = double(v.joints[j].c[c] - b.c[c]);
            for (size_t k = 0; k < m.count; ++k) {
                t[k] += d[k] * target;
                for (size_t l = 0; l < m.count; ++l) s[k][l] += d[k] * d[l];
            }
        }
    }
    double w[kMaxMixSources] = {};
    if (m.count == 1) {
        if (!(s[0][0] > 0.0)) return false;
        w[0] = t[0] / s[0][0];
    } else {
        const double det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        if (!(std::fabs(det) > 1e-9 * (s[0][0] * s[1][1] + 1.0))) return false;
        w[0] = (t[0] * s[1][1] - t[1] * s[0][1]) / det;
        w[1] = (t[1] * s[0][0] - t[0] * s[1][0]) / det;
    }
    const double lim = double(1 << (kMixWeightBits - 1));
    for (size_t k = 0; k < m.count; ++k) {
        if (!std::isfinite(w[k])) return false;
        m.weight[k] = static_cast<int32_t>(std::clamp(std::nearbyint(w[k] * (1 << kMixWeightShift)), -lim, lim - 1.0));
    }
    return true;
}

// The mix Pose `index` is sent with (count 0: none): among single sources and pairs of the
// nearest earlier Poses of the same shape, the one whose joints cost fewest bits, if that is
// fewer than without.
Mix chooseMix(const FrameShape& frame, size_t index, const std::vector<QuantPose>& values,
              const std::vector<QuantPose>& bases) {
    size_t candidates[kMixCandidates];
    size_t n = 0;
    for (size_t s = index; s-- > 0 && n < kMixCandidates;)
        if (mixable(frame, s, index)) candidates[n++] = s;
    const core::PoseLayout& layout = *frame.layouts[index];
    const QuantPose& v = values[index];
    const QuantPose& base = bases[index];
    Mix best;
    size_t bestBits = jointsBits(layout, v, base, nullptr) + mixHeaderBits(best);
    auto consider = [&](std::initializer_list<size_t> sources) {
        Mix m;
        for (size_t s : sources) {
            m.value[m.count] = &values[s];
            m.base[m.count] = &bases[s];
            m.distance[m.count] = static_cast<uint32_t>(index - s);
            ++m.count;
        }
        if (!fitWeights(m, v, base)) return;
        const size_t bits = jointsBits(layout, v, base, &m) + mixHeaderBits(m);
        if (bits < bestBits) {
            bestBits = bits;
            best = m;
        }
    };
    for (size_t a = 0; a < n; ++a) {
        consider({candidates[a]});
        for (size_t b = a + 1; b < n; ++b) consider({candidates[b], candidates[a]});
    }
    return best;
}

bool sameValues(const QuantPose& a, const QuantPose& b) {
    return a.anchorPosition == b.anchorPosition && a.anchorRotation == b.anchorRotation &&
           a.pelvisOffset == b.pelvisOffset && a.joints == b.joints;
}

// The anchor and the pelvis offset: what they are coded against.
struct Parts {
    QuantPosition anchorPosition;
    QuantRotation anchorRotation;
    QuantPosition pelvisOffset;
};

Parts partsOf(const QuantPose& p) {
    return {p.anchorPosition, p.anchorRotation, p.pelvisOffset};
}

Parts predictParts(const Mix& m, const QuantPose& base) {
    Parts p;
    p.anchorPosition = predictPosition(m, base.anchorPosition, kWorldPositionBits,
                                       [](const QuantPose& q) -> const QuantPosition& { return q.anchorPosition; });
    p.anchorRotation = predictRotation(m, base.anchorRotation,
                                       [](const QuantPose& q) -> const QuantRotation& { return q.anchorRotation; });
    p.pelvisOffset = predictPosition(m, base.pelvisOffset, kPelvisOffsetBits,
                                     [](const QuantPose& q) -> const QuantPosition& { return q.pelvisOffset; });
    return p;
}

// Anchor position, anchor rotation and pelvis offset: each 1 bit "differs from its reference",
// then its differences.
template <class W>
void writeParts(W& w, const QuantPose& v, const Parts& ref) {
    w.boolean(v.anchorPosition != ref.anchorPosition);
    if (v.anchorPosition != ref.anchorPosition)
        writePositionDelta(w, v.anchorPosition, ref.anchorPosition, kWorldDeltaBits);
    w.boolean(v.anchorRotation != ref.anchorRotation);
    if (v.anchorRotation != ref.anchorRotation) writeRotationDelta(w, v.anchorRotation, ref.anchorRotation);
    w.boolean(v.pelvisOffset != ref.pelvisOffset);
    if (v.pelvisOffset != ref.pelvisOffset) writePositionDelta(w, v.pelvisOffset, ref.pelvisOffset, kPelvisDeltaBits);
}

// v's parts hold their references on entry.
bool readParts(wire::In& in, QuantPose& v) {
    if (in.flag("anchor position") && !readPositionDelta(in, v.anchorPosition, kWorldPositionBits, "anchor position"))
        return false;
    if (in.flag("anchor rotation") && !readRotationDelta(in, v.anchorRotation, "anchor rotation")) return false;
    return !in.flag("pelvis offset") || readPositionDelta(in, v.pelvisOffset, kPelvisOffsetBits, "pelvis offset");
}

size_t partsBits(const QuantPose& v, const Parts& ref) {
    BitCounter bits;
    writeParts(bits, v, ref);
    return bits.n;
}

// Pose `index` of the frame `values` against `bases`: 1 bit "changed"; when changed, the mix
// header when the Pose has an earlier Pose of the same shape, the anchor position, anchor
// rotation and pelvis offset, then the joints.
void writePose(BitWriter& w, const FrameShape& frame, size_t index, const std::vector<QuantPose>& values,
               const std::vector<QuantPose>& bases) {
    const QuantPose& v = values[index];
    const QuantPose& base = bases[index];
    const bool changed = !sameValues(v, base);
    w.boolean(changed);
    if (!changed) return;
    Mix mix;
    Parts ref = partsOf(base);
    if (hasMixSources(frame, index)) {
        mix = chooseMix(frame, index, values, bases);
        if (mix.count > 0) {
            const Parts predicted = predictParts(mix, base);
            mix.parts = partsBits(v, predicted) < partsBits(v, ref);
            if (mix.parts) ref = predicted;
        }
        writeMixHeader(w, mix);
    }
    writeParts(w, v, ref);
    writeJoints(w, *frame.layouts[index], v, base, mix.count > 0 ? &mix : nullptr);
}

// Pose `index`: values[index] holds its baseline's values on entry, the earlier Poses of
// `values` are decoded.
bool readPose(wire::In& in, const FrameShape& frame, size_t index, std::vector<QuantPose>& values,
              const std::vector<QuantPose>& bases) {
    QuantPose& v = values[index];
    if (!in.flag("pose changed")) return in.ok();
    Mix mix;
    if (hasMixSources(frame, index) && !readMixHeader(in, frame, index, values, bases, mix)) return false;
    if (mix.parts) {
        const Parts predicted = predictParts(mix, v);
        v.anchorPosition = predicted.anchorPosition;
        v.anchorRotation = predicted.anchorRotation;
        v.pelvisOffset = predicted.pelvisOffset;
    }
    if (!readParts(in, v)) return false;
    return readJoints(in, *frame.layouts[index], v, mix.count > 0 ? &mix : nullptr);
}

std::vector<QuantPose> makeFrame(const std::vector<core::LayoutPtr>& layouts) {
    std::vector<QuantPose> frame(layouts.size());
    for (size_t i = 0; i < layouts.size(); ++i) frame[i].joints.assign(layouts[i]->jointCount(), kIdentityRotation);
    return frame;
}

// Is a newer than b (ticks wrap at 2^32)?
bool newer(uint32_t a, uint32_t b) {
    return static_cast<int32_t>(a - b) > 0;
}

}  // namespace

// --- encoder ---------------------------------------------------------------------------------

PoseFrameEncoder::PoseFrameEncoder(std::vector<core::LayoutPtr> layouts, size_t history)
    : layouts_(std::move(layouts)) {
    assert(!layouts_.empty() && layouts_.size() <= kMaxFramePoses);
    assert(history >= 2 && history <= kMaxPoseHistory);
    ring_.resize(std::clamp<size_t>(history, 2, kMaxPoseHistory));
    for (Slot& s : ring_) s.poses = makeFrame(layouts_);
    rest_ = makeFrame(layouts_);
    shapes_ = shapesOf(layouts_);
}

uint32_t PoseFrameEncoder::setFrame(uint32_t tick, std::span<const core::Pose* const> poses) {
    assert(poses.size() == layouts_.size());
    assert(!current_ || newer(tick, *current_));
    Slot& slot = ring_[tick % ring_.size()];
    uint32_t clamped = 0;
    for (size_t i = 0; i < layouts_.size(); ++i) clamped += quantisePose(*poses[i], slot.poses[i]);
    slot.tick = tick;
    current_ = tick;
    return clamped;
}

std::optional<uint32_t> PoseFrameEncoder::tick() const {
    return current_;
}

void PoseFrameEncoder::reset() {
    for (Slot& s : ring_) s.tick.reset();
    current_.reset();
}

bool PoseFrameEncoder::holds(uint32_t ackedTick) const {
    if (!current_ || ackedTick == *current_) return false;
    const uint32_t distance = *current_ - ackedTick;
    const Slot& slot = ring_[ackedTick % ring_.size()];
    return distance < ring_.size() && slot.tick == ackedTick;
}

void PoseFrameEncoder::reconstruct(size_t index, core::Pose& out) const {
    assert(current_ && index < layouts_.size());
    dequantisePose(ring_[*current_ % ring_.size()].poses[index], out);
}

const QuantPose& PoseFrameEncoder::quantised(size_t index) const {
    assert(current_ && index < layouts_.size());
    return ring_[*current_ % ring_.size()].poses[index];
}

Encoded PoseFrameEncoder::encode(const PoseFrameTimes& times, std::optional<uint32_t> ackedTick,
                                 std::vector<uint8_t>& out) const {
    wire::Out o(out);
    if (!current_) return o.failed("pose frame message: no frame set yet");
    const Slot& slot = ring_[*current_ % ring_.size()];
    const bool delta = ackedTick && holds(*ackedTick);

    BitWriter& w = o.w;
    wire::writeHeader(w, kProtocolVersion, MessageType::PoseFrame);
    w.bits(*current_, 32);
    w.boolean(delta);
    if (delta) w.bits(*current_ - *ackedTick, 8);
    w.signedBits(times.evalServerNs, 64);
    wire::writeVarSigned(w, static_cast<int64_t>(static_cast<uint64_t>(times.evalServerNs) -
                                                 static_cast<uint64_t>(times.oldestRigServerNs)));
    w.bits(layouts_.size(), 8);
    // A full frame is a delta against the rest Pose: groups at rest cost one bit.
    const std::vector<QuantPose>& base = delta ? ring_[*ackedTick % ring_.size()].poses : rest_;
    for (size_t i = 0; i < layouts_.size(); ++i) writePose(w, {layouts_, shapes_}, i, slot.poses, base);
    return o.done();
}

// --- decoder ---------------------------------------------------------------------------------

PoseFrameDecoder::PoseFrameDecoder(std::vector<core::LayoutPtr> layouts, size_t history)
    : layouts_(std::move(layouts)) {
    assert(!layouts_.empty() && layouts_.size() <= kMaxFramePoses);
    assert(history >= 2 && history <= kMaxPoseHistory);
    ring_.resize(std::clamp<size_t>(history, 2, kMaxPoseHistory));
    for (Slot& s : ring_) s.poses = makeFrame(layouts_);
    scratch_ = makeFrame(layouts_);
    rest_ = makeFrame(layouts_);
    shapes_ = shapesOf(layouts_);
}

void PoseFrameDecoder::reset() {
    for (Slot& s : ring_) s.tick.reset();
    newest_.reset();
}

core::Status PoseFrameDecoder::decode(std::span<const uint8_t> packet, PoseFrameInfo& info,
                                      std::span<core::Pose* const> poses) {
    if (poses.size() != layouts_.size())
        return core::Status::error("pose frame: " + std::to_string(poses.size()) + " output Poses for " +
                                   std::to_string(layouts_.size()) + " layouts");
    for (size_t i = 0; i < poses.size(); ++i)
        if (poses[i] == nullptr || poses[i]->joints.size() != layouts_[i]->jointCount())
            return core::Status::error("pose frame: output Pose " + std::to_string(i) + " does not have layout '" +
                                       layouts_[i]->name() + "''s joint count");

    wire::In in(packet, MessageType::PoseFrame);
    PoseFrameInfo got;
    got.tick = static_cast<uint32_t>(in.u(32, "tick"));
    if (in.flag("baseline flag")) {
        const auto distance = static_cast<uint32_t>(in.u(8, "baseline distance"));
        if (in.ok() && distance == 0) in.fail("tick " + std::to_string(got.tick) + ": baseline distance 0");
        got.baselineTick = got.tick - distance;
    }
    got.times.evalServerNs = in.s(64, "evaluation time");
    const int64_t age = in.varSigned("oldest rig time");
    got.times.oldestRigServerNs =
        static_cast<int64_t>(static_cast<uint64_t>(got.times.evalServerNs) - static_cast<uint64_t>(age));
    const auto count = in.u(8, "pose count");
    if (in.ok() && count != layouts_.size())
        in.fail("tick " + std::to_string(got.tick) + ": " + std::to_string(count) + " Poses, this receiver expects " +
                std::to_string(layouts_.size()));
    if (!in.ok()) return in.status();

    const std::vector<QuantPose>* base = &rest_;
    if (got.baselineTick) {
        const Slot& slot = ring_[*got.baselineTick % ring_.size()];
        if (slot.tick != got.baselineTick)
            return core::Status::error("pose frame " + std::to_string(got.tick) + ": baseline tick " +
                                       std::to_string(*got.baselineTick) + " is not held");
        base = &slot.poses;
    }
    for (size_t i = 0; i < layouts_.size(); ++i) {
        scratch_[i] = (*base)[i];  // same sizes: copies without allocating
        if (!readPose(in, {layouts_, shapes_}, i, scratch_, *base)) break;
    }
    core::Status st = in.finish();
    if (!st) return st;

    Slot& slot = ring_[got.tick % ring_.size()];
    if (!slot.tick || newer(got.tick, *slot.tick)) {
        for (size_t i = 0; i < layouts_.size(); ++i) slot.poses[i] = scratch_[i];
        slot.tick = got.tick;
    }
    if (!newest_ || newer(got.tick, *newest_)) newest_ = got.tick;
    for (size_t i = 0; i < layouts_.size(); ++i) dequantisePose(scratch_[i], *poses[i]);
    info = got;
    return st;
}

}  // namespace posesynth::net
