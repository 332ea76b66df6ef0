#pragma once
// Small math vocabulary shared by every module. Conventions (docs/pose.md):
// right-handed, +Y up, an avatar at rest faces +Z with its left side on +X, metres.

#include <glm/gtc/quaternion.hpp>
#include <glm/vec3.hpp>

#include <cmath>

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

inline Vec3 transformPoint(const Transform& t, const Vec3& p) { return t.position + t.rotation * p; }

inline Transform inverse(const Transform& t) {
    const Quat inv = glm::conjugate(t.rotation);
    return {inv * -t.position, inv};
}

inline bool isFinite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
inline bool isFinite(const Quat& q) {
    return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}

// Spherical linear interpolation along the shorter arc; t = 0 gives a, t = 1 gives b (or -b,
// which is the same rotation). Inputs need not be exactly unit; the result is unit.
Quat slerpShortest(Quat a, Quat b, float t);

// Slerp for one fixed t applied to many quaternion pairs (the mixer's inner loop). For the
// shorter-arc angle theta between a and b with cos(theta) = x >= 0.5, the weights
// sin((1-t)theta)/sin(theta) and sin(t theta)/sin(theta) are evaluated as the series
// sum_i c_i(t) (x-1)^i with c_0 = t, c_i = c_(i-1) (t^2 - i^2) / (i (2i+1)), truncated after
// kTerms terms (error < 2e-6 before the final normalisation). Wider angles are split at the
// midpoint m of a and b (cos of the half angle >= 0.707) and the same series runs on (a, m) or
// (m, b) with t' = 2t or 2t - 1, so every angle takes the fast path. No trigonometry per pair.
struct SlerpTable {
    static constexpr int kTerms = 8;
    float t = 0.0f;
    float forA[kTerms]{};   // series of sin((1-t)theta)/sin(theta)
    float forB[kTerms]{};   // series of sin(t theta)/sin(theta)
    bool upperHalf = false;  // t >= 0.5: wide pairs interpolate on (m, b), else on (a, m)
    float halfA[kTerms]{};  // the same series for t' = 2t or 2t - 1
    float halfB[kTerms]{};
    static SlerpTable make(float t);
};

namespace detail {
// Normalised wa*p + wb*q with the series weights at x = cos(angle between p and q), x >= 0.5.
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

// Inline: it is the body of the mixer's per-joint loop.
inline Quat slerpShortest(const Quat& a, const Quat& bIn, const SlerpTable& table) {
    float x = a.w * bIn.w + a.x * bIn.x + a.y * bIn.y + a.z * bIn.z;
    const Quat b = x < 0.0f ? -bIn : bIn;
    x = std::abs(x);
    if (x >= 0.5f) return detail::seriesBlend(a, b, x, table.forA, table.forB);
    // Wide pair: split at the midpoint; |a + b|^2 = 2 + 2x >= 2, so m is well defined.
    const Quat sum{a.w + b.w, a.x + b.x, a.y + b.y, a.z + b.z};
    const float len = std::sqrt(sum.w * sum.w + sum.x * sum.x + sum.y * sum.y + sum.z * sum.z);
    const Quat m = sum * (1.0f / len);
    const float xHalf = (1.0f + x) / len;
    return table.upperHalf ? detail::seriesBlend(m, b, xHalf, table.halfA, table.halfB)
                           : detail::seriesBlend(a, m, xHalf, table.halfA, table.halfB);
}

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
