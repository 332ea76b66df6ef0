#pragma once
// Small math vocabulary shared by every module. Conventions (docs/pose.md):
// right-handed, +Y up, an avatar at rest faces +Z with its left side on +X, metres.

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>

#include <cmath>
#include <cstddef>

namespace posesynth::core {

using Vec3 = glm::vec3;
using Quat = glm::quat;  // glm::quat(w, x, y, z)

inline constexpr Quat kIdentityQuat{1.0f, 0.0f, 0.0f, 0.0f};

// A rigid transform: first rotate, then translate. T_A_B maps points in B to A.
struct Transform {
    Vec3 position{0.0f};
    Quat rotation{kIdentityQuat};
};

inline Transform operator*(const Transform& a, const Transform& b) {
    return {a.position + a.rotation * b.position, a.rotation * b.rotation};
}

inline Vec3 transformPoint(const Transform& t, const Vec3& p) {
    return t.position + t.rotation * p;
}

inline Transform inverse(const Transform& t) {
    const Quat inv = glm::conjugate(t.rotation);
    return {inv * -t.position, inv};
}

inline bool isFinite(const Vec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}
inline bool isFinite(const Quat& q) {
    return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}

// Spherical linear interpolation along the shorter arc; t = 0 gives a, t = 1 gives b (or -b,
// which is the same rotation). Inputs need not be exactly unit; the result is unit.
Quat slerpShortest(Quat a, Quat b, float t);

// Slerp for one fixed t applied to many quaternion pairs (the mixer's inner loop). For the
// shorter-arc angle theta between a and b with cos(theta) = x, the weights
// sin((1-t)theta)/sin(theta) and sin(t theta)/sin(theta) are evaluated as the series
// sum_i c_i(t) (x-1)^i with c_0 = t, c_i = c_(i-1) (t^2 - i^2) / (i (2i+1)), truncated after
// kTerms terms (error < 2e-6 for cos >= 0.707, before the final normalisation). Pairs are split at the midpoint m
// of a and b (cos of the half angle >= 0.707) and the series runs on (a, m) or (m, b) with
// t' = 2t or 2t - 1, so every angle takes the same path. No trigonometry per pair.
struct SlerpTable {
    static constexpr int kTerms = 6;
    float t = 0.0f;
    bool upperHalf = false;  // t >= 0.5: interpolate on (m, b), else on (a, m)
    float halfA[kTerms]{};   // series of sin((1-t')theta)/sin(theta) for t' = 2t or 2t - 1
    float halfB[kTerms]{};   // series of sin(t' theta)/sin(theta)
    static SlerpTable make(float t);
};

namespace detail {
// Normalised wa*p + wb*q with the series weights at x = cos(angle between p and q), x >= 0.7.
inline Quat seriesBlend(const Quat& p, const Quat& q, float x, const float* forA, const float* forB) {
    const float u = x - 1.0f;
    float wa = forA[SlerpTable::kTerms - 1];
    float wb = forB[SlerpTable::kTerms - 1];
    for (int i = SlerpTable::kTerms - 2; i >= 0; --i) {
        wa = wa * u + forA[i];
        wb = wb * u + forB[i];
    }
    const Quat r{wa * p.w + wb * q.w, wa * p.x + wb * q.x, wa * p.y + wb * q.y, wa * p.z + wb * q.z};
    const float len2 = r.w * r.w + r.x * r.x + r.y * r.y + r.z * r.z;
    return len2 > 0.0f ? r * (1.0f / std::sqrt(len2)) : kIdentityQuat;
}
}  // namespace detail

// Inline: it is the body of the mixer's per-joint loop. Branch-free in the data: every pair is
// split at its midpoint (so the series always runs at cos >= 0.707), which costs one square root
// but never mispredicts on poses whose angles vary from joint to joint.
inline Quat slerpShortest(const Quat& a, const Quat& bIn, const SlerpTable& table) {
    const float d = a.w * bIn.w + a.x * bIn.x + a.y * bIn.y + a.z * bIn.z;
    const float sign = d < 0.0f ? -1.0f : 1.0f;
    const Quat b = bIn * sign;
    const float x = d * sign;
    // |a + b|^2 = 2 + 2x >= 2, so the midpoint is well defined.
    const Quat sum{a.w + b.w, a.x + b.x, a.y + b.y, a.z + b.z};
    const float invLen = 1.0f / std::sqrt(2.0f + 2.0f * x);
    const Quat m = sum * invLen;
    const float xHalf = (1.0f + x) * invLen;
    return table.upperHalf ? detail::seriesBlend(m, b, xHalf, table.halfA, table.halfB)
                           : detail::seriesBlend(a, m, xHalf, table.halfA, table.halfB);
}

// dst[k] = slerpShortest(dst[k], src[k], table) for k < count, bit for bit the same results, four
// joints at a time (the same operations in the same order on each lane: runtime/core/src/slerp4.cpp).
void slerpShortestInPlace(Quat* dst, const Quat* src, size_t count, const SlerpTable& table);

// Four joints' slerp tables, one lane each, in the form the four-lane slerp reads: per lane the
// series of the blend's outer operand (a below the midpoint, b above it) and of the midpoint,
// and whether the lane is in the upper half. A lane never set blends to the identity.
struct SlerpLanes {
    float outer[SlerpTable::kTerms][4]{};
    float middle[SlerpTable::kTerms][4]{};
    int32_t upper[4]{};  // all bits set: the table's upperHalf
    void set(size_t lane, const SlerpTable& table);
};
// Lanes [first, first + count) of the blocks (lane k is lane k % 4 of blocks[k / 4]) set to table.
void setSlerpLanes(SlerpLanes* blocks, size_t first, size_t count, const SlerpTable& table);

// dst[k] = slerpShortest(dst[k], src[k], T_k) for k < count, where T_k is lane k % 4 of
// lanes[k / 4]: each joint its own table, bit for bit the same results as slerpShortest (what
// the mixer runs over a whole Pose whose groups have different weights).
void slerpShortestLanes(Quat* dst, const Quat* src, size_t count, const SlerpLanes* lanes);
// dst[k] = slerpShortest(a[k], b[k], T_k), the same bits: the mixer's first two contributors of a
// group in one pass, without copying the first into dst. a may be dst (then this is the above).
void slerpShortestLanes(Quat* dst, const Quat* a, const Quat* b, size_t count, const SlerpLanes* lanes);

// Angle of the rotation that takes a to b, in radians, in [0, pi].
float angleBetween(const Quat& a, const Quat& b);

// Rotation from Euler angles in degrees, applied about the fixed X, then Y, then Z axes
// (q = Rz * Ry * Rx). This is the convention of every Euler triple in experiment files.
Quat quatFromEulerDegrees(const Vec3& degrees);

// Rotation from an axis (need not be unit) and an angle in radians.
Quat quatFromAxisAngle(const Vec3& axis, float radians);

// The rotation R' = M R M for the reflection M across the plane through the origin with unit
// normal n. Components of the rotation axis perpendicular to n change sign.
Quat reflectRotation(const Quat& q, const Vec3& unitNormal);

// Reflection of point p across the plane through planePoint with unit normal n.
Vec3 reflectPoint(const Vec3& p, const Vec3& planePoint, const Vec3& unitNormal);

// The proper rotation equal to the product of reflections M_a * M_b (a, b unit normals).
Quat rotationFromTwoReflections(const Vec3& unitA, const Vec3& unitB);

}  // namespace posesynth::core
