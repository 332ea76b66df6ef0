// Quantisation error bounds: rotation <= 0.1 degree (worst case over a random sweep and over the
// region where the bound is tight), position <= 1 mm; decoding always yields a unit rotation.

#include "posesynth/net/quantise.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

using namespace posesynth;
using namespace posesynth::net;

namespace {

// Angle of the rotation between a and b in degrees, computed in double from the relative
// rotation's vector part (well conditioned at small angles, unlike acos of the dot product).
double angleDegrees(const core::Quat& a, const core::Quat& b) {
    const double aw = a.w, ax = a.x, ay = a.y, az = a.z;
    const double bw = b.w, bx = b.x, by = b.y, bz = b.z;
    const double la = std::sqrt(aw * aw + ax * ax + ay * ay + az * az);
    const double lb = std::sqrt(bw * bw + bx * bx + by * by + bz * bz);
    // conj(a) * b
    const double w = (aw * bw + ax * bx + ay * by + az * bz) / (la * lb);
    const double x = (aw * bx - ax * bw - ay * bz + az * by) / (la * lb);
    const double y = (aw * by + ax * bz - ay * bw - az * bx) / (la * lb);
    const double z = (aw * bz - ax * by + ay * bx - az * bw) / (la * lb);
    const double s = std::sqrt(x * x + y * y + z * z);
    return 2.0 * std::atan2(s, std::fabs(w)) * 180.0 / 3.14159265358979323846;
}

core::Quat randomUnit(std::mt19937_64& rng) {
    std::normal_distribution<float> n;
    core::Quat q(n(rng), n(rng), n(rng), n(rng));
    return glm::normalize(q);
}

double roundTripError(const core::Quat& q) {
    return angleDegrees(q, dequantiseRotation(quantiseRotation(q)));
}

}  // namespace

TEST(Quantise, RotationErrorBelowATenthOfADegreeOverARandomSweep) {
    std::mt19937_64 rng(20261217);
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) worst = std::max(worst, roundTripError(randomUnit(rng)));
    std::printf("rotation error, random sweep: worst %.4f deg\n", worst);
    EXPECT_LT(worst, 0.1);
    EXPECT_GT(worst, 0.01);  // the sweep does reach the grid's scale (not a vacuous pass)
}

TEST(Quantise, RotationErrorBelowATenthOfADegreeWhereTheBoundIsTight) {
    // The dropped component's reconstruction amplifies errors most when all four components are
    // close to 1/2; sweep that neighbourhood densely, at every largest-component index and sign.
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<float> jitter(-0.02f, 0.02f);
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) {
        core::Quat q(0.5f + jitter(rng), 0.5f + jitter(rng), 0.5f + jitter(rng), 0.5f + jitter(rng));
        if (i & 1) q.x = -q.x;
        if (i & 2) q.w = -q.w;
        if (i & 4) q.z = -q.z;
        worst = std::max(worst, roundTripError(glm::normalize(q)));
    }
    std::printf("rotation error, near |w|=|x|=|y|=|z|: worst %.4f deg\n", worst);
    EXPECT_LT(worst, 0.1);
}

TEST(Quantise, IdentityIsExactAndSignDoesNotMatter) {
    const QuantRotation id = quantiseRotation(core::kIdentityQuat);
    EXPECT_EQ(id, kIdentityRotation);
    const core::Quat back = dequantiseRotation(id);
    EXPECT_EQ(back.w, 1.0f);
    EXPECT_EQ(back.x, 0.0f);
    EXPECT_EQ(back.y, 0.0f);
    EXPECT_EQ(back.z, 0.0f);

    std::mt19937_64 rng(3);
    for (int i = 0; i < 1000; ++i) {
        const core::Quat q = randomUnit(rng);
        EXPECT_EQ(quantiseRotation(q), quantiseRotation(-q));
        const QuantRotation qq = quantiseRotation(q);
        // The dropped component is decoded positive.
        const core::Quat d = dequantiseRotation(qq);
        const float comps[4] = {d.w, d.x, d.y, d.z};
        EXPECT_GE(comps[qq.largest], 0.0f);
    }
}

TEST(Quantise, NonUnitAndBadRotationsAreNormalisedOrReplacedAndFlagged) {
    bool clamped = false;
    const QuantRotation scaled = quantiseRotation(core::Quat(2.0f, 0.0f, 2.0f, 0.0f), &clamped);
    EXPECT_FALSE(clamped);
    EXPECT_LT(angleDegrees(dequantiseRotation(scaled), glm::normalize(core::Quat(1, 0, 1, 0))), 0.1);

    clamped = false;
    EXPECT_EQ(quantiseRotation(core::Quat(NAN, 0, 0, 0), &clamped), kIdentityRotation);
    EXPECT_TRUE(clamped);
    clamped = false;
    EXPECT_EQ(quantiseRotation(core::Quat(0, 0, 0, 0), &clamped), kIdentityRotation);
    EXPECT_TRUE(clamped);
}

TEST(Quantise, EveryIntegerCombinationDecodesToAFiniteUnitRotation) {
    // Including integers the encoder never produces (-1024, three large components).
    std::mt19937_64 rng(11);
    for (int i = 0; i < 200000; ++i) {
        QuantRotation q;
        q.largest = static_cast<uint8_t>(rng() % 4);
        for (int16_t& c : q.c) c = static_cast<int16_t>(static_cast<int>(rng() % 2048) - 1024);
        if (i < 8) {
            for (int16_t& c : q.c) c = (i & 1) ? -1024 : 1023;
        }
        const core::Quat d = dequantiseRotation(q);
        ASSERT_TRUE(core::isFinite(d));
        const float len = std::sqrt(d.w * d.w + d.x * d.x + d.y * d.y + d.z * d.z);
        ASSERT_NEAR(len, 1.0f, 1e-5f);
    }
}

TEST(Quantise, PositionErrorAtMostOneMillimetreInRange) {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<float> world(-31.9f, 31.9f);
    float worst = 0.0f;
    float worstDistance = 0.0f;
    for (int i = 0; i < 200000; ++i) {
        const core::Vec3 p(world(rng), world(rng), world(rng));
        bool clamped = false;
        const core::Vec3 back = dequantisePosition(quantisePosition(p, kWorldPositionBits, &clamped));
        ASSERT_FALSE(clamped);
        for (int k = 0; k < 3; ++k) worst = std::max(worst, std::fabs(back[k] - p[k]));
        worstDistance = std::max(worstDistance, glm::length(back - p));
    }
    std::printf("position error: worst %.3f mm per axis, %.3f mm as a distance\n", worst * 1000.0f, worstDistance * 1000.0f);
    EXPECT_LE(worstDistance, 0.001f);  // the documented bound is on the distance, not per axis
    EXPECT_LE(worst, 0.0005f);
    EXPECT_GT(worst, 0.00045f);  // the step really is about 1 mm
}

TEST(Quantise, PositionsOutsideTheRangeAreClampedAndFlagged) {
    bool clamped = false;
    QuantPosition q = quantisePosition({40.0f, -40.0f, 1.0f}, kWorldPositionBits, &clamped);
    EXPECT_TRUE(clamped);
    EXPECT_EQ(q.c[0], positionMax(kWorldPositionBits));
    EXPECT_EQ(q.c[1], -positionMax(kWorldPositionBits) - 1);
    EXPECT_EQ(q.c[2], 1024);
    const core::Vec3 back = dequantisePosition(q);
    EXPECT_NEAR(back.x, 32.0f, 0.002f);
    EXPECT_EQ(back.y, -32.0f);

    clamped = false;
    q = quantisePosition({INFINITY, NAN, 0.5f}, kWorldPositionBits, &clamped);
    EXPECT_TRUE(clamped);
    EXPECT_EQ(q.c[0], 0);
    EXPECT_EQ(q.c[1], 0);

    clamped = false;
    quantisePosition({7.9f, -7.9f, 0.0f}, kPelvisOffsetBits, &clamped);
    EXPECT_FALSE(clamped);
    quantisePosition({8.1f, 0.0f, 0.0f}, kPelvisOffsetBits, &clamped);
    EXPECT_TRUE(clamped);
}
