#pragma once
// Shared helpers of the core unit tests: random rotations, comparisons up to the quaternion sign,
// and a reference slerp written independently of the implementation (axis-angle of the relative
// rotation), so tests never compare the implementation with itself.

#include "posesynth/core/math.hpp"
#include "posesynth/core/pose.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/mat3x3.hpp>

#include <cmath>
#include <random>
#include <string>

namespace posesynth::test {

using core::Quat;
using core::Vec3;

inline constexpr float kPi = 3.14159265358979323846f;

inline float deg(float degrees) {
    return degrees * kPi / 180.0f;
}

// Uniformly distributed unit quaternion (normalised 4D Gaussian).
inline Quat randomRotation(std::mt19937& rng) {
    std::normal_distribution<float> n(0.0f, 1.0f);
    for (;;) {
        const Quat q{n(rng), n(rng), n(rng), n(rng)};
        const float len = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
        if (len > 1e-3f) return Quat{q.w / len, q.x / len, q.y / len, q.z / len};
    }
}

inline Vec3 randomUnitVector(std::mt19937& rng) {
    std::normal_distribution<float> n(0.0f, 1.0f);
    for (;;) {
        const Vec3 v{n(rng), n(rng), n(rng)};
        const float len = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
        if (len > 1e-3f) return v / len;
    }
}

inline Vec3 randomVector(std::mt19937& rng, float range) {
    std::uniform_real_distribution<float> u(-range, range);
    return {u(rng), u(rng), u(rng)};
}

// Axis-angle rotation built from its definition (not via the implementation's helper).
inline Quat axisAngle(Vec3 axis, float radians) {
    axis /= std::sqrt(axis.x * axis.x + axis.y * axis.y + axis.z * axis.z);
    const float s = std::sin(radians / 2.0f);
    return Quat{std::cos(radians / 2.0f), axis.x * s, axis.y * s, axis.z * s};
}

// Rotation matrix of a unit quaternion, written out (the standard formula).
inline glm::mat3 matrixOf(const Quat& q) {
    return glm::mat3_cast(glm::normalize(q));
}

// Reflection across the plane through the origin with unit normal n: I - 2 n n^T.
inline glm::mat3 reflectionMatrix(const Vec3& n) {
    glm::mat3 m(1.0f);
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) m[c][r] -= 2.0f * n[r] * n[c];
    return m;
}

inline float maxAbsDiff(const glm::mat3& a, const glm::mat3& b) {
    float d = 0.0f;
    for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) d = std::max(d, std::abs(a[c][r] - b[c][r]));
    return d;
}

// Angle between two rotations in radians, from the relative quaternion.
inline float rotationDistance(const Quat& a, const Quat& b) {
    // atan2 of the relative rotation is well conditioned near 0, unlike acos of the dot product.
    const Quat rel = glm::conjugate(glm::normalize(a)) * glm::normalize(b);
    const float s = std::sqrt(rel.x * rel.x + rel.y * rel.y + rel.z * rel.z);
    return 2.0f * std::atan2(s, std::abs(rel.w));
}

// Reference slerp along the shorter arc: a * exp(t * log(a^-1 b)) via axis-angle.
inline Quat referenceSlerp(const Quat& a, const Quat& b, float t) {
    Quat rel = glm::conjugate(a) * b;
    if (rel.w < 0.0f) rel = -rel;
    const Vec3 v{rel.x, rel.y, rel.z};
    const float s = glm::length(v);
    if (s < 1e-7f) return a;
    const float angle = 2.0f * std::atan2(s, rel.w);
    return glm::normalize(a * axisAngle(v / s, t * angle));
}

inline ::testing::AssertionResult sameRotation(const Quat& a, const Quat& b, float tolRadians = 1e-4f) {
    if (!core::isFinite(a) || !core::isFinite(b)) return ::testing::AssertionFailure() << "non-finite quaternion";
    const float d = rotationDistance(a, b);
    if (d <= tolRadians) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "rotations differ by " << d << " rad: (" << a.w << ", " << a.x << ", "
                                         << a.y << ", " << a.z << ") vs (" << b.w << ", " << b.x << ", " << b.y << ", "
                                         << b.z << ")";
}

inline ::testing::AssertionResult near(const Vec3& a, const Vec3& b, float tol = 1e-5f) {
    if (!core::isFinite(a) || !core::isFinite(b)) return ::testing::AssertionFailure() << "non-finite vector";
    const float d = glm::length(a - b);
    if (d <= tol) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "vectors differ by " << d << ": (" << a.x << ", " << a.y << ", " << a.z
                                         << ") vs (" << b.x << ", " << b.y << ", " << b.z << ")";
}

inline core::Pose randomPose(const core::LayoutPtr& layout, std::mt19937& rng) {
    core::Pose p = core::Pose::rest(layout);
    for (Quat& q : p.joints) q = randomRotation(rng);
    p.anchorPosition = randomVector(rng, 2.0f);
    p.anchorRotation = randomRotation(rng);
    p.pelvisOffset = randomVector(rng, 0.2f);
    return p;
}

inline bool contains(const std::string& text, const std::string& part) {
    return text.find(part) != std::string::npos;
}

}  // namespace posesynth::test
