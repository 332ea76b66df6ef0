// PoseRemappers and the other built-in converters (remappers.hpp).

#include "test_helpers.hpp"

#include "posesynth/core/remappers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

Status bindOne(Converter& c, const LayoutPtr& in, const LayoutPtr& out) {
    const std::vector<LayoutPtr> layouts{in};
    return c.bind(BindContext{layouts, out});
}

void runOne(Converter& c, const Pose& in, Pose& out, double t = 0.0, uint64_t frame = 0) {
    const Pose* ptr = &in;
    c.run(EvalContext{t, frame}, std::span<const Pose* const>(&ptr, 1), out);
}

Pose runMirror(PoseMirror& mirror, const Pose& in) {
    Pose out = Pose::rest(in.layout);
    runOne(mirror, in, out);
    return out;
}

std::vector<Transform> worldOf(const Pose& p) {
    std::vector<Transform> w(p.layout->jointCount());
    computeWorldTransforms(p, w);
    return w;
}

// The humanoid joint on the other side (same joint for centre-line joints).
size_t partnerJoint(const PoseLayout& layout, size_t joint) {
    const std::string& name = layout.jointName(joint);
    std::string other = name;
    if (name.rfind("Left", 0) == 0)
        other = "Right" + name.substr(4);
    else if (name.rfind("Right", 0) == 0)
        other = "Left" + name.substr(5);
    return layout.findJoint(other).value();
}

size_t joint(const LayoutPtr& layout, const char* name) {
    return layout->findJoint(name).value();
}

LayoutPtr buildLayout(const RawLayout& raw) {
    auto r = PoseLayoutBuilder::buildOrError(raw);
    EXPECT_TRUE(r.isOk()) << r.message();
    return r.value();
}

const glm::mat3 kMirrorX = reflectionMatrix({1, 0, 0});

}  // namespace

// ---------------------------------------------------------------------------------------------
// PoseMirror

TEST(Mirror, AppliedTwiceIsTheIdentity) {
    std::mt19937 rng(100);
    const LayoutPtr& h = humanoidLayout();
    PoseMirror inPlace("m", "a", "b", {});
    ASSERT_TRUE(bindOne(inPlace, h, h));
    for (int trial = 0; trial < 20; ++trial) {
        PoseMirror::Options withAnchor;
        withAnchor.mirrorAnchor = true;
        withAnchor.planeNormal = randomVector(rng, 3.0f);  // need not be unit
        withAnchor.planePoint = randomVector(rng, 5.0f);
        PoseMirror virtualMirror("v", "a", "b", withAnchor);
        ASSERT_TRUE(bindOne(virtualMirror, h, h));
        for (PoseMirror* m : {&inPlace, &virtualMirror}) {
            const Pose p = randomPose(h, rng);
            const Pose once = runMirror(*m, p);
            const Pose twice = runMirror(*m, once);
            for (size_t j = 0; j < h->jointCount(); ++j) EXPECT_TRUE(sameRotation(twice.joints[j], p.joints[j], 1e-5f));
            EXPECT_TRUE(near(twice.anchorPosition, p.anchorPosition, 1e-4f));
            EXPECT_TRUE(sameRotation(twice.anchorRotation, p.anchorRotation, 1e-3f));
            EXPECT_TRUE(near(twice.pelvisOffset, p.pelvisOffset));
            // Once is not the identity (a random pose is not symmetric).
            EXPECT_FALSE(
                sameRotation(once.joints[joint(h, "LeftUpperArm")], p.joints[joint(h, "LeftUpperArm")], 1e-3f));
        }
    }
}

TEST(Mirror, SwapsLeftAndRightWithYAndZNegated) {
    std::mt19937 rng(101);
    const LayoutPtr& h = humanoidLayout();
    PoseMirror mirror("m", "a", "b", {});
    ASSERT_TRUE(bindOne(mirror, h, h));
    EXPECT_EQ(mirror.sourceGroup(h->findGroup("Left Arm").value()), h->findGroup("Right Arm").value());
    EXPECT_EQ(mirror.sourceGroup(h->findGroup("Right Finger").value()), h->findGroup("Left Finger").value());
    EXPECT_EQ(mirror.sourceGroup(h->findGroup("Spine").value()), h->findGroup("Spine").value());
    const Pose p = randomPose(h, rng);
    const Pose m = runMirror(mirror, p);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const size_t from = partnerJoint(*h, j);
        const Quat& q = p.joints[from];
        EXPECT_TRUE(sameRotation(m.joints[j], Quat{q.w, q.x, -q.y, -q.z}, 1e-6f)) << h->jointName(j);
        // Same thing as a reflection of the rotation matrix across the YZ plane.
        EXPECT_LT(maxAbsDiff(matrixOf(m.joints[j]), kMirrorX * matrixOf(q) * kMirrorX), 1e-5f) << h->jointName(j);
    }
    EXPECT_TRUE(near(m.pelvisOffset, {-p.pelvisOffset.x, p.pelvisOffset.y, p.pelvisOffset.z}));
    // In place: the anchor is not moved.
    EXPECT_EQ(m.anchorPosition, p.anchorPosition);
    EXPECT_EQ(m.anchorRotation, p.anchorRotation);
}

TEST(Mirror, WorldPositionsAreReflectedInTheAnchorFrame) {
    std::mt19937 rng(102);
    const LayoutPtr& h = humanoidLayout();
    PoseMirror mirror("m", "a", "b", {});
    ASSERT_TRUE(bindOne(mirror, h, h));
    for (int trial = 0; trial < 10; ++trial) {
        Pose p = randomPose(h, rng);
        p.anchorPosition = Vec3{0.0f};
        p.anchorRotation = kIdentityQuat;
        const auto w = worldOf(p);
        const auto wm = worldOf(runMirror(mirror, p));
        for (size_t j = 0; j < h->jointCount(); ++j) {
            const Vec3 x = w[j].position;
            EXPECT_TRUE(near(wm[partnerJoint(*h, j)].position, {-x.x, x.y, x.z}, 1e-5f)) << h->jointName(j);
        }
        // With a general anchor the reflection happens across the anchor's own YZ plane.
        p.anchorPosition = randomVector(rng, 3.0f);
        p.anchorRotation = randomRotation(rng);
        const auto wa = worldOf(p);
        const auto wam = worldOf(runMirror(mirror, p));
        const Transform toLocal = inverse(p.anchor());
        for (size_t j = 0; j < h->jointCount(); ++j) {
            const Vec3 local = transformPoint(toLocal, wa[j].position);
            const Vec3 localMirrored = transformPoint(toLocal, wam[partnerJoint(*h, j)].position);
            EXPECT_TRUE(near(localMirrored, {-local.x, local.y, local.z}, 1e-4f)) << h->jointName(j);
        }
    }
}

TEST(Mirror, MirrorAnchorReflectsWorldPositionsAcrossThePlane) {
    std::mt19937 rng(103);
    const LayoutPtr& h = humanoidLayout();
    for (int trial = 0; trial < 10; ++trial) {
        PoseMirror::Options o;
        o.mirrorAnchor = true;
        o.planeNormal = randomUnitVector(rng);
        o.planePoint = randomVector(rng, 3.0f);
        PoseMirror mirror("m", "a", "b", o);
        ASSERT_TRUE(bindOne(mirror, h, h));
        const Pose p = randomPose(h, rng);
        const Pose m = runMirror(mirror, p);
        const auto w = worldOf(p);
        const auto wm = worldOf(m);
        const glm::mat3 plane = reflectionMatrix(o.planeNormal);
        for (size_t j = 0; j < h->jointCount(); ++j) {
            // Reflection across the plane: c + M (x - c).
            const Vec3 expected = o.planePoint + plane * (w[j].position - o.planePoint);
            EXPECT_TRUE(near(wm[partnerJoint(*h, j)].position, expected, 1e-4f)) << h->jointName(j);
        }
        EXPECT_TRUE(near(m.anchorPosition, o.planePoint + plane * (p.anchorPosition - o.planePoint), 1e-4f));
        // The mirrored body stays a proper rotation: its world frame is M_plane R M_x.
        const glm::mat3 expectedFrame = plane * matrixOf(p.anchorRotation) * kMirrorX;
        EXPECT_LT(maxAbsDiff(matrixOf(m.anchorRotation), expectedFrame), 1e-4f);
    }
}

TEST(Mirror, VirtualMirrorInFrontOfTheAvatar) {
    // Known geometry: an avatar at the origin facing +Z, a mirror plane z = 1 facing it. Its image
    // stands at z = 2 facing -Z, and the real left hand (+X) appears at +X in the image.
    const LayoutPtr& h = humanoidLayout();
    PoseMirror::Options o;
    o.mirrorAnchor = true;
    o.planeNormal = {0, 0, 1};
    o.planePoint = {0, 0, 1};
    PoseMirror mirror("m", "a", "b", o);
    ASSERT_TRUE(bindOne(mirror, h, h));
    const Pose p = Pose::rest(h);
    const Pose m = runMirror(mirror, p);
    EXPECT_TRUE(near(m.anchorPosition, {0, 0, 2}));
    EXPECT_TRUE(near(m.anchorRotation * Vec3{0, 0, 1}, {0, 0, -1}));
    const Vec3 realLeft = worldOf(p)[joint(h, "LeftHand")].position;
    const Vec3 imageRight = worldOf(m)[joint(h, "RightHand")].position;
    EXPECT_TRUE(near(imageRight, {realLeft.x, realLeft.y, 2.0f - realLeft.z}));
}

TEST(Mirror, BindErrors) {
    const LayoutPtr& h = humanoidLayout();
    PoseMirror between("m", "a", "b", {});
    const Status s = bindOne(between, h, leftArmLayout());
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "humanoid") && contains(s.message(), "left_arm")) << s.message();

    PoseMirror::Options oneAxis;
    oneAxis.negate = {true, false, false};
    oneAxis.mirrorAnchor = true;
    PoseMirror notAReflection("m", "a", "b", oneAxis);
    EXPECT_FALSE(bindOne(notAReflection, h, h));

    PoseMirror::Options zeroNormal;
    zeroNormal.mirrorAnchor = true;
    zeroNormal.planeNormal = Vec3{0.0f};
    PoseMirror degenerate("m", "a", "b", zeroNormal);
    EXPECT_FALSE(bindOne(degenerate, h, h));

    PoseMirror::Options sameKeywords;
    sameKeywords.rightKeyword = "Left";
    PoseMirror keywords("m", "a", "b", sameKeywords);
    EXPECT_FALSE(bindOne(keywords, h, h));
}

TEST(Mirror, AxesAreRunTimeParameters) {
    std::mt19937 rng(111);
    const LayoutPtr& h = humanoidLayout();
    PoseMirror mirror("m", "a", "b", {});
    ASSERT_TRUE(bindOne(mirror, h, h));
    ASSERT_EQ(mirror.parameters().size(), 4u);
    EXPECT_EQ(mirror.parameter("axis.x"), std::optional<double>(0.0));
    EXPECT_EQ(mirror.parameter("axis.y"), std::optional<double>(1.0));
    EXPECT_EQ(mirror.parameter("axis.z"), std::optional<double>(1.0));
    EXPECT_EQ(mirror.parameter("mirror_anchor"), std::optional<double>(0.0));

    // Switch to a reflection across the XZ plane: x and z negated, the pelvis flips in y.
    ASSERT_TRUE(mirror.setParameter("axis.x", 1.0));
    ASSERT_TRUE(mirror.setParameter("axis.y", 0.0));
    EXPECT_EQ(mirror.parameter("axis.x"), std::optional<double>(1.0));
    EXPECT_EQ(mirror.parameter("axis.y"), std::optional<double>(0.0));
    const Pose p = randomPose(h, rng);
    const Pose m = runMirror(mirror, p);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const Quat& q = p.joints[partnerJoint(*h, j)];
        EXPECT_TRUE(sameRotation(m.joints[j], Quat{q.w, -q.x, q.y, -q.z}, 1e-6f)) << h->jointName(j);
    }
    EXPECT_TRUE(near(m.pelvisOffset, {p.pelvisOffset.x, -p.pelvisOffset.y, p.pelvisOffset.z}));

    // Out of range, unknown names and values that break the bind rules change nothing.
    EXPECT_FALSE(mirror.setParameter("axis.x", 2.0));
    EXPECT_FALSE(mirror.setParameter("axis.z", -0.5));
    EXPECT_FALSE(mirror.setParameter("axis.w", 1.0));
    EXPECT_FALSE(mirror.setParameter("mirror_anchor", std::numeric_limits<double>::quiet_NaN()));
    ASSERT_TRUE(mirror.setParameter("axis.z", 0.0));  // only x negated now
    const Status last = mirror.setParameter("axis.x", 0.0);
    ASSERT_FALSE(last);
    EXPECT_TRUE(contains(last.message(), "at least one axis")) << last.message();
    EXPECT_EQ(mirror.parameter("axis.x"), std::optional<double>(1.0));
    const Status notReflection = mirror.setParameter("mirror_anchor", 1.0);
    ASSERT_FALSE(notReflection);
    EXPECT_TRUE(contains(notReflection.message(), "two negated axes")) << notReflection.message();
    EXPECT_EQ(mirror.parameter("mirror_anchor"), std::optional<double>(0.0));
    const Pose m2 = runMirror(mirror, p);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const Quat& q = p.joints[partnerJoint(*h, j)];
        EXPECT_TRUE(sameRotation(m2.joints[j], Quat{q.w, -q.x, q.y, q.z}, 1e-6f)) << h->jointName(j);
    }
}

TEST(Mirror, MirrorAnchorIsARunTimeParameter) {
    // The geometry of VirtualMirrorInFrontOfTheAvatar, switched on and off while running.
    const LayoutPtr& h = humanoidLayout();
    PoseMirror::Options o;
    o.planeNormal = {0, 0, 2};  // not unit: normalized like at bind
    o.planePoint = {0, 0, 1};
    PoseMirror mirror("m", "a", "b", o);
    ASSERT_TRUE(bindOne(mirror, h, h));
    const Pose p = Pose::rest(h);
    EXPECT_TRUE(near(runMirror(mirror, p).anchorPosition, {0, 0, 0}));
    ASSERT_TRUE(mirror.setParameter("mirror_anchor", 0.75));  // rounds to 1
    EXPECT_EQ(mirror.parameter("mirror_anchor"), std::optional<double>(1.0));
    Pose m = runMirror(mirror, p);
    EXPECT_TRUE(near(m.anchorPosition, {0, 0, 2}));
    EXPECT_TRUE(near(m.anchorRotation * Vec3{0, 0, 1}, {0, 0, -1}));
    // While the anchor is mirrored the axes must stay a reflection.
    EXPECT_FALSE(mirror.setParameter("axis.y", 0.0));
    EXPECT_FALSE(mirror.setParameter("axis.x", 1.0));
    EXPECT_EQ(mirror.parameter("axis.y"), std::optional<double>(1.0));
    EXPECT_EQ(mirror.parameter("axis.x"), std::optional<double>(0.0));
    ASSERT_TRUE(mirror.setParameter("mirror_anchor", 0.0));
    m = runMirror(mirror, p);
    EXPECT_TRUE(near(m.anchorPosition, {0, 0, 0}));
    EXPECT_EQ(m.anchorRotation, p.anchorRotation);

    // A mirror bound without mirror_anchor and with no usable plane cannot switch it on.
    PoseMirror::Options zeroNormal;
    zeroNormal.planeNormal = Vec3{0.0f};
    PoseMirror noPlane("m", "a", "b", zeroNormal);
    ASSERT_TRUE(bindOne(noPlane, h, h));
    const Status s = noPlane.setParameter("mirror_anchor", 1.0);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "plane normal")) << s.message();
    EXPECT_EQ(noPlane.parameter("mirror_anchor"), std::optional<double>(0.0));
}

TEST(Mirror, CustomKeywordsPairGroups) {
    RawLayout raw{"crab",
                  {{"Body", {{"Shell", "", {0, 0.2f, 0}}}, 1},
                   {"Port Claw", {{"PortClaw", "Shell", {0.3f, 0, 0}}}, 1},
                   {"Starboard Claw", {{"StarboardClaw", "Shell", {-0.3f, 0, 0}}}, 1}}};
    const LayoutPtr crab = buildLayout(raw);
    PoseMirror::Options o;
    o.leftKeyword = "Port";
    o.rightKeyword = "Starboard";
    PoseMirror mirror("m", "a", "b", o);
    ASSERT_TRUE(bindOne(mirror, crab, crab));
    EXPECT_EQ(mirror.sourceGroup(1), 2u);
    EXPECT_EQ(mirror.sourceGroup(2), 1u);
    EXPECT_EQ(mirror.sourceGroup(0), 0u);
    Pose p = Pose::rest(crab);
    p.joints[1] = axisAngle({0, 0, 1}, 0.5f);
    const Pose m = runMirror(mirror, p);
    EXPECT_TRUE(sameRotation(m.joints[2], axisAngle({0, 0, 1}, -0.5f)));
    EXPECT_TRUE(sameRotation(m.joints[1], kIdentityQuat));
}

// ---------------------------------------------------------------------------------------------
// PoseDelayer

namespace {

const Vec3 kDelayAxis = glm::normalize(Vec3{0.2f, 1.0f, 0.1f});

// An input whose values are a known function of time: angle = t rad about a fixed axis (so a
// slerp between two samples is exactly linear in t) and anchor x = t.
Pose signalAt(double t) {
    Pose p = Pose::rest(humanoidLayout());
    for (Quat& q : p.joints) q = axisAngle(kDelayAxis, static_cast<float>(t));
    p.anchorPosition = {static_cast<float>(t), 0.0f, 0.0f};
    p.anchorRotation = axisAngle({0, 1, 0}, static_cast<float>(t));
    p.pelvisOffset = {0.0f, static_cast<float>(-0.1 * t), 0.0f};
    return p;
}

// A value that identifies the frame it came from.
Pose frameValue(uint64_t k) {
    Pose p = Pose::rest(humanoidLayout());
    for (size_t j = 0; j < p.joints.size(); ++j)
        p.joints[j] = axisAngle({0, 1, 0}, 0.01f * static_cast<float>(k) + 0.001f * static_cast<float>(j));
    p.anchorPosition = {static_cast<float>(k), 0.0f, 0.0f};
    return p;
}

::testing::AssertionResult isSignalAt(const Pose& out, double t, float tol = 2e-4f) {
    const Quat expected = axisAngle(kDelayAxis, static_cast<float>(t));
    for (size_t j = 0; j < out.joints.size(); ++j)
        if (!sameRotation(out.joints[j], expected, tol))
            return ::testing::AssertionFailure() << "joint " << j << " is not the signal at t=" << t << ": "
                                                 << sameRotation(out.joints[j], expected, tol).message();
    if (!near(out.anchorPosition, {static_cast<float>(t), 0.0f, 0.0f}, tol))
        return ::testing::AssertionFailure() << "anchor x " << out.anchorPosition.x << " != " << t;
    if (!sameRotation(out.anchorRotation, axisAngle({0, 1, 0}, static_cast<float>(t)), tol))
        return ::testing::AssertionFailure() << "anchor rotation";
    if (!near(out.pelvisOffset, {0.0f, static_cast<float>(-0.1 * t), 0.0f}, tol))
        return ::testing::AssertionFailure() << "pelvis";
    return ::testing::AssertionSuccess();
}

bool samePose(const Pose& a, const Pose& b) {
    return a.joints == b.joints && a.anchorPosition == b.anchorPosition && a.anchorRotation == b.anchorRotation &&
           a.pelvisOffset == b.pelvisOffset;
}

}  // namespace

TEST(Delayer, FramesAreExact) {
    const LayoutPtr& h = humanoidLayout();
    for (uint32_t n : {0u, 1u, 3u, 10u}) {
        PoseDelayer::Options o;
        o.frames = n;
        PoseDelayer delay("d", "a", "b", o);
        ASSERT_TRUE(bindOne(delay, h, h));
        Pose out = Pose::rest(h);
        for (uint64_t k = 0; k < 40; ++k) {
            runOne(delay, frameValue(k), out, static_cast<double>(k) / 90.0, k);
            // Until the history is deep enough it outputs the first frame.
            const uint64_t expected = k >= n ? k - n : 0;
            EXPECT_TRUE(samePose(out, frameValue(expected))) << "N=" << n << " frame " << k;
        }
    }
}

TEST(Delayer, FrameDelayChangesAtRunTime) {
    const LayoutPtr& h = humanoidLayout();
    PoseDelayer::Options o;
    o.frames = 3;
    o.maxFrames = 20;
    PoseDelayer delay("d", "a", "b", o);
    ASSERT_TRUE(bindOne(delay, h, h));
    EXPECT_EQ(delay.parameter("frames"), std::optional<double>(3.0));
    Pose out = Pose::rest(h);
    uint64_t k = 0;
    for (; k < 30; ++k) runOne(delay, frameValue(k), out, static_cast<double>(k) / 90.0, k);
    ASSERT_TRUE(delay.setParameter("frames", 12));
    EXPECT_EQ(delay.parameter("frames"), std::optional<double>(12.0));
    for (; k < 35; ++k) {
        runOne(delay, frameValue(k), out, static_cast<double>(k) / 90.0, k);
        EXPECT_TRUE(samePose(out, frameValue(k - 12))) << k;
    }
    ASSERT_TRUE(delay.setParameter("frames", 0));
    runOne(delay, frameValue(k), out, static_cast<double>(k) / 90.0, k);
    EXPECT_TRUE(samePose(out, frameValue(k)));
    // Beyond the capacity: rejected, delay unchanged.
    EXPECT_FALSE(delay.setParameter("frames", 21));
    EXPECT_EQ(delay.parameter("frames"), std::optional<double>(0.0));
    EXPECT_FALSE(delay.setParameter("ms", 10));  // not a parameter of the frame mode
    EXPECT_EQ(delay.historySize(), 21u);         // capacity maxFrames + 1
}

class DelayerRate : public ::testing::TestWithParam<double> {};

TEST_P(DelayerRate, MillisecondsInterpolateTheInputAtTMinusDelay) {
    const double rate = GetParam();
    const LayoutPtr& h = humanoidLayout();
    PoseDelayer::Options o;
    o.mode = PoseDelayer::Mode::Milliseconds;
    o.milliseconds = 50.0;  // not a whole number of frames at 72 or 90 Hz
    PoseDelayer delay("d", "a", "b", o);
    ASSERT_TRUE(bindOne(delay, h, h));
    Pose out = Pose::rest(h);
    const double t0 = 0.3;
    for (uint64_t k = 0; k < 60; ++k) {
        const double t = t0 + static_cast<double>(k) / rate;
        runOne(delay, signalAt(t), out, t, k);
        // Before the history reaches back 50 ms the first frame is held.
        const double expected = std::max(t - 0.050, t0);
        EXPECT_TRUE(isSignalAt(out, expected)) << rate << " Hz, frame " << k;
    }
    // Change the delay at run time.
    ASSERT_TRUE(delay.setParameter("ms", 120.0));
    EXPECT_EQ(delay.parameter("ms"), std::optional<double>(120.0));
    for (uint64_t k = 60; k < 70; ++k) {
        const double t = t0 + static_cast<double>(k) / rate;
        runOne(delay, signalAt(t), out, t, k);
        EXPECT_TRUE(isSignalAt(out, t - 0.120)) << rate << " Hz, frame " << k;
    }
    ASSERT_TRUE(delay.setParameter("ms", 0.0));
    const double t = t0 + 70.0 / rate;
    runOne(delay, signalAt(t), out, t, 70);
    EXPECT_TRUE(isSignalAt(out, t));
    EXPECT_FALSE(delay.setParameter("ms", -1.0));
    EXPECT_FALSE(delay.setParameter("ms", std::numeric_limits<double>::quiet_NaN()));
    EXPECT_EQ(delay.parameter("ms"), std::optional<double>(0.0));
}

INSTANTIATE_TEST_SUITE_P(HeadsetRates, DelayerRate, ::testing::Values(90.0, 72.0));

TEST(Delayer, IrregularFrameTimes) {
    // Jittery frame times: the output still follows t - delay exactly for a linear signal.
    const LayoutPtr& h = humanoidLayout();
    PoseDelayer::Options o;
    o.mode = PoseDelayer::Mode::Milliseconds;
    o.milliseconds = 37.0;
    PoseDelayer delay("d", "a", "b", o);
    ASSERT_TRUE(bindOne(delay, h, h));
    std::mt19937 rng(104);
    std::uniform_real_distribution<double> dt(0.005, 0.02);
    Pose out = Pose::rest(h);
    double t = 1.0;
    for (uint64_t k = 0; k < 100; ++k) {
        runOne(delay, signalAt(t), out, t, k);
        if (t - 1.0 >= 0.037) {
            EXPECT_TRUE(isSignalAt(out, t - 0.037)) << k;
        }
        t += dt(rng);
    }
}

TEST(Delayer, TimeGoingBackwardsResetsTheHistory) {
    const LayoutPtr& h = humanoidLayout();
    for (PoseDelayer::Mode mode : {PoseDelayer::Mode::Frames, PoseDelayer::Mode::Milliseconds}) {
        PoseDelayer::Options o;
        o.mode = mode;
        o.frames = 5;
        o.milliseconds = 100.0;
        PoseDelayer delay("d", "a", "b", o);
        ASSERT_TRUE(bindOne(delay, h, h));
        Pose out = Pose::rest(h);
        for (uint64_t k = 0; k < 30; ++k) runOne(delay, signalAt(1.0 + k / 90.0), out, 1.0 + k / 90.0, k);
        EXPECT_EQ(delay.historySize(), 30u);
        // The clock restarts at 0.5 s: nothing older is valid, so the new frame is the output.
        runOne(delay, signalAt(0.5), out, 0.5, 30);
        EXPECT_EQ(delay.historySize(), 1u);
        EXPECT_TRUE(isSignalAt(out, 0.5));
        // And it fills again from there, holding the first frame meanwhile.
        runOne(delay, signalAt(0.5 + 1.0 / 90.0), out, 0.5 + 1.0 / 90.0, 31);
        EXPECT_EQ(delay.historySize(), 2u);
        EXPECT_TRUE(isSignalAt(out, 0.5));

        delay.reset();
        EXPECT_EQ(delay.historySize(), 0u);
        runOne(delay, signalAt(3.0), out, 3.0, 40);
        EXPECT_TRUE(isSignalAt(out, 3.0));
    }
}

TEST(Delayer, BindErrors) {
    const LayoutPtr& h = humanoidLayout();
    PoseDelayer::Options tooMany;
    tooMany.frames = 30;
    tooMany.maxFrames = 10;
    PoseDelayer a("d", "a", "b", tooMany);
    EXPECT_FALSE(bindOne(a, h, h));
    PoseDelayer::Options negative;
    negative.mode = PoseDelayer::Mode::Milliseconds;
    negative.milliseconds = -5.0;
    PoseDelayer b("d", "a", "b", negative);
    EXPECT_FALSE(bindOne(b, h, h));
    PoseDelayer c("d", "a", "b", {});
    EXPECT_FALSE(bindOne(c, h, leftArmLayout()));
}

// ---------------------------------------------------------------------------------------------
// PoseOffset

TEST(Offset, WorldFrameWithPivotPlacesDoppelgangersOnACircle) {
    std::mt19937 rng(105);
    const LayoutPtr& h = humanoidLayout();
    const Vec3 pivot{1.0f, 0.0f, 2.0f};
    Pose in = randomPose(h, rng);
    in.anchorPosition = {3.0f, 0.0f, 2.0f};  // 2 m from the pivot along +X
    in.anchorRotation = axisAngle({0, 1, 0}, 0.3f);
    // Rotating (2, 0, 0) about +Y by 0/90/180/270 deg gives (2,0,0), (0,0,-2), (-2,0,0), (0,0,2).
    const std::vector<Vec3> expected{{3, 0, 2}, {1, 0, 0}, {-1, 0, 2}, {1, 0, 4}};
    std::vector<Vec3> positions;
    for (int i = 0; i < 4; ++i) {
        PoseOffset::Options o;
        o.rotationDegrees = {0.0f, 90.0f * static_cast<float>(i), 0.0f};
        o.pivot = pivot;
        PoseOffset offset("o", "a", "b", o);
        ASSERT_TRUE(bindOne(offset, h, h));
        Pose out = Pose::rest(h);
        runOne(offset, in, out);
        EXPECT_TRUE(near(out.anchorPosition, expected[static_cast<size_t>(i)], 1e-5f)) << i;
        EXPECT_NEAR(glm::length(out.anchorPosition - pivot), 2.0f, 1e-5f);
        EXPECT_TRUE(sameRotation(out.anchorRotation, axisAngle({0, 1, 0}, 0.3f + deg(90.0f * static_cast<float>(i)))));
        EXPECT_EQ(out.joints, in.joints);
        EXPECT_EQ(out.pelvisOffset, in.pelvisOffset);
        positions.push_back(out.anchorPosition);
    }
    // Neighbours are a quarter turn apart around the pivot.
    for (size_t i = 0; i < 4; ++i)
        EXPECT_NEAR(glm::dot(positions[i] - pivot, positions[(i + 1) % 4] - pivot), 0.0f, 1e-5f);

    // A translation is added after the rotation.
    PoseOffset::Options shifted;
    shifted.position = {0.0f, 0.5f, -1.0f};
    shifted.rotationDegrees = {0.0f, 180.0f, 0.0f};
    shifted.pivot = pivot;
    PoseOffset offset("o", "a", "b", shifted);
    ASSERT_TRUE(bindOne(offset, h, h));
    Pose out = Pose::rest(h);
    runOne(offset, in, out);
    EXPECT_TRUE(near(out.anchorPosition, Vec3{-1, 0, 2} + shifted.position, 1e-5f));
}

TEST(Offset, AnchorFrame) {
    const LayoutPtr& h = humanoidLayout();
    Pose in = Pose::rest(h);
    in.anchorPosition = {1.0f, 0.0f, 0.0f};
    in.anchorRotation = axisAngle({0, 1, 0}, deg(90.0f));  // facing +X
    PoseOffset::Options o;
    o.frame = PoseOffset::Frame::Anchor;
    o.position = {0.0f, 0.0f, 2.0f};  // 2 m in front of the avatar
    o.rotationDegrees = {0.0f, 90.0f, 0.0f};
    o.pivot = {100.0f, 0.0f, 0.0f};  // ignored in the anchor frame
    PoseOffset offset("o", "a", "b", o);
    ASSERT_TRUE(bindOne(offset, h, h));
    Pose out = Pose::rest(h);
    runOne(offset, in, out);
    EXPECT_TRUE(near(out.anchorPosition, {3.0f, 0.0f, 0.0f}, 1e-5f));
    EXPECT_TRUE(sameRotation(out.anchorRotation, axisAngle({0, 1, 0}, deg(180.0f))));
    EXPECT_TRUE(near(out.anchorRotation * Vec3{0, 0, 1}, {0, 0, -1}, 1e-5f));
}

TEST(Offset, ParametersTakeEffect) {
    const LayoutPtr& h = humanoidLayout();
    PoseOffset offset("o", "a", "b", {});
    ASSERT_TRUE(bindOne(offset, h, h));
    ASSERT_TRUE(offset.setParameter("position.x", 1.5));
    ASSERT_TRUE(offset.setParameter("rotation.z", 90.0));
    EXPECT_EQ(offset.parameter("position.x"), std::optional<double>(1.5));
    EXPECT_EQ(offset.parameter("rotation.z"), std::optional<double>(90.0));
    EXPECT_FALSE(offset.setParameter("position.w", 1.0));
    EXPECT_FALSE(offset.setParameter("rotation.y", 400.0));
    Pose in = Pose::rest(h);
    in.anchorPosition = {0.0f, 1.0f, 0.0f};
    Pose out = Pose::rest(h);
    runOne(offset, in, out);
    // (0, 1, 0) turned 90 deg about Z is (-1, 0, 0), then shifted by 1.5 in x.
    EXPECT_TRUE(near(out.anchorPosition, {0.5f, 0.0f, 0.0f}, 1e-5f));
}

// ---------------------------------------------------------------------------------------------
// PoseCopy

TEST(Copy, GroupsJointsAndAnchorIntoAnArmOnlyLayout) {
    std::mt19937 rng(106);
    const LayoutPtr& h = humanoidLayout();
    const LayoutPtr& arm = leftArmLayout();
    const Pose in = randomPose(h, rng);
    const Quat sentinel = axisAngle({1, 1, 0}, 2.0f);
    const Vec3 pelvisSentinel{7, 8, 9};

    PoseCopy::Options groups;
    groups.groups = {"Left Arm", "Left Finger"};
    groups.anchor = true;
    PoseCopy copy("c", "a", "b", groups);
    ASSERT_TRUE(bindOne(copy, h, arm));
    Pose out = Pose::rest(arm);
    out.pelvisOffset = pelvisSentinel;
    runOne(copy, in, out);
    for (size_t j = 0; j < arm->jointCount(); ++j)
        EXPECT_EQ(out.joints[j], in.joints[h->findJoint(arm->jointName(j)).value()]) << arm->jointName(j);
    EXPECT_EQ(out.anchorPosition, in.anchorPosition);
    EXPECT_EQ(out.anchorRotation, in.anchorRotation);
    EXPECT_EQ(out.pelvisOffset, pelvisSentinel);  // pelvis not asked for
    EXPECT_TRUE(copy.writes().anchor);
    EXPECT_FALSE(copy.writes().pelvis);

    // One joint by name: only that joint is written.
    PoseCopy::Options oneJoint;
    oneJoint.joints = {"LeftHand"};
    oneJoint.pelvis = true;
    PoseCopy jointCopy("c", "a", "b", oneJoint);
    ASSERT_TRUE(bindOne(jointCopy, h, arm));
    Pose out2 = Pose::rest(arm);
    for (Quat& q : out2.joints) q = sentinel;
    runOne(jointCopy, in, out2);
    const size_t hand = arm->findJoint("LeftHand").value();
    for (size_t j = 0; j < arm->jointCount(); ++j) {
        if (j == hand) {
            EXPECT_EQ(out2.joints[j], in.joints[h->findJoint("LeftHand").value()]);
        } else {
            EXPECT_EQ(out2.joints[j], sentinel) << arm->jointName(j);
        }
        EXPECT_EQ(jointCopy.writes().joints[j] != 0, j == hand);
    }
    EXPECT_EQ(out2.pelvisOffset, in.pelvisOffset);
    EXPECT_EQ(out2.anchorPosition, Vec3{0.0f});  // anchor not asked for

    // Nothing named: every group the layouts share (here both arm groups).
    PoseCopy all("c", "a", "b", {});
    ASSERT_TRUE(bindOne(all, h, arm));
    Pose out3 = Pose::rest(arm);
    runOne(all, in, out3);
    for (size_t j = 0; j < arm->jointCount(); ++j)
        EXPECT_EQ(out3.joints[j], in.joints[h->findJoint(arm->jointName(j)).value()]);

    // And back: an arm pose onto a humanoid's left arm leaves the rest of the body alone.
    PoseCopy back("c", "a", "b", {});
    ASSERT_TRUE(bindOne(back, arm, h));
    const Pose armPose = randomPose(arm, rng);
    Pose body = Pose::rest(h);
    for (Quat& q : body.joints) q = sentinel;
    runOne(back, armPose, body);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const auto src = arm->findJoint(h->jointName(j));
        if (src) {
            EXPECT_EQ(body.joints[j], armPose.joints[*src]);
        } else {
            EXPECT_EQ(body.joints[j], sentinel);
        }
    }
}

TEST(Copy, BindErrors) {
    const LayoutPtr& h = humanoidLayout();
    PoseCopy::Options unknown;
    unknown.groups = {"Tail"};
    PoseCopy a("c", "a", "b", unknown);
    Status s = bindOne(a, h, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Tail"));

    // "Right Arm" exists in the humanoid but not in the left-arm layout.
    PoseCopy::Options missingInOutput;
    missingInOutput.groups = {"Right Arm"};
    PoseCopy b("c", "a", "b", missingInOutput);
    s = bindOne(b, h, leftArmLayout());
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Right Arm"));

    RawLayout raw{"short_arm", {{"Left Arm", {{"S", "", {}}, {"U", "S", {}}, {"L", "U", {}}}, 3}}};
    const LayoutPtr shortArm = buildLayout(raw);
    PoseCopy::Options mismatched;
    mismatched.groups = {"Left Arm"};
    PoseCopy c("c", "a", "b", mismatched);
    s = bindOne(c, h, shortArm);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Left Arm") && contains(s.message(), "4") && contains(s.message(), "3"))
        << s.message();

    PoseCopy::Options badJoint;
    badJoint.joints = {"Elbow"};
    PoseCopy d("c", "a", "b", badJoint);
    s = bindOne(d, h, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Elbow"));

    // Nothing in common and nothing named.
    PoseCopy e("c", "a", "b", {});
    EXPECT_FALSE(bindOne(e, leftArmLayout(), rightArmLayout()));
}

// ---------------------------------------------------------------------------------------------
// RotationTransform

TEST(RotationTransform, EqualsAInverseQAB) {
    std::mt19937 rng(107);
    const LayoutPtr& h = humanoidLayout();
    const Quat a = randomRotation(rng), b = randomRotation(rng);
    RotationTransform::Rule rule;
    rule.groups = {"Left Arm"};
    rule.joints = {"Head"};
    rule.a = 2.0f * a;  // need not be unit
    rule.b = b;
    RotationTransform rt("r", "x", "y", {rule});
    ASSERT_TRUE(bindOne(rt, h, h));
    const Pose in = randomPose(h, rng);
    Pose out = Pose::rest(h);
    runOne(rt, in, out);
    const glm::mat3 A = matrixOf(a), B = matrixOf(b);
    const JointGroup& arm = h->groups()[h->findGroup("Left Arm").value()];
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const bool selected = (j >= arm.first && j < arm.first + arm.count) || h->jointName(j) == "Head";
        if (selected) {
            const glm::mat3 expected = glm::transpose(A) * matrixOf(in.joints[j]) * A * B;
            EXPECT_LT(maxAbsDiff(matrixOf(out.joints[j]), expected), 1e-5f) << h->jointName(j);
        } else {
            EXPECT_TRUE(sameRotation(out.joints[j], in.joints[j], 1e-6f)) << h->jointName(j);
        }
    }
    EXPECT_EQ(out.anchorPosition, in.anchorPosition);
    EXPECT_EQ(out.anchorRotation, in.anchorRotation);
    EXPECT_EQ(out.pelvisOffset, in.pelvisOffset);
}

TEST(RotationTransform, ChangeOfFrameConjugatesTheAxis) {
    // A = 90 deg about Z maps X to Y. A^-1 Ry(t) A takes X to A^-1 Ry(t) Y = A^-1 Y = X: the
    // change of frame turns a rotation about Y into one about X, by the same angle.
    const LayoutPtr& h = humanoidLayout();
    RotationTransform::Rule rule;
    rule.a = axisAngle({0, 0, 1}, deg(90.0f));
    RotationTransform rt("r", "x", "y", {rule});  // no groups and no joints: every joint
    ASSERT_TRUE(bindOne(rt, h, h));
    Pose in = Pose::rest(h);
    for (Quat& q : in.joints) q = axisAngle({0, 1, 0}, 0.7f);
    Pose out = Pose::rest(h);
    runOne(rt, in, out);
    for (const Quat& q : out.joints) {
        EXPECT_TRUE(near(q * Vec3{1, 0, 0}, {1, 0, 0}, 1e-5f));
        EXPECT_NEAR(rotationDistance(q, kIdentityQuat), 0.7f, 1e-4f);
    }
}

TEST(RotationTransform, LaterRulesWinAndErrors) {
    const LayoutPtr& h = humanoidLayout();
    RotationTransform::Rule all;
    all.b = axisAngle({1, 0, 0}, 0.5f);
    RotationTransform::Rule head;
    head.joints = {"Head"};
    head.b = axisAngle({0, 1, 0}, 0.25f);
    RotationTransform rt("r", "x", "y", {all, head});
    ASSERT_TRUE(bindOne(rt, h, h));
    const Pose in = Pose::rest(h);
    Pose out = Pose::rest(h);
    runOne(rt, in, out);
    EXPECT_TRUE(sameRotation(out.joints[joint(h, "Head")], head.b));
    EXPECT_TRUE(sameRotation(out.joints[joint(h, "Neck")], all.b));

    RotationTransform::Rule unknown;
    unknown.groups = {"Wings"};
    RotationTransform bad("r", "x", "y", {unknown});
    const Status s = bindOne(bad, h, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Wings"));
    RotationTransform::Rule zero;
    zero.a = Quat{0, 0, 0, 0};
    RotationTransform degenerate("r", "x", "y", {zero});
    EXPECT_FALSE(bindOne(degenerate, h, h));
}

// ---------------------------------------------------------------------------------------------
// PoseSmoother

namespace {

bool allFinite(const Pose& p) {
    for (const Quat& q : p.joints)
        if (!isFinite(q)) return false;
    return isFinite(p.anchorPosition) && isFinite(p.anchorRotation) && isFinite(p.pelvisOffset);
}

}  // namespace

TEST(Smoother, ConstantInputConverges) {
    std::mt19937 rng(108);
    const LayoutPtr& h = humanoidLayout();
    PoseSmoother smooth("s", "a", "b", {});
    ASSERT_TRUE(bindOne(smooth, h, h));
    const Pose start = randomPose(h, rng);
    const Pose target = randomPose(h, rng);
    Pose out = Pose::rest(h);
    runOne(smooth, start, out, 0.0);
    // The first frame is passed through (nothing to smooth against).
    EXPECT_TRUE(sameRotation(out.joints[5], start.joints[5], 1e-6f));
    for (int k = 1; k <= 450; ++k) runOne(smooth, target, out, k / 90.0);
    for (size_t j = 0; j < h->jointCount(); ++j) EXPECT_TRUE(sameRotation(out.joints[j], target.joints[j], 1e-3f));
    EXPECT_TRUE(near(out.anchorPosition, target.anchorPosition, 1e-3f));
    EXPECT_TRUE(sameRotation(out.anchorRotation, target.anchorRotation, 1e-3f));
    EXPECT_TRUE(near(out.pelvisOffset, target.pelvisOffset, 1e-3f));
}

TEST(Smoother, StepInputIsSmoothedAlongTheArc) {
    const LayoutPtr& h = humanoidLayout();
    PoseSmoother smooth("s", "a", "b", {});
    ASSERT_TRUE(bindOne(smooth, h, h));
    Pose before = Pose::rest(h);
    Pose after = Pose::rest(h);
    for (Quat& q : after.joints) q = axisAngle({0, 1, 0}, 1.0f);
    after.anchorPosition = {1.0f, 0.0f, 0.0f};
    Pose out = Pose::rest(h);
    for (int k = 0; k < 10; ++k) runOne(smooth, before, out, k / 90.0);
    runOne(smooth, after, out, 10 / 90.0);
    ASSERT_TRUE(allFinite(out));
    for (const Quat& q : out.joints) {
        const float fromOld = rotationDistance(q, kIdentityQuat);
        const float toNew = rotationDistance(q, after.joints[0]);
        EXPECT_GT(fromOld, 1e-4f);
        EXPECT_GT(toNew, 1e-4f);
        EXPECT_NEAR(fromOld + toNew, 1.0f, 1e-3f);  // on the arc between them
    }
    EXPECT_GT(out.anchorPosition.x, 0.0f);
    EXPECT_LT(out.anchorPosition.x, 1.0f);
    // Monotone approach afterwards.
    float previous = out.anchorPosition.x;
    for (int k = 11; k < 30; ++k) {
        runOne(smooth, after, out, k / 90.0);
        EXPECT_GT(out.anchorPosition.x, previous);
        EXPECT_LE(out.anchorPosition.x, 1.0f);
        previous = out.anchorPosition.x;
    }
}

TEST(Smoother, NoNaNForRepeatedTimesTinyStepsAndHalfTurns) {
    const LayoutPtr& h = humanoidLayout();
    PoseSmoother::Options o;
    o.beta = 1000.0;
    PoseSmoother smooth("s", "a", "b", o);
    ASSERT_TRUE(bindOne(smooth, h, h));
    Pose a = Pose::rest(h);
    Pose b = Pose::rest(h);
    for (Quat& q : b.joints) q = axisAngle({0, 0, 1}, kPi);  // half a turn away
    b.anchorRotation = axisAngle({1, 0, 0}, kPi);
    Pose out = Pose::rest(h);
    runOne(smooth, a, out, 1.0);
    runOne(smooth, b, out, 1.0);  // same time: dt = 0
    EXPECT_TRUE(allFinite(out));
    runOne(smooth, a, out, 1.0 + 1e-7);  // tiny dt
    EXPECT_TRUE(allFinite(out));
    runOne(smooth, b, out, 1.0 + 2e-7);
    EXPECT_TRUE(allFinite(out));
    runOne(smooth, b, out, 0.5);  // clock going back restarts the filter at the input
    EXPECT_TRUE(allFinite(out));
    EXPECT_TRUE(sameRotation(out.joints[0], b.joints[0], 1e-5f));
    for (const Quat& q : out.joints) EXPECT_NEAR(glm::length(q), 1.0f, 1e-4f);
}

TEST(Smoother, ParametersAndBindErrors) {
    const LayoutPtr& h = humanoidLayout();
    PoseSmoother smooth("s", "a", "b", {});
    ASSERT_TRUE(bindOne(smooth, h, h));
    ASSERT_TRUE(smooth.setParameter("min_cutoff", 3.0));
    EXPECT_EQ(smooth.parameter("min_cutoff"), std::optional<double>(3.0));
    EXPECT_FALSE(smooth.setParameter("min_cutoff", 0.0));
    EXPECT_FALSE(smooth.setParameter("beta", -1.0));
    EXPECT_EQ(smooth.parameter("min_cutoff"), std::optional<double>(3.0));
    PoseSmoother::Options bad;
    bad.minCutoffHz = 0.0;
    PoseSmoother invalid("s", "a", "b", bad);
    EXPECT_FALSE(bindOne(invalid, h, h));
}

TEST(Smoother, WithoutBetaItIsAFirstOrderLowPass) {
    const LayoutPtr& h = humanoidLayout();
    auto responseAfterOneFrame = [&](double cutoff) {
        PoseSmoother::Options o;
        o.minCutoffHz = cutoff;
        o.beta = 0.0;
        PoseSmoother smooth("s", "a", "b", o);
        EXPECT_TRUE(bindOne(smooth, h, h));
        Pose in = Pose::rest(h);
        Pose out = Pose::rest(h);
        runOne(smooth, in, out, 0.0);
        in.anchorPosition = {1.0f, 0.0f, 0.0f};
        runOne(smooth, in, out, 1.0 / 90.0);
        return out.anchorPosition.x;
    };
    // With beta = 0 the filter is a first-order low pass: alpha = 1 / (1 + tau / dt), tau = 1 / (2 pi fc).
    for (double fc : {0.5, 2.0, 10.0}) {
        const double tau = 1.0 / (2.0 * 3.14159265358979 * fc);
        EXPECT_NEAR(responseAfterOneFrame(fc), 1.0 / (1.0 + tau * 90.0), 1e-5);
    }
}

// ---------------------------------------------------------------------------------------------
// PoseAttach

TEST(Attach, AnchorIsTheJointWorldTransformTimesTheOffset) {
    std::mt19937 rng(109);
    const LayoutPtr& h = humanoidLayout();
    for (const char* name : {"Hips", "UpperChest", "RightHand", "LeftIndexTip"}) {
        PoseAttach::Options o;
        o.joint = name;
        o.position = {0.05f, 0.1f, -0.02f};
        o.rotationDegrees = {10.0f, 20.0f, 30.0f};
        PoseAttach attach("t", "body", "arm", o);
        ASSERT_TRUE(bindOne(attach, h, leftArmLayout()));
        EXPECT_TRUE(attach.writes().anchor);
        EXPECT_FALSE(attach.writes().pelvis);
        for (uint8_t w : attach.writes().joints) EXPECT_EQ(w, 0);

        const Pose body = randomPose(h, rng);
        Pose arm = Pose::rest(leftArmLayout());
        const Quat sentinel = axisAngle({0, 1, 1}, 0.4f);
        for (Quat& q : arm.joints) q = sentinel;
        runOne(attach, body, arm);

        const Transform jointWorld = worldOf(body)[joint(h, name)];
        const Quat offsetRotation =
            axisAngle({0, 0, 1}, deg(30.0f)) * axisAngle({0, 1, 0}, deg(20.0f)) * axisAngle({1, 0, 0}, deg(10.0f));
        EXPECT_TRUE(near(arm.anchorPosition, jointWorld.position + jointWorld.rotation * o.position, 1e-5f)) << name;
        EXPECT_TRUE(sameRotation(arm.anchorRotation, jointWorld.rotation * offsetRotation, 1e-4f)) << name;
        for (const Quat& q : arm.joints) EXPECT_EQ(q, sentinel);
    }
    PoseAttach::Options missing;
    missing.joint = "Tail";
    PoseAttach bad("t", "body", "arm", missing);
    const Status s = bindOne(bad, h, leftArmLayout());
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Tail"));
}


TEST(Attach, OffsetIsARunTimeParameter) {
    std::mt19937 rng(112);
    const LayoutPtr& h = humanoidLayout();
    PoseAttach::Options o;
    o.joint = "UpperChest";
    PoseAttach attach("t", "body", "arm", o);
    ASSERT_TRUE(bindOne(attach, h, leftArmLayout()));
    ASSERT_EQ(attach.parameters().size(), 6u);
    const Pose body = randomPose(h, rng);
    Pose arm = Pose::rest(leftArmLayout());
    const Transform jointWorld = worldOf(body)[joint(h, "UpperChest")];
    runOne(attach, body, arm);
    EXPECT_TRUE(near(arm.anchorPosition, jointWorld.position, 1e-5f));

    ASSERT_TRUE(attach.setParameter("position.y", 0.2));
    ASSERT_TRUE(attach.setParameter("position.z", -0.1));
    ASSERT_TRUE(attach.setParameter("rotation.z", 90.0));
    EXPECT_EQ(attach.parameter("position.y"), std::optional<double>(0.2f));
    EXPECT_EQ(attach.parameter("position.z"), std::optional<double>(-0.1f));
    EXPECT_EQ(attach.parameter("rotation.z"), std::optional<double>(90.0));
    EXPECT_EQ(attach.parameter("rotation.x"), std::optional<double>(0.0));
    runOne(attach, body, arm);
    const Vec3 offset{0.0f, 0.2f, -0.1f};
    EXPECT_TRUE(near(arm.anchorPosition, jointWorld.position + jointWorld.rotation * offset, 1e-5f));
    EXPECT_TRUE(sameRotation(arm.anchorRotation, jointWorld.rotation * axisAngle({0, 0, 1}, deg(90.0f)), 1e-4f));

    EXPECT_FALSE(attach.setParameter("position.x", 1000.5));
    EXPECT_FALSE(attach.setParameter("rotation.x", -361.0));
    EXPECT_FALSE(attach.setParameter("position.w", 0.0));
    EXPECT_FALSE(attach.setParameter("joint", 1.0));
    EXPECT_EQ(attach.parameter("position.x"), std::optional<double>(0.0));
    EXPECT_EQ(attach.parameter("rotation.x"), std::optional<double>(0.0));
    EXPECT_EQ(attach.parameter("position.w"), std::nullopt);
}

// ---------------------------------------------------------------------------------------------
// KeyframeSource

namespace {

Status bindSource(Converter& c, const LayoutPtr& out) {
    return c.bind(BindContext{{}, out});
}

void runSource(Converter& c, double t, Pose& out) {
    c.run(EvalContext{t, 0}, {}, out);
}

KeyframeSource::Options armSwing(bool loop) {
    const Quat up = axisAngle({0, 0, 1}, deg(90.0f));
    KeyframeSource::Options o;
    o.loop = loop;
    o.keys = {{0.0, {0, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", kIdentityQuat}}},
              {1.0, {1, 0, 0}, axisAngle({0, 1, 0}, deg(90.0f)), {0, -0.2f, 0}, {{"LeftUpperArm", up}, {"Head", up}}},
              {2.0, {0, 0, 0}, kIdentityQuat, {0, 0, 0}, {{"LeftUpperArm", kIdentityQuat}}}};
    return o;
}

::testing::AssertionResult armAt(const Pose& out, float degrees) {
    const size_t j = out.layout->findJoint("LeftUpperArm").value();
    return sameRotation(out.joints[j], axisAngle({0, 0, 1}, deg(degrees)), 1e-4f);
}

}  // namespace

TEST(Keyframes, InterpolatesBetweenKeys) {
    const LayoutPtr& h = humanoidLayout();
    KeyframeSource src("k", "out", armSwing(false));
    ASSERT_TRUE(bindSource(src, h));
    Pose out = Pose::rest(h);
    runSource(src, 0.25, out);
    EXPECT_TRUE(armAt(out, 22.5f));
    EXPECT_TRUE(near(out.anchorPosition, {0.25f, 0, 0}));
    EXPECT_TRUE(near(out.pelvisOffset, {0, -0.05f, 0}));
    EXPECT_TRUE(sameRotation(out.anchorRotation, axisAngle({0, 1, 0}, deg(22.5f))));
    // A joint a key does not name is at rest in that key: the head goes 0 -> 90 -> 0 too.
    EXPECT_TRUE(sameRotation(out.joints[joint(h, "Head")], axisAngle({0, 0, 1}, deg(22.5f))));
    EXPECT_TRUE(sameRotation(out.joints[joint(h, "RightUpperArm")], kIdentityQuat));
    runSource(src, 1.0, out);
    EXPECT_TRUE(armAt(out, 90.0f));
    runSource(src, 1.5, out);
    EXPECT_TRUE(armAt(out, 45.0f));
    EXPECT_TRUE(near(out.anchorPosition, {0.5f, 0, 0}));
    // Without loop, times outside the keys hold the end keys.
    runSource(src, 5.0, out);
    EXPECT_TRUE(armAt(out, 0.0f));
    EXPECT_TRUE(near(out.anchorPosition, {0, 0, 0}));
    runSource(src, -3.0, out);
    EXPECT_TRUE(armAt(out, 0.0f));
    runSource(src, 1.75, out);
    EXPECT_TRUE(armAt(out, 22.5f));
}

TEST(Keyframes, Loops) {
    const LayoutPtr& h = humanoidLayout();
    KeyframeSource src("k", "out", armSwing(true));
    ASSERT_TRUE(bindSource(src, h));
    Pose out = Pose::rest(h);
    for (double period : {0.0, 2.0, 4.0, 20.0, -2.0}) {
        runSource(src, 0.25 + period, out);
        EXPECT_TRUE(armAt(out, 22.5f)) << period;
        runSource(src, 1.5 + period, out);
        EXPECT_TRUE(armAt(out, 45.0f)) << period;
        EXPECT_TRUE(near(out.anchorPosition, {0.5f, 0, 0}, 1e-4f)) << period;
    }
    // A phase shift through the time_offset parameter.
    ASSERT_TRUE(src.setParameter("time_offset", 0.5));
    EXPECT_EQ(src.parameter("time_offset"), std::optional<double>(0.5));
    runSource(src, 0.5, out);
    EXPECT_TRUE(armAt(out, 90.0f));
    runSource(src, 1.75, out);  // 2.25 wraps to 0.25
    EXPECT_TRUE(armAt(out, 22.5f));

    // Keys not starting at 0: the loop runs from the first key to the last.
    KeyframeSource::Options shifted = armSwing(true);
    for (auto& k : shifted.keys) k.time += 10.0;
    KeyframeSource late("k", "out", shifted);
    ASSERT_TRUE(bindSource(late, h));
    runSource(late, 10.25, out);
    EXPECT_TRUE(armAt(out, 22.5f));
    runSource(late, 0.25, out);  // 10 s earlier = 5 periods
    EXPECT_TRUE(armAt(out, 22.5f));
}

TEST(Keyframes, BindErrors) {
    const LayoutPtr& h = humanoidLayout();
    KeyframeSource::Options equalTimes = armSwing(true);
    equalTimes.keys[2].time = 1.0;
    KeyframeSource a("k", "out", equalTimes);
    Status s = bindSource(a, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "key 3")) << s.message();

    KeyframeSource::Options decreasing = armSwing(true);
    decreasing.keys[1].time = -1.0;
    KeyframeSource b("k", "out", decreasing);
    s = bindSource(b, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "key 2")) << s.message();

    KeyframeSource::Options unknown = armSwing(true);
    unknown.keys[1].joints.push_back({"Tail", kIdentityQuat});
    KeyframeSource c("k", "out", unknown);
    s = bindSource(c, h);
    ASSERT_FALSE(s);
    EXPECT_TRUE(contains(s.message(), "Tail")) << s.message();

    KeyframeSource d("k", "out", {});
    EXPECT_FALSE(bindSource(d, h));

    // A source takes no inputs.
    KeyframeSource e("k", "out", armSwing(true));
    const std::vector<LayoutPtr> one{h};
    EXPECT_FALSE(e.bind(BindContext{one, h}));
}
