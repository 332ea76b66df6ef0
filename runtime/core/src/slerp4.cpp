// slerpShortestInPlace (math.hpp): the mixer's per-joint slerp four joints at a time. Each lane
// does exactly what slerpShortest does for one pair, operation for operation and in the same
// order (IEEE single precision, no contraction into fused multiply-adds on the default target),
// so the results are the same bits; only the sign choice (a sign-bit flip), the half choice and
// the final normalisation's guard become lane masks instead of branches (a block whose lanes all
// pass the guard skips its selects). GCC/Clang vector extensions: no
// intrinsics header, any target (a target without vector units runs the same code per lane).
#include "posesynth/core/math.hpp"

#include <climits>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace posesynth::core {

namespace {

typedef float Float4 __attribute__((vector_size(16)));
typedef int32_t Int4 __attribute__((vector_size(16)));

inline Float4 splat(float v) {
    return Float4{v, v, v, v};
}

// a where the lane's mask is set, else b.
inline Float4 select(Int4 mask, Float4 a, Float4 b) {
    Int4 ia, ib;
    std::memcpy(&ia, &a, sizeof ia);
    std::memcpy(&ib, &b, sizeof ib);
    const Int4 r = (mask & ia) | (~mask & ib);
    Float4 out;
    std::memcpy(&out, &r, sizeof out);
    return out;
}

// v with the sign bits of `bits` flipped (exact negation where they are set).
inline Float4 flipSigns(Float4 v, Int4 bits) {
    Int4 iv;
    std::memcpy(&iv, &v, sizeof iv);
    iv ^= bits;
    Float4 out;
    std::memcpy(&out, &iv, sizeof out);
    return out;
}

// Whether every lane's mask is set.
inline bool allSet(Int4 mask) {
#if defined(__SSE__)
    Float4 f;
    std::memcpy(&f, &mask, sizeof f);
    return __builtin_ia32_movmskps(f) == 0xF;
#else
    return (mask[0] & mask[1] & mask[2] & mask[3]) != 0;
#endif
}

inline Float4 sqrt4(Float4 v) {
#if defined(__SSE__)
    return __builtin_ia32_sqrtps(v);  // correctly rounded, as std::sqrt
#else
    return Float4{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}

inline Float4 loadQuat(const Quat& q) {
    Float4 v;
    std::memcpy(&v, &q, sizeof v);
    return v;
}
inline void storeQuat(Quat& q, Float4 v) {
    std::memcpy(&q, &v, sizeof v);
}

// Lanes (a0, b0, a1, b1) and (a2, b2, a3, b3) of two vectors: the steps of a 4x4 transpose.
inline Float4 interleaveLow(Float4 a, Float4 b) {
    return Float4{a[0], b[0], a[1], b[1]};
}
inline Float4 interleaveHigh(Float4 a, Float4 b) {
    return Float4{a[2], b[2], a[3], b[3]};
}
inline Float4 lowHalves(Float4 a, Float4 b) {
    return Float4{a[0], a[1], b[0], b[1]};
}
inline Float4 highHalves(Float4 a, Float4 b) {
    return Float4{a[2], a[3], b[2], b[3]};
}

// Four quaternions, one component per vector. Quat keeps x, y, z, w in that order (GLM's default
// layout, checked below), so a 4x4 transpose turns four of them into the components and back.
struct Quat4 {
    Float4 w, x, y, z;
    static Quat4 fromRows(Float4 r0, Float4 r1, Float4 r2, Float4 r3) {
        const Float4 t0 = interleaveLow(r0, r1), t1 = interleaveLow(r2, r3);    // x0 x1 y0 y1 | x2 x3 y2 y3
        const Float4 t2 = interleaveHigh(r0, r1), t3 = interleaveHigh(r2, r3);  // z0 z1 w0 w1 | z2 z3 w2 w3
        return {highHalves(t2, t3), lowHalves(t0, t1), highHalves(t0, t1), lowHalves(t2, t3)};
    }
    static Quat4 load(const Quat* q) {
        return fromRows(loadQuat(q[0]), loadQuat(q[1]), loadQuat(q[2]), loadQuat(q[3]));
    }
    // The first count < 4 quaternions, the other lanes the identity (nothing read past count).
    static Quat4 loadFirst(const Quat* q, size_t count) {
        const Float4 identity = loadQuat(kIdentityQuat);
        return fromRows(loadQuat(q[0]), count > 1 ? loadQuat(q[1]) : identity, count > 2 ? loadQuat(q[2]) : identity,
                        identity);
    }
    void rows(Float4 (&r)[4]) const {
        const Float4 t0 = interleaveLow(x, y), t1 = interleaveLow(z, w);    // x0 y0 x1 y1 | z0 w0 z1 w1
        const Float4 t2 = interleaveHigh(x, y), t3 = interleaveHigh(z, w);  // x2 y2 x3 y3 | z2 w2 z3 w3
        r[0] = lowHalves(t0, t1);
        r[1] = highHalves(t0, t1);
        r[2] = lowHalves(t2, t3);
        r[3] = highHalves(t2, t3);
    }
    void store(Quat* q) const {
        Float4 r[4];
        rows(r);
        for (size_t k = 0; k < 4; ++k) storeQuat(q[k], r[k]);
    }
    void storeFirst(Quat* q, size_t count) const {
        Float4 r[4];
        rows(r);
        for (size_t k = 0; k < count; ++k) storeQuat(q[k], r[k]);
    }
};
static_assert(sizeof(Quat) == 4 * sizeof(float) && offsetof(Quat, x) == 0 && offsetof(Quat, y) == 4 &&
                  offsetof(Quat, z) == 8 && offsetof(Quat, w) == 12,
              "Quat4 expects GLM's x, y, z, w layout");

// The series weights of four lanes at x (detail::seriesBlend's loop, per-lane coefficients):
// both series of a block at once (the outer operand's and the midpoint's), unrolled so that the
// two independent Horner chains overlap; each is evaluated in seriesBlend's order.
inline Float4 row(const float (&terms)[4]) {
    Float4 c;
    std::memcpy(&c, terms, sizeof c);
    return c;
}
__attribute__((always_inline)) inline void series4(const SlerpLanes& lanes, Float4 u, Float4& outer, Float4& middle) {
    Float4 wp = row(lanes.outer[SlerpTable::kTerms - 1]);
    Float4 wm = row(lanes.middle[SlerpTable::kTerms - 1]);
#pragma GCC unroll 8
    for (int i = SlerpTable::kTerms - 2; i >= 0; --i) {
        wp = wp * u + row(lanes.outer[i]);
        wm = wm * u + row(lanes.middle[i]);
    }
    outer = wp;
    middle = wm;
}

// slerpShortest on four lanes. Below the midpoint a lane blends (a, m) as seriesBlend(a, m) does;
// above it, seriesBlend(m, b) computes wa * m + wb * b, which is here wb * b + wa * m with b as
// the outer operand: the same products, added in the other order, which IEEE addition does not
// tell apart. So each lane gives slerpShortest's bits.
__attribute__((always_inline)) inline Quat4 slerpShortest4(const Quat4& a, const Quat4& bIn, const SlerpLanes& lanes) {
    const Float4 d = a.w * bIn.w + a.x * bIn.x + a.y * bIn.y + a.z * bIn.z;
    // slerpShortest multiplies by sign = d < 0 ? -1 : 1, which is exact: negation where d < 0
    // (then no component of b is NaN, or d would be), b itself elsewhere.
    const Int4 flip = (d < 0.0f) & Int4{INT32_MIN, INT32_MIN, INT32_MIN, INT32_MIN};
    const Quat4 b{flipSigns(bIn.w, flip), flipSigns(bIn.x, flip), flipSigns(bIn.y, flip), flipSigns(bIn.z, flip)};
    const Float4 x = flipSigns(d, flip);
    const Float4 invLen = 1.0f / sqrt4(2.0f + 2.0f * x);
    const Quat4 m{(a.w + b.w) * invLen, (a.x + b.x) * invLen, (a.y + b.y) * invLen, (a.z + b.z) * invLen};
    const Float4 xHalf = (1.0f + x) * invLen;
    Int4 upper;
    std::memcpy(&upper, lanes.upper, sizeof upper);
    const Quat4 p{select(upper, b.w, a.w), select(upper, b.x, a.x), select(upper, b.y, a.y), select(upper, b.z, a.z)};
    const Float4 u = xHalf - 1.0f;
    Float4 wp, wm;
    series4(lanes, u, wp, wm);
    const Quat4 r{wp * p.w + wm * m.w, wp * p.x + wm * m.x, wp * p.y + wm * m.y, wp * p.z + wm * m.z};
    const Float4 len2 = r.w * r.w + r.x * r.x + r.y * r.y + r.z * r.z;
    const Int4 nonZero = len2 > 0.0f;
    if (allSet(nonZero)) {  // the usual case: no lane needs the identity
        const Float4 inv = 1.0f / sqrt4(len2);
        return {r.w * inv, r.x * inv, r.y * inv, r.z * inv};
    }
    const Float4 inv = 1.0f / sqrt4(select(nonZero, len2, splat(1.0f)));
    return {select(nonZero, r.w * inv, splat(kIdentityQuat.w)), select(nonZero, r.x * inv, splat(kIdentityQuat.x)),
            select(nonZero, r.y * inv, splat(kIdentityQuat.y)), select(nonZero, r.z * inv, splat(kIdentityQuat.z))};
}

// The last count < 4 joints as one padded group of lanes (identity in the unused lanes).
void slerpTail(Quat* dst, const Quat* a, const Quat* b, size_t count, const SlerpLanes& lanes) {
    slerpShortest4(Quat4::loadFirst(a, count), Quat4::loadFirst(b, count), lanes).storeFirst(dst, count);
}

}  // namespace

void SlerpLanes::set(size_t lane, const SlerpTable& table) {
    const float* o = table.upperHalf ? table.halfB : table.halfA;
    const float* m = table.upperHalf ? table.halfA : table.halfB;
    for (int i = 0; i < SlerpTable::kTerms; ++i) {
        outer[i][lane] = o[i];
        middle[i][lane] = m[i];
    }
    upper[lane] = table.upperHalf ? -1 : 0;
}

void setSlerpLanes(SlerpLanes* blocks, size_t first, size_t count, const SlerpTable& table) {
    const float* o = table.upperHalf ? table.halfB : table.halfA;
    const float* m = table.upperHalf ? table.halfA : table.halfB;
    const int32_t upper = table.upperHalf ? -1 : 0;
    // One lane: its column of each term (the joints of a block that belong to other groups keep theirs).
    const auto setLane = [&](size_t k) {
        SlerpLanes& block = blocks[k / 4];
        const size_t lane = k % 4;
#pragma GCC unroll 8
        for (int i = 0; i < SlerpTable::kTerms; ++i) {
            block.outer[i][lane] = o[i];
            block.middle[i][lane] = m[i];
        }
        block.upper[lane] = upper;
    };
    size_t k = first;
    const size_t end = first + count;
    for (; k < end && k % 4 != 0; ++k) setLane(k);
    const Int4 upper4{upper, upper, upper, upper};
    for (; k + 4 <= end; k += 4) {  // whole blocks: a row of four equal values per term
        SlerpLanes& block = blocks[k / 4];
#pragma GCC unroll 8
        for (int i = 0; i < SlerpTable::kTerms; ++i) {
            const Float4 ro = splat(o[i]), rm = splat(m[i]);
            std::memcpy(block.outer[i], &ro, sizeof ro);
            std::memcpy(block.middle[i], &rm, sizeof rm);
        }
        std::memcpy(block.upper, &upper4, sizeof upper4);
    }
    for (; k < end; ++k) setLane(k);
}

void slerpShortestInPlace(Quat* dst, const Quat* src, size_t count, const SlerpTable& table) {
    SlerpLanes lanes;
    for (size_t lane = 0; lane < 4; ++lane) lanes.set(lane, table);
    size_t k = 0;
    for (; k + 4 <= count; k += 4) slerpShortest4(Quat4::load(dst + k), Quat4::load(src + k), lanes).store(dst + k);
    if (k < count) slerpTail(dst + k, dst + k, src + k, count - k, lanes);
}

void slerpShortestLanes(Quat* dst, const Quat* a, const Quat* b, size_t count, const SlerpLanes* lanes) {
    // The last count % 4 joints first: they do not depend on the blocks, so their latency overlaps
    // the blocks' work instead of ending the run.
    const size_t whole = count / 4 * 4;
    if (whole < count) slerpTail(dst + whole, a + whole, b + whole, count - whole, lanes[whole / 4]);
    size_t k = 0;
    for (; k + 8 <= count; k += 8, lanes += 2) {
        const Quat4 a0 = Quat4::load(a + k), b0 = Quat4::load(b + k);
        const Quat4 a1 = Quat4::load(a + k + 4), b1 = Quat4::load(b + k + 4);
        const Quat4 r0 = slerpShortest4(a0, b0, lanes[0]);
        const Quat4 r1 = slerpShortest4(a1, b1, lanes[1]);
        r0.store(dst + k);
        r1.store(dst + k + 4);
    }
    if (k < whole) slerpShortest4(Quat4::load(a + k), Quat4::load(b + k), *lanes).store(dst + k);
}

void slerpShortestLanes(Quat* dst, const Quat* src, size_t count, const SlerpLanes* lanes) {
    slerpShortestLanes(dst, dst, src, count, lanes);
}

}  // namespace posesynth::core
