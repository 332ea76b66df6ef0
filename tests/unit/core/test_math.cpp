// Pose math: slerp, Euler convention, reflections of rotations (docs/pose.md §1, math.hpp).

#include "test_helpers.hpp"

#include "posesynth/core/math.hpp"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <random>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

glm::mat3 rotationMatrix(float radians, const Vec3& axis) {
    return glm::mat3(glm::rotate(glm::mat4(1.0f), radians, axis));
}

}  // namespace

TEST(MathSlerp, EndpointsReturnTheInputs) {
    std::mt19937 rng(1);
    for (int i = 0; i < 100; ++i) {
        const Quat a = randomRotation(rng), b = randomRotation(rng);
        EXPECT_TRUE(sameRotation(slerpShortest(a, b, 0.0f), a, 1e-3f));
        EXPECT_TRUE(sameRotation(slerpShortest(a, b, 1.0f), b, 1e-3f));
    }
}

TEST(MathSlerp, ResultIsUnitEvenForNonUnitInputs) {
    const Quat a = 3.0f * axisAngle({0, 1, 0}, 0.3f);
    const Quat b = 0.5f * axisAngle({1, 0, 0}, 1.1f);
    const Quat r = slerpShortest(a, b, 0.4f);
    EXPECT_NEAR(glm::length(r), 1.0f, 1e-5f);
}

TEST(MathSlerp, TakesTheShortestPathWhateverTheSignOfB) {
    std::mt19937 rng(2);
    for (int i = 0; i < 100; ++i) {
        const Quat a = randomRotation(rng), b = randomRotation(rng);
        for (float t : {0.1f, 0.25f, 0.5f, 0.9f}) {
            const Quat r1 = slerpShortest(a, b, t);
            const Quat r2 = slerpShortest(a, -b, t);
            EXPECT_TRUE(sameRotation(r1, r2, 1e-3f));
            // Shortest path: the result lies at fraction t of the (at most pi) angle from a.
            const float total = rotationDistance(a, b);
            EXPECT_NEAR(rotationDistance(a, r1), t * total, 2e-3f);
            EXPECT_NEAR(rotationDistance(r1, b), (1.0f - t) * total, 2e-3f);
        }
    }
}

TEST(MathSlerp, ShortestPathAboutOneAxis) {
    // 170 deg and -170 deg about Y are 20 deg apart through 180; the midpoint is 180, not 0.
    const Quat a = axisAngle({0, 1, 0}, deg(170.0f));
    const Quat b = axisAngle({0, 1, 0}, deg(-170.0f));
    EXPECT_TRUE(sameRotation(slerpShortest(a, b, 0.5f), axisAngle({0, 1, 0}, deg(180.0f)), 1e-4f));
    EXPECT_TRUE(sameRotation(slerpShortest(a, b, 0.25f), axisAngle({0, 1, 0}, deg(175.0f)), 1e-4f));
}

TEST(MathSlerp, MidpointHalvesTheAngle) {
    std::mt19937 rng(3);
    for (int i = 0; i < 100; ++i) {
        const Quat a = randomRotation(rng), b = randomRotation(rng);
        const Quat m = slerpShortest(a, b, 0.5f);
        const float total = rotationDistance(a, b);
        EXPECT_NEAR(rotationDistance(a, m), total / 2.0f, 2e-3f);
        EXPECT_NEAR(rotationDistance(m, b), total / 2.0f, 2e-3f);
        EXPECT_TRUE(sameRotation(m, referenceSlerp(a, b, 0.5f), 2e-3f));
    }
}

TEST(MathSlerp, MatchesReferenceForNearlyEqualRotations) {
    const Quat a = axisAngle({0, 0, 1}, 0.3f);
    const Quat b = axisAngle({0, 0, 1}, 0.3f + 1e-3f);  // takes the near-parallel branch
    EXPECT_TRUE(sameRotation(slerpShortest(a, b, 0.5f), axisAngle({0, 0, 1}, 0.3f + 0.5e-3f), 1e-5f));
}

TEST(MathAngle, AngleBetweenIsTheRelativeRotationAngle) {
    const Quat a = axisAngle({1, 2, 3}, 0.4f);
    EXPECT_NEAR(angleBetween(a, a * axisAngle({0, 1, 0}, 1.2f)), 1.2f, 1e-3f);
    EXPECT_NEAR(angleBetween(a, -a), 0.0f, 1e-3f);
    EXPECT_NEAR(angleBetween(kIdentityQuat, axisAngle({1, 0, 0}, kPi)), kPi, 1e-3f);
}

TEST(MathAxisAngle, RotatesAboutTheAxis) {
    const Quat q = quatFromAxisAngle({0, 0, 5}, deg(90.0f));  // axis need not be unit
    EXPECT_TRUE(near(q * Vec3{1, 0, 0}, {0, 1, 0}));
    EXPECT_TRUE(sameRotation(quatFromAxisAngle({0, 0, 0}, 1.0f), kIdentityQuat));
}

TEST(MathEuler, SingleAxesFollowTheRightHandRule) {
    EXPECT_TRUE(near(quatFromEulerDegrees({90, 0, 0}) * Vec3{0, 1, 0}, {0, 0, 1}));
    EXPECT_TRUE(near(quatFromEulerDegrees({0, 90, 0}) * Vec3{0, 0, 1}, {1, 0, 0}));
    EXPECT_TRUE(near(quatFromEulerDegrees({0, 0, 90}) * Vec3{1, 0, 0}, {0, 1, 0}));
}

TEST(MathEuler, ConventionIsRzRyRxAgainstGlmMatrices) {
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> angle(-180.0f, 180.0f);
    for (int i = 0; i < 200; ++i) {
        const Vec3 e{angle(rng), angle(rng), angle(rng)};
        const glm::mat3 expected = rotationMatrix(deg(e.z), {0, 0, 1}) * rotationMatrix(deg(e.y), {0, 1, 0}) *
                                   rotationMatrix(deg(e.x), {1, 0, 0});
        EXPECT_LT(maxAbsDiff(matrixOf(quatFromEulerDegrees(e)), expected), 1e-5f) << e.x << " " << e.y << " " << e.z;
    }
    // And it is not the other order: X then Y then Z about fixed axes differs from Rx*Ry*Rz.
    const Vec3 e{30, 40, 50};
    const glm::mat3 wrongOrder =
        rotationMatrix(deg(e.x), {1, 0, 0}) * rotationMatrix(deg(e.y), {0, 1, 0}) * rotationMatrix(deg(e.z), {0, 0, 1});
    EXPECT_GT(maxAbsDiff(matrixOf(quatFromEulerDegrees(e)), wrongOrder), 0.05f);
}

TEST(MathReflection, ReflectRotationEqualsMRMForRandomRotationsAndNormals) {
    std::mt19937 rng(5);
    for (int i = 0; i < 200; ++i) {
        const Quat q = randomRotation(rng);
        const Vec3 n = randomUnitVector(rng);
        const glm::mat3 m = reflectionMatrix(n);
        const glm::mat3 expected = m * matrixOf(q) * m;
        const Quat r = reflectRotation(q, n);
        EXPECT_NEAR(glm::length(r), 1.0f, 1e-4f);
        EXPECT_LT(maxAbsDiff(matrixOf(r), expected), 1e-4f);
    }
}

TEST(MathReflection, ReflectAcrossYZPlaneNegatesYAndZ) {
    const Quat q = glm::normalize(Quat{0.5f, 0.1f, -0.7f, 0.3f});
    const Quat r = reflectRotation(q, {1, 0, 0});
    EXPECT_TRUE(sameRotation(r, Quat{q.w, q.x, -q.y, -q.z}));
}

TEST(MathReflection, ReflectPointAcrossAnOffsetPlane) {
    const Vec3 n = glm::normalize(Vec3{1, 1, 0});
    const Vec3 planePoint{1, 0, 0};
    const Vec3 p{3, 2, 5};
    const Vec3 r = reflectPoint(p, planePoint, n);
    // The midpoint lies on the plane and the segment is along the normal.
    EXPECT_NEAR(glm::dot((p + r) * 0.5f - planePoint, n), 0.0f, 1e-5f);
    EXPECT_NEAR(glm::length(glm::cross(r - p, n)), 0.0f, 1e-5f);
    EXPECT_TRUE(near(r, {-1, -2, 5}));
}

TEST(MathReflection, RotationFromTwoReflectionsEqualsMaMb) {
    std::mt19937 rng(6);
    for (int i = 0; i < 200; ++i) {
        const Vec3 a = randomUnitVector(rng), b = randomUnitVector(rng);
        const glm::mat3 expected = reflectionMatrix(a) * reflectionMatrix(b);
        EXPECT_LT(maxAbsDiff(matrixOf(rotationFromTwoReflections(a, b)), expected), 1e-4f);
    }
    // Two reflections in planes 45 deg apart make a 90 deg rotation about their intersection line.
    const Quat r = rotationFromTwoReflections({1, 0, 0}, glm::normalize(Vec3{1, 1, 0}));
    EXPECT_NEAR(rotationDistance(r, kIdentityQuat), deg(90.0f), 1e-4f);
}

TEST(MathTransform, ComposeAndInverse) {
    const Transform a{{1, 2, 3}, axisAngle({0, 1, 0}, deg(90.0f))};
    const Transform b{{0, 0, 1}, axisAngle({1, 0, 0}, deg(90.0f))};
    // a*b maps a point first by b then by a.
    const Vec3 p{0.5f, -1.0f, 2.0f};
    EXPECT_TRUE(near(transformPoint(a * b, p), transformPoint(a, transformPoint(b, p))));
    // (0,0,1) rotated 90 deg about Y is (1,0,0), then translated by (1,2,3).
    EXPECT_TRUE(near(transformPoint(a, {0, 0, 1}), {2, 2, 3}));
    EXPECT_TRUE(near(transformPoint(inverse(a), transformPoint(a, p)), p));
}

// The mixer's table-driven slerp must agree with the trigonometric one over every angle (both the
// direct series for cos >= 0.5 and the midpoint split below it) and every t.
TEST(SlerpTable, MatchesTrigonometricSlerpOverAllAnglesAndT) {
    std::mt19937 rng(99);
    std::normal_distribution<float> n(0.0f, 1.0f);
    float worst = 0.0f;
    int wide = 0;
    for (int i = 0; i < 20000; ++i) {
        const Quat a = glm::normalize(Quat{n(rng), n(rng), n(rng), n(rng)});
        const Quat b = glm::normalize(Quat{n(rng), n(rng), n(rng), n(rng)});
        const float t = static_cast<float>(i % 101) / 100.0f;
        const Quat fast = posesynth::core::slerpShortest(a, b, posesynth::core::SlerpTable::make(t));
        const Quat exact = posesynth::core::slerpShortest(a, b, t);
        worst = std::max(worst, posesynth::core::angleBetween(fast, exact));
        wide += std::abs(glm::dot(a, b)) < 0.5f ? 1 : 0;
        ASSERT_NEAR(glm::length(fast), 1.0f, 1e-5f);
    }
    EXPECT_LT(worst, 2e-5f);
    EXPECT_GT(wide, 5000);  // the midpoint branch was exercised
}
