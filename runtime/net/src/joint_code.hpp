#pragma once
// The code of a joint's rotation difference in a PoseFrame (docs/network.md, "Pose frames"):
// the tables and Rice codes a joint group chooses among, written to a BitWriter or counted (the
// encoder compares the choices' costs), and read back with every value range-checked. Internal
// to runtime/net (pose_codec.cpp).

#include "posesynth/net/bitstream.hpp"
#include "posesynth/net/quantise.hpp"
#include "wire.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

namespace posesynth::net::joint {

inline constexpr unsigned kRotationDeltaBits = kRotationComponentBits + 1;  // any difference of two components

inline bool fits(int32_t v, unsigned bits) {
    const int32_t lim = int32_t{1} << (bits - 1);
    return v >= -lim && v < lim;
}

// v's component i moved by d, refused (the field named) when it leaves the rotation grid.
inline bool addToComponent(wire::In& in, QuantRotation& v, int i, int32_t d, const char* field) {
    const int32_t value = v.c[i] + d;
    if (value > kRotationMax || value < -kRotationMax) {
        in.fail(std::string(field) + ": rotation component " + std::to_string(value) + " outside [-" +
                std::to_string(kRotationMax) + ", " + std::to_string(kRotationMax) + "]");
        return false;
    }
    v.c[i] = static_cast<int16_t>(value);
    return true;
}

// Counts the bits a BitWriter would write: the encoder's choices compare costs with it.
struct BitCounter {
    size_t n = 0;
    void bits(uint64_t, unsigned count) { n += count; }
    void boolean(bool) { ++n; }
    void signedBits(int64_t, unsigned count) { n += count; }
};

inline void putRotation(BitWriter& w, const QuantRotation& q) {
    wire::writeRotation(w, q);
}
inline void putRotation(BitCounter& w, const QuantRotation&) {
    w.n += kRotationBits;
}

// A joint's rotation difference has its own code, fitted to the humanoid's motion at 90 Hz with
// acknowledgements a few ticks old (posesynth_net_bench: about a third of the components of a
// changed joint do not change, most others by 4 to 31 steps): '0' = no change, '10' + 5 bits,
// '110' + 6, '1110' + 7, '11110' + 8, '11111' + the full difference. A joint predicted by a mix
// (pose_codec.cpp) misses its prediction by a step or two: its table is '0', '10' + 2 bits,
// '110' + 3, '1110' + 5, '11110' + 8, '11111' + the full difference.
inline constexpr unsigned kJointDeltaClasses = 5;
using JointCode = unsigned[kJointDeltaClasses];
inline constexpr JointCode kJointDeltaBits = {0, 5, 6, 7, 8};
inline constexpr JointCode kMixedDeltaBits = {0, 2, 3, 5, 8};

// A changed group says which code its components use: '0' its table; '1' + 2 bits a Rice code
// (parameter k = 3..6 in a plain group, 0..3 in a mixed one: for groups whose differences are
// spread wider or narrower than the table's, like fingers that flex all the time), then 1 bit
// "masked". Rice code of a difference d: '0' = 0; else '1', then u = 2d - 2 (d > 0) or -2d - 1
// (d < 0) as u >> k in unary (ones, then a zero) and the low k bits of u; a quotient of 8 or more
// is 8 ones and the full difference instead. Masked (a group whose joints mostly change the same
// components, like fingers that bend about one axis): 3 bits, the group's usual mask of changed
// components (bit i: component i), follow the choice; each changed joint then says '0' (the usual
// mask) or '1' + its own 3 bits, and only its changed components follow, without the '0'/'1'.
inline constexpr unsigned kRiceChoices = 4;
inline constexpr unsigned kRiceChoiceBits = 2;
inline constexpr unsigned kPlainRiceBase = 3;
inline constexpr unsigned kMixedRiceBase = 0;
inline constexpr uint32_t kRiceEscape = 8;
inline constexpr unsigned kMaskBits = 3;

// What a changed group's joints are coded in, as the group's choice says.
struct GroupChoice {
    unsigned rice = 0;  // 0: the table; 1..kRiceChoices: a Rice code
    bool masked = false;
    uint8_t mask = 0;  // masked: the usual mask
};

struct DeltaCode {
    const JointCode* table = nullptr;  // null: the Rice code of parameter k
    unsigned k = 0;
    bool masked = false;
    uint8_t mask = 0;
};

inline DeltaCode deltaCode(bool mixed, const GroupChoice& c) {
    if (c.rice == 0) return {mixed ? &kMixedDeltaBits : &kJointDeltaBits, 0, false, 0};
    return {nullptr, (mixed ? kMixedRiceBase : kPlainRiceBase) + c.rice - 1, c.masked, c.mask};
}

template <class W>
void writeChoice(W& w, const GroupChoice& c) {
    w.boolean(c.rice > 0);
    if (c.rice == 0) return;
    w.bits(c.rice - 1, kRiceChoiceBits);
    w.boolean(c.masked);
    if (c.masked) w.bits(c.mask, kMaskBits);
}

inline GroupChoice readChoice(wire::In& in) {
    GroupChoice c;
    if (!in.flag("joint code bit")) return c;
    c.rice = 1 + static_cast<unsigned>(in.u(kRiceChoiceBits, "joint code"));
    c.masked = in.flag("joint code mask bit");
    if (c.masked) c.mask = static_cast<uint8_t>(in.u(kMaskBits, "joint code mask"));
    return c;
}

// d != 0, in the Rice code of parameter k without its leading '1'.
template <class W>
void writeRiceNonzero(W& w, int32_t d, unsigned k) {
    const auto u = static_cast<uint32_t>(d > 0 ? 2 * d - 2 : -2 * d - 1);
    const uint32_t q = u >> k;
    if (q >= kRiceEscape) {
        w.bits((1u << kRiceEscape) - 1, kRiceEscape);
        w.signedBits(d, kRotationDeltaBits);
        return;
    }
    w.bits((1u << q) - 1, q + 1);  // q ones, then a zero
    if (k > 0) w.bits(u, k);
}

inline int32_t readRiceNonzero(wire::In& in, unsigned k, const char* field) {
    uint32_t q = 0;
    while (q < kRiceEscape && in.flag(field)) ++q;
    if (q == kRiceEscape) return static_cast<int32_t>(in.s(kRotationDeltaBits, field));
    const auto u = static_cast<int32_t>((q << k) | (k > 0 ? in.u(k, field) : 0));
    return (u & 1) ? -(u + 1) / 2 : u / 2 + 1;
}

// What writeRiceNonzero writes for d, and what the table writes (the encoder's cost model).
inline size_t riceNonzeroBits(int32_t d, unsigned k) {
    const auto u = static_cast<uint32_t>(d > 0 ? 2 * d - 2 : -2 * d - 1);
    const uint32_t q = u >> k;
    return q >= kRiceEscape ? kRiceEscape + kRotationDeltaBits : q + 1 + k;
}

inline size_t tableBits(int32_t d, const JointCode& table) {
    for (unsigned cls = 0; cls < kJointDeltaClasses; ++cls)
        if (table[cls] == 0 ? d == 0 : fits(d, table[cls])) return cls + 1 + table[cls];
    return kJointDeltaClasses + kRotationDeltaBits;
}

template <class W>
void writeJointDelta(W& w, int32_t d, const DeltaCode& code) {
    if (code.table == nullptr) {
        w.boolean(d != 0);
        if (d != 0) writeRiceNonzero(w, d, code.k);
        return;
    }
    const JointCode& table = *code.table;
    for (unsigned cls = 0; cls < kJointDeltaClasses; ++cls) {
        const unsigned bits = table[cls];
        if (bits == 0 ? d == 0 : fits(d, bits)) {
            w.bits((1u << cls) - 1, cls + 1);  // cls ones, then a zero
            if (bits > 0) w.signedBits(d, bits);
            return;
        }
    }
    w.bits((1u << kJointDeltaClasses) - 1, kJointDeltaClasses);
    w.signedBits(d, kRotationDeltaBits);
}

inline int32_t readJointDelta(wire::In& in, const char* field, const DeltaCode& code) {
    if (code.table == nullptr) return in.flag(field) ? readRiceNonzero(in, code.k, field) : 0;
    const JointCode& table = *code.table;
    unsigned cls = 0;
    while (cls < kJointDeltaClasses && in.flag(field)) ++cls;
    const unsigned bits = cls < kJointDeltaClasses ? table[cls] : kRotationDeltaBits;
    return bits == 0 ? 0 : static_cast<int32_t>(in.s(bits, field));
}

// Which components of v differ from ref (bit i: component i).
inline uint8_t changedMask(const QuantRotation& v, const QuantRotation& ref) {
    uint8_t m = 0;
    for (int i = 0; i < 3; ++i)
        if (v.c[i] != ref.c[i]) m = static_cast<uint8_t>(m | (1u << i));
    return m;
}

// A joint's rotation against its reference (the baseline's, or a mix's prediction, which keeps
// the baseline's dropped component). `largestBits`: the Pose has a joint whose dropped component
// changed, so every changed joint says with 1 bit whether its own did (then the full rotation
// follows); without it the dropped component is the reference's.
template <class W>
void writeJointRotation(W& w, const QuantRotation& v, const QuantRotation& ref, bool largestBits,
                        const DeltaCode& code) {
    if (largestBits) {
        w.boolean(v.largest != ref.largest);
        if (v.largest != ref.largest) {
            putRotation(w, v);
            return;
        }
    }
    if (!code.masked) {
        for (int i = 0; i < 3; ++i) writeJointDelta(w, v.c[i] - ref.c[i], code);
        return;
    }
    const uint8_t mask = changedMask(v, ref);
    w.boolean(mask != code.mask);
    if (mask != code.mask) w.bits(mask, kMaskBits);
    for (int i = 0; i < 3; ++i)
        if (mask & (1u << i)) writeRiceNonzero(w, v.c[i] - ref.c[i], code.k);
}

// v holds the reference on entry.
inline bool readJointRotation(wire::In& in, QuantRotation& v, bool largestBits, const DeltaCode& code) {
    const char* field = "joint rotation";
    if (largestBits && in.flag(field)) {
        v = in.rotation(field);
        return in.ok();
    }
    uint8_t mask = 7;
    if (code.masked) mask = in.flag(field) ? static_cast<uint8_t>(in.u(kMaskBits, field)) : code.mask;
    for (int i = 0; i < 3; ++i) {
        if (!(mask & (1u << i))) continue;
        const int32_t d = code.masked ? readRiceNonzero(in, code.k, field) : readJointDelta(in, field, code);
        if (!in.ok() || !addToComponent(in, v, i, d, field)) return false;
    }
    return true;
}

}  // namespace posesynth::net::joint
