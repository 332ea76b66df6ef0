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
