// Full-body IK: reaching, clamping, anatomical bending, degenerate input, calibration, feet.
#include "posesynth/ik/full_body.hpp"
#include "../../support/allocation_counter.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

using namespace posesynth;
using core::BindPoint;
using core::Quat;
using core::Transform;
using core::Vec3;

namespace {

struct Fixture {
    ik::SolverSettings settings;
    ik::FullBodySolver solver;
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    std::vector<Transform> world = std::vector<Transform>(core::humanoidLayout()->jointCount());
    std::vector<Transform> rest = std::vector<Transform>(core::humanoidLayout()->jointCount());

    Fixture() {
        EXPECT_TRUE(solver.setup(core::humanoidLayout(), settings).isOk());
        core::computeWorldTransforms(core::Pose::rest(core::humanoidLayout()), rest);
    }
    size_t j(const char* name) const { return *core::humanoidLayout()->findJoint(name); }
    // A rig of the avatar standing at rest, with its hands hanging (A-pose targets).
    core::Rig standing() const {
        core::Rig rig;
        rig.set(BindPoint::Head, rest[j("Head")] * settings.offsets.head);
        rig.set(BindPoint::LeftHand, Transform{rest[j("LeftUpperArm")].position + Vec3{0.05f, -0.5f, 0.05f}, core::kIdentityQuat} *
                                         settings.offsets.leftHand);
        rig.set(BindPoint::RightHand, Transform{rest[j("RightUpperArm")].position + Vec3{-0.05f, -0.5f, 0.05f}, core::kIdentityQuat} *
                                          settings.offsets.rightHand);
        return rig;
    }
    void solve(const core::Rig& rig, double t) {
        solver.solve(rig, t, pose);
        core::computeWorldTransforms(pose, world);
    }
    // Where the solver is asked to put a hand bone.
    Vec3 handTarget(const core::Rig& rig, int side) const {
        const Transform& off = side == 0 ? settings.offsets.leftHand : settings.offsets.rightHand;
        return (rig[side == 0 ? BindPoint::LeftHand : BindPoint::RightHand].pose * core::inverse(off)).position;
    }
};

bool finite(const core::Pose& p) {
    if (!core::isFinite(p.anchorPosition) || !core::isFinite(p.anchorRotation) || !core::isFinite(p.pelvisOffset)) return false;
    for (const Quat& q : p.joints)
        if (!core::isFinite(q) || std::abs(glm::length(q) - 1.0f) > 1e-3f) return false;
    return true;
}

float angleAt(const Vec3& a, const Vec3& b, const Vec3& c) {  // interior angle at b, degrees
    const Vec3 u = glm::normalize(a - b), v = glm::normalize(c - b);
    return glm::degrees(std::acos(std::clamp(glm::dot(u, v), -1.0f, 1.0f)));
}

}  // namespace

TEST(FullBodyIk, HeadAndHandsReachReachableTargetsExactly) {
    Fixture f;
    core::Rig rig = f.standing();
    // Reach forward and up with the right hand, to the side with the left.
    rig.set(BindPoint::RightHand, Transform{Vec3{-0.25f, 1.45f, 0.35f}, core::quatFromEulerDegrees({0, 30, 10})});
    rig.set(BindPoint::LeftHand, Transform{Vec3{0.45f, 1.1f, 0.15f}, core::quatFromEulerDegrees({20, 0, 0})});
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    const Transform headTarget = rig[BindPoint::Head].pose * core::inverse(f.settings.offsets.head);
    EXPECT_LT(glm::length(f.world[f.j("Head")].position - headTarget.position), 0.01f);
    EXPECT_LT(core::angleBetween(f.world[f.j("Head")].rotation, headTarget.rotation), 1e-3f);
    for (int s = 0; s < 2; ++s) {
        EXPECT_LT(glm::length(f.world[f.j(s == 0 ? "LeftHand" : "RightHand")].position - f.handTarget(rig, s)), 1e-3f) << s;
    }
    const Transform rightGrip = rig[BindPoint::RightHand].pose * core::inverse(f.settings.offsets.rightHand);
    EXPECT_LT(core::angleBetween(f.world[f.j("RightHand")].rotation, rightGrip.rotation), 1e-3f);
}

TEST(FullBodyIk, UnreachableTargetIsClampedAlongTheReach) {
    Fixture f;
    core::Rig rig = f.standing();
    const Vec3 far{-2.5f, 1.4f, 0.5f};
    rig.set(BindPoint::RightHand, Transform{far, core::kIdentityQuat} * f.settings.offsets.rightHand);
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    const Vec3 shoulder = f.world[f.j("RightUpperArm")].position;
    const Vec3 elbow = f.world[f.j("RightLowerArm")].position;
    const Vec3 hand = f.world[f.j("RightHand")].position;
    const float armLength = 0.28f + 0.25f;
    EXPECT_NEAR(glm::length(hand - shoulder), armLength, 2e-3f);  // straight arm
    EXPECT_GT(angleAt(shoulder, elbow, hand), 178.0f);
    // Pointing at the target.
    EXPECT_GT(glm::dot(glm::normalize(hand - shoulder), glm::normalize(f.handTarget(rig, 1) - shoulder)), 0.999f);
}

TEST(FullBodyIk, ElbowsAndKneesBendTheAnatomicalWay) {
    Fixture f;
    core::Rig rig = f.standing();
    // Hands close in front of the chest: a strongly bent elbow.
    rig.set(BindPoint::LeftHand, Transform{Vec3{0.1f, 1.25f, 0.25f}, core::kIdentityQuat} * f.settings.offsets.leftHand);
    rig.set(BindPoint::RightHand, Transform{Vec3{-0.1f, 1.25f, 0.25f}, core::kIdentityQuat} * f.settings.offsets.rightHand);
    // Crouch: the head 35 cm lower.
    Transform head = rig[BindPoint::Head].pose;
    head.position.y -= 0.35f;
    rig.set(BindPoint::Head, head);
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    for (const char* side : {"Left", "Right"}) {
        const std::string s = side;
        const Vec3 shoulder = f.world[f.j((s + "UpperArm").c_str())].position;
        const Vec3 elbow = f.world[f.j((s + "LowerArm").c_str())].position;
        const Vec3 hand = f.world[f.j((s + "Hand").c_str())].position;
        EXPECT_LT(angleAt(shoulder, elbow, hand), 120.0f) << side;
        // The elbow sits off the shoulder-hand line on the natural side: down, back and out.
        const Vec3 line = glm::normalize(hand - shoulder);
        const Vec3 off = (elbow - shoulder) - line * glm::dot(elbow - shoulder, line);
        const float out = s == "Left" ? 1.0f : -1.0f;
        EXPECT_GT(glm::dot(off, glm::normalize(Vec3{out * 0.45f, -1.0f, -0.35f})), 0.05f) << side;
        EXPECT_LT(elbow.y, 0.5f * (shoulder.y + hand.y)) << side;
        const Vec3 hip = f.world[f.j((s + "UpperLeg").c_str())].position;
        const Vec3 knee = f.world[f.j((s + "LowerLeg").c_str())].position;
        const Vec3 ankle = f.world[f.j((s + "Foot").c_str())].position;
        EXPECT_LT(angleAt(hip, knee, ankle), 150.0f) << side;  // the crouch bends the knee
        const Vec3 legMid = 0.5f * (hip + ankle);
        EXPECT_GT(knee.z, legMid.z + 0.05f) << side;  // forward, never backwards
        EXPECT_NEAR(ankle.y, 0.08f, 0.01f) << side;   // feet stay on the floor
    }
}

TEST(FullBodyIk, DegenerateInputsNeverProduceNaN) {
    Fixture f;
    core::Rig empty;  // every bind missing
    f.solve(empty, 0.0);
    EXPECT_TRUE(finite(f.pose));
    core::Rig rig = f.standing();
    // Both hands exactly at the shoulder joint (zero reach), head coincident with a hand.
    rig.set(BindPoint::LeftHand, Transform{f.rest[f.j("LeftUpperArm")].position, core::kIdentityQuat} * f.settings.offsets.leftHand);
    rig.set(BindPoint::RightHand, rig[BindPoint::LeftHand].pose);
    rig.set(BindPoint::Head, rig[BindPoint::LeftHand].pose);
    f.solve(rig, 0.1);
    EXPECT_TRUE(finite(f.pose));
    // Head straight down, feet trackers at the hips.
    rig = f.standing();
    rig.set(BindPoint::Head, Transform{Vec3{0, 1.6f, 0}, core::quatFromEulerDegrees({90, 0, 0})});
    rig.set(BindPoint::LeftFoot, Transform{f.rest[f.j("Hips")].position, core::kIdentityQuat});
    rig.set(BindPoint::RightFoot, Transform{f.rest[f.j("Hips")].position, core::kIdentityQuat});
    f.solve(rig, 0.2);
    EXPECT_TRUE(finite(f.pose));
    // A zero-length-limb layout is refused at setup instead of dividing by zero later.
    core::RawLayout raw = core::humanoidRawLayout();
    raw.name = "flat";
    for (auto& g : raw.groups)
        for (auto& joint : g.joints) joint.restOffset = Vec3{0.0f};
    ik::FullBodySolver degenerate;
    EXPECT_FALSE(degenerate.setup(core::PoseLayoutBuilder::buildOrError(raw).value(), {}).isOk());
    // And a layout that is not humanoid-shaped names what is missing.
    const auto s = degenerate.setup(core::leftArmLayout(), {});
    ASSERT_FALSE(s.isOk());
    EXPECT_NE(s.message().find("Hips"), std::string::npos);
}

TEST(FullBodyIk, DeterministicForTheSameInputs) {
    Fixture a, b;
    core::Rig rig = a.standing();
    for (int frame = 0; frame < 60; ++frame) {
        const float t = static_cast<float>(frame) / 60.0f;
        Transform head = rig[BindPoint::Head].pose;
        head.position.x = 0.3f * std::sin(t * 3.0f);
        rig.set(BindPoint::Head, head);
        a.solve(rig, t);
        b.solve(rig, t);
    }
    for (size_t j = 0; j < a.pose.joints.size(); ++j) EXPECT_EQ(a.pose.joints[j], b.pose.joints[j]);
    EXPECT_EQ(a.pose.anchorPosition, b.pose.anchorPosition);
}

TEST(FullBodyIk, ZeroHeapAllocationsPerSolve) {
    Fixture f;
    core::Rig rig = f.standing();
    f.solve(rig, 0.0);
    test::AllocationCounter counter;
    for (int frame = 1; frame <= 200; ++frame) {
        Transform head = rig[BindPoint::Head].pose;
        head.position.z = 0.01f * static_cast<float>(frame);  // walk forward: feet step
        rig.set(BindPoint::Head, head);
        // The second half with a chest tracker, the last quarter with a waist tracker too.
        if (frame > 100) rig.set(BindPoint::Chest, Transform{f.rest[f.j("UpperChest")].position + Vec3{0, 0, head.position.z}, core::kIdentityQuat});
        if (frame > 150) rig.set(BindPoint::Waist, Transform{f.rest[f.j("Hips")].position + Vec3{0, 0, head.position.z}, core::kIdentityQuat});
        f.solver.solve(rig, frame / 90.0, f.pose);
    }
    EXPECT_EQ(counter.stop(), 0u);
    // The counter does count.
    test::AllocationCounter control;
    auto* probe = new std::vector<int>(10);
    const uint64_t counted = control.stop();
    delete probe;
    EXPECT_GE(counted, 2u);
}

TEST(FullBodyIk, CalibrationScalesAShortUserToTheAvatar) {
    Fixture f;
    core::Rig user = f.standing();
    // A user 25 % smaller in every dimension (about the floor point below the head).
    const Vec3 ground{user[BindPoint::Head].pose.position.x, 0, user[BindPoint::Head].pose.position.z};
    for (BindPoint p : {BindPoint::Head, BindPoint::LeftHand, BindPoint::RightHand}) {
        Transform t = user[p].pose;
        t.position = ground + 0.75f * (t.position - ground);
        user.set(p, t);
    }
    ik::SolverSettings settings;
    settings.calibration.userEyeHeight = user[BindPoint::Head].pose.position.y;
    ik::FullBodySolver solver;
    ASSERT_TRUE(solver.setup(core::humanoidLayout(), settings).isOk());
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    solver.solve(user, 0.0, pose);
    std::vector<Transform> world(pose.jointCount());
    core::computeWorldTransforms(pose, world);
    // The avatar's head is at the avatar's own height, not the user's.
    EXPECT_NEAR(world[f.j("Head")].position.y, f.rest[f.j("Head")].position.y, 0.01f);
    // Without calibration the avatar would have to crouch to the user's height.
    f.solve(user, 0.0);
    EXPECT_LT(f.world[f.j("Head")].position.y, f.rest[f.j("Head")].position.y - 0.2f);
    // Calibration from a T-pose measures the eye height and grip span.
    core::Rig tpose;
    tpose.set(BindPoint::Head, Transform{{0, 1.5f, 0}, core::kIdentityQuat});
    tpose.set(BindPoint::LeftHand, Transform{{0.7f, 1.3f, 0}, core::kIdentityQuat});
    tpose.set(BindPoint::RightHand, Transform{{-0.7f, 1.3f, 0}, core::kIdentityQuat});
    const ik::Calibration c = ik::FullBodySolver::calibrateFromTPose(tpose);
    EXPECT_FLOAT_EQ(c.userEyeHeight, 1.5f);
    EXPECT_FLOAT_EQ(c.userGripSpan, 1.4f);
}

TEST(FullBodyIk, ProceduralFeetStayPlantedThenStepAfterTheBody) {
    Fixture f;
    core::Rig rig = f.standing();
    f.solve(rig, 0.0);
    const Vec3 leftStart = f.world[f.j("LeftFoot")].position;
    // A small sway: the feet stay exactly where they are.
    Transform head = rig[BindPoint::Head].pose;
    head.position.x += 0.08f;
    rig.set(BindPoint::Head, head);
    f.solve(rig, 0.1);
    EXPECT_LT(glm::length(f.world[f.j("LeftFoot")].position - leftStart), 1e-3f);
    // Walk 1 m forward over 2 s: the feet follow by stepping.
    for (int frame = 1; frame <= 180; ++frame) {
        Transform h = rig[BindPoint::Head].pose;
        h.position.z = std::min(1.0f, frame / 120.0f);
        rig.set(BindPoint::Head, h);
        f.solve(rig, 0.1 + frame / 90.0);
    }
    // Each foot ends within one step threshold of its stance below the hips, far from the start.
    const float hipsZ = f.world[f.j("Hips")].position.z;
    EXPECT_NEAR(f.world[f.j("LeftFoot")].position.z, hipsZ, f.settings.stepDistance);
    EXPECT_NEAR(f.world[f.j("RightFoot")].position.z, hipsZ, f.settings.stepDistance);
    EXPECT_GT(f.world[f.j("LeftFoot")].position.z - leftStart.z, 0.6f);
    EXPECT_NEAR(f.world[f.j("LeftFoot")].position.y, 0.08f, 0.01f);
}

TEST(FullBodyIk, LostHandHoldsThenBlendsToTheSide) {
    Fixture f;
    core::Rig rig = f.standing();
    rig.set(BindPoint::RightHand, Transform{Vec3{-0.2f, 1.4f, 0.4f}, core::kIdentityQuat} * f.settings.offsets.rightHand);
    f.solve(rig, 0.0);
    const Vec3 reached = f.world[f.j("RightHand")].position;
    rig[BindPoint::RightHand].positionValid = rig[BindPoint::RightHand].tracked = false;
    f.solve(rig, 0.3);  // within the hold time: unchanged
    EXPECT_LT(glm::length(f.world[f.j("RightHand")].position - reached), 1e-3f);
    f.solve(rig, 2.0);  // long lost: the arm hangs at the side
    const Vec3 hand = f.world[f.j("RightHand")].position;
    const Vec3 shoulder = f.world[f.j("RightUpperArm")].position;
    EXPECT_LT(hand.y, shoulder.y - 0.4f);
    EXPECT_TRUE(finite(f.pose));
}

TEST(FullBodyIk, ThreePointPelvisFacesTheLineBetweenTheHands) {
    Fixture f;
    core::Rig rig = f.standing();
    // Hands in front of the chest, their line turned 40 degrees to the left of where the head looks
    // (the left hand back, the right forward): the pelvis turns the same way, by less or as much.
    const Quat turn = core::quatFromAxisAngle({0, 1, 0}, glm::radians(40.0f));
    const Vec3 centre{0.0f, 1.2f, 0.25f};
    rig.set(BindPoint::LeftHand, Transform{centre + turn * Vec3{0.25f, 0, 0}, core::kIdentityQuat} * f.settings.offsets.leftHand);
    rig.set(BindPoint::RightHand, Transform{centre + turn * Vec3{-0.25f, 0, 0}, core::kIdentityQuat} * f.settings.offsets.rightHand);
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    const Vec3 forward = f.world[f.j("Hips")].rotation * Vec3{0, 0, 1};
    const float yaw = glm::degrees(std::atan2(forward.x, forward.z));
    EXPECT_GT(yaw, 20.0f);
    EXPECT_LE(yaw, 40.5f);
    // The head still looks ahead.
    EXPECT_LT(core::angleBetween(f.world[f.j("Head")].rotation, f.rest[f.j("Head")].rotation), 1e-3f);
    // Crossed arms (the left hand on the right): no turn.
    rig.set(BindPoint::LeftHand, Transform{centre + Vec3{-0.2f, 0, 0}, core::kIdentityQuat} * f.settings.offsets.leftHand);
    rig.set(BindPoint::RightHand, Transform{centre + Vec3{0.2f, 0, 0.02f}, core::kIdentityQuat} * f.settings.offsets.rightHand);
    f.solve(rig, 1.0);
    ASSERT_TRUE(finite(f.pose));
    const Vec3 crossed = f.world[f.j("Hips")].rotation * Vec3{0, 0, 1};
    EXPECT_LT(std::abs(glm::degrees(std::atan2(crossed.x, crossed.z))), 1.0f);
}

TEST(FullBodyIk, ProceduralFeetStepOntoARaisedFloorAndForwardWhenSitting) {
    Fixture f;
    core::Rig rig = f.standing();
    const Transform standingHead = rig[BindPoint::Head].pose;
    f.solve(rig, 0.0);
    // Standing on a 40 cm box: the head 40 cm higher for a second; the feet step up under the body.
    Transform head = standingHead;
    head.position.y += 0.4f;
    rig.set(BindPoint::Head, head);
    for (int frame = 1; frame <= 90; ++frame) f.solve(rig, frame / 90.0);
    ASSERT_TRUE(finite(f.pose));
    for (const char* foot : {"LeftFoot", "RightFoot"}) EXPECT_GT(f.world[f.j(foot)].position.y, 0.08f + 0.25f) << foot;
    // Sitting on the floor: the head at 65 cm; the pelvis near the floor, the feet in front of it.
    head = standingHead;
    head.position.y = 0.65f;
    rig.set(BindPoint::Head, head);
    for (int frame = 91; frame <= 180; ++frame) f.solve(rig, frame / 90.0);
    ASSERT_TRUE(finite(f.pose));
    const Vec3 hips = f.world[f.j("Hips")].position;
    EXPECT_LT(hips.y, 0.35f);
    for (const char* foot : {"LeftFoot", "RightFoot"}) {
        EXPECT_NEAR(f.world[f.j(foot)].position.y, 0.08f, 0.01f) << foot;
        EXPECT_GT(f.world[f.j(foot)].position.z, hips.z + 0.2f) << foot;
    }
}

TEST(FullBodyIk, FootTrackersPlaceTheFeet) {
    Fixture f;
    core::Rig rig = f.standing();
    const Transform leftFoot{Vec3{0.15f, 0.15f, 0.2f}, core::quatFromEulerDegrees({0, 20, 0})};  // within reach
    rig.set(BindPoint::LeftFoot, leftFoot);
    rig.set(BindPoint::RightFoot, Transform{Vec3{-0.1f, 0.08f, -0.1f}, core::kIdentityQuat});
    f.solve(rig, 0.0);
    EXPECT_LT(glm::length(f.world[f.j("LeftFoot")].position - leftFoot.position), 1e-3f);
    EXPECT_LT(core::angleBetween(f.world[f.j("LeftFoot")].rotation, leftFoot.rotation), 1e-3f);
}

TEST(FullBodyIk, TrackedHandJointsDriveTheFingers) {
    Fixture f;
    // A source hand with curled, spread fingers, as XR_EXT_hand_tracking would report it.
    core::Pose source = core::Pose::rest(core::humanoidLayout());
    const char* fingers[5] = {"Thumb", "Index", "Middle", "Ring", "Little"};
    const char* segments[2][4] = {{"Metacarpal", "Proximal", "Distal", "Tip"}, {"Proximal", "Intermediate", "Distal", "Tip"}};
    for (int fi = 0; fi < 5; ++fi)
        for (int k = 0; k < 3; ++k) {
            const std::string name = std::string("Left") + fingers[fi] + segments[fi == 0 ? 0 : 1][k];
            source.joints[f.j(name.c_str())] = core::quatFromEulerDegrees({5.0f * fi, 10.0f - 5.0f * k, -20.0f - 15.0f * k - 5.0f * fi});
        }
    std::vector<Transform> sw(source.jointCount());
    core::computeWorldTransforms(source, sw);
    core::Rig rig = f.standing();
    core::HandJoints& hand = rig.hands[0];
    hand.valid = true;
    for (auto& t : hand.joints) t = sw[f.j("LeftHand")];  // palm, wrist, metacarpals: at the hand
    const int firstXr[5] = {2, 7, 12, 17, 22};
    for (int fi = 0; fi < 5; ++fi)
        for (int k = 0; k < 4; ++k) {
            const std::string name = std::string("Left") + fingers[fi] + segments[fi == 0 ? 0 : 1][k];
            hand.joints[static_cast<size_t>(firstXr[fi] + k)] = sw[f.j(name.c_str())];
        }
    rig.controllers[0].trigger = 1.0f;  // ignored while the hand is tracked
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    for (int fi = 0; fi < 5; ++fi)
        for (int k = 0; k < 3; ++k) {
            const std::string a = std::string("Left") + fingers[fi] + segments[fi == 0 ? 0 : 1][k];
            const std::string b = std::string("Left") + fingers[fi] + segments[fi == 0 ? 0 : 1][k + 1];
            const Vec3 want = glm::normalize(sw[f.j(b.c_str())].position - sw[f.j(a.c_str())].position);
            const Vec3 got = glm::normalize(f.world[f.j(b.c_str())].position - f.world[f.j(a.c_str())].position);
            EXPECT_GT(glm::dot(want, got), 0.9999f) << a;
        }
    // Without hand tracking the trigger curls the index finger instead.
    rig.hands[0].valid = false;
    f.solve(rig, 0.1);
    EXPECT_GT(core::angleBetween(f.pose.joints[f.j("LeftIndexIntermediate")], core::kIdentityQuat), glm::radians(60.0f));
}

TEST(FullBodyIk, ChestTrackerPlacesTheUpperChestAndThePelvisBelowIt) {
    Fixture f;
    // The trunk bent 40 degrees forward about the hips, the head with it; hands hanging in front.
    const Quat bend = core::quatFromAxisAngle({1, 0, 0}, glm::radians(40.0f));
    const Vec3 hips = f.rest[f.j("Hips")].position;
    auto bent = [&](const char* joint) { return Transform{hips + bend * (f.rest[f.j(joint)].position - hips), bend}; };
    core::Rig rig;
    rig.set(BindPoint::Head, bent("Head") * f.settings.offsets.head);
    rig.set(BindPoint::Chest, bent("UpperChest") * f.settings.offsets.chest);
    for (int s = 0; s < 2; ++s) {
        const Vec3 shoulder = bent(s == 0 ? "LeftUpperArm" : "RightUpperArm").position;
        rig.set(s == 0 ? BindPoint::LeftHand : BindPoint::RightHand,
                Transform{shoulder + Vec3{0.0f, -0.5f, 0.1f}, core::kIdentityQuat} *
                    (s == 0 ? f.settings.offsets.leftHand : f.settings.offsets.rightHand));
    }
    f.solve(rig, 0.0);
    ASSERT_TRUE(finite(f.pose));
    const Transform& upperChest = f.world[f.j("UpperChest")];
    EXPECT_LT(glm::length(upperChest.position - bent("UpperChest").position), 0.01f);
    EXPECT_LT(glm::degrees(core::angleBetween(upperChest.rotation, bend)), 1.0f);
    // The pelvis is behind the chest and the head (which the head-only estimate would not put
    // it), within a few centimetres of where the bent body's pelvis is.
    const Vec3 pelvis = f.world[f.j("Hips")].position;
    EXPECT_LT(pelvis.z, upperChest.position.z - 0.15f);
    EXPECT_LT(glm::length(pelvis - hips), 0.08f);

    // Without the chest tracker the same head and hands give a pelvis further forward.
    core::Rig noChest = rig;
    noChest[BindPoint::Chest] = core::TrackedPose{};
    ik::FullBodySolver other;
    ASSERT_TRUE(other.setup(core::humanoidLayout(), f.settings).isOk());
    core::Pose p = core::Pose::rest(core::humanoidLayout());
    other.solve(noChest, 0.0, p);
    std::vector<Transform> w(core::humanoidLayout()->jointCount());
    core::computeWorldTransforms(p, w);
    EXPECT_GT(glm::length(w[f.j("Hips")].position - hips), glm::length(pelvis - hips));
}

namespace {

// Runs `rig` at 90 Hz from t = 0 to `seconds`, dropping bind `lost` (all of `lost`) at t = 1 s, and
// returns the largest per-frame move of `joint` and its final world position.
struct LossRun {
    float largestStep = 0.0f;
    Vec3 finalPosition{0.0f};
    Vec3 beforeLoss{0.0f};
};
LossRun runLosing(Fixture& f, core::Rig rig, std::initializer_list<BindPoint> lost, const char* joint, double seconds) {
    LossRun r;
    Vec3 previous{0.0f};
    for (int frame = 0; frame <= static_cast<int>(seconds * 90.0); ++frame) {
        const double t = frame / 90.0;
        if (t >= 1.0)
            for (BindPoint p : lost) rig[p].positionValid = rig[p].orientationValid = rig[p].tracked = false;
        f.solve(rig, t);
        EXPECT_TRUE(finite(f.pose)) << t;
        const Vec3 p = f.world[f.j(joint)].position;
        if (frame > 0) r.largestStep = std::max(r.largestStep, glm::length(p - previous));
        if (t < 1.0) r.beforeLoss = p;
        previous = p;
    }
    r.finalPosition = previous;
    return r;
}

}  // namespace

// A lost waist, chest or pair of foot trackers is held, then blends into what the solver does
// without it: no jump on the way, and the same result in the end.
TEST(FullBodyIk, LostBodyTrackersHoldThenBlendWithoutAJump) {
    const float kMaxStep = 0.01f;  // per 90 Hz frame, while nothing else moves
    {   // Waist tracker 12 cm to the left of where the head-only estimate puts the pelvis.
        Fixture f;
        core::Rig rig = f.standing();
        rig.set(BindPoint::Waist, Transform{f.rest[f.j("Hips")].position + Vec3{0.12f, -0.02f, 0.0f}, core::kIdentityQuat});
        const LossRun r = runLosing(f, rig, {BindPoint::Waist}, "Hips", 3.0);
        EXPECT_LT(glm::length(r.beforeLoss - (f.rest[f.j("Hips")].position + Vec3{0.12f, -0.02f, 0.0f})), 1e-3f);
        Fixture without;
        without.solve(without.standing(), 0.0);
        EXPECT_LT(glm::length(r.finalPosition - without.world[without.j("Hips")].position), 1e-3f);
        EXPECT_GT(glm::length(r.finalPosition - r.beforeLoss), 0.1f);
        EXPECT_LT(r.largestStep, kMaxStep);
    }
    {   // Chest tracker with the trunk leaned 25 degrees to the left.
        Fixture f;
        core::Rig rig = f.standing();
        const Quat lean = core::quatFromAxisAngle({0, 0, 1}, glm::radians(25.0f));
        const Vec3 hips = f.rest[f.j("Hips")].position;
        rig.set(BindPoint::Chest, Transform{hips + lean * (f.rest[f.j("UpperChest")].position - hips), lean});
        const LossRun r = runLosing(f, rig, {BindPoint::Chest}, "UpperChest", 3.0);
        Fixture without;
        without.solve(without.standing(), 0.0);
        EXPECT_LT(glm::length(r.finalPosition - without.world[without.j("UpperChest")].position), 1e-3f);
        EXPECT_GT(glm::length(r.finalPosition - r.beforeLoss), 0.05f);
        EXPECT_LT(r.largestStep, kMaxStep);
    }
    {   // Foot trackers in a wide stance: the feet stay where they were tracked, then carry on as
        // procedural feet from there.
        Fixture f;
        core::Rig rig = f.standing();
        const Transform left{Vec3{0.22f, 0.08f, 0.05f}, core::quatFromEulerDegrees({20, 10, 0})};
        rig.set(BindPoint::LeftFoot, left);
        rig.set(BindPoint::RightFoot, Transform{Vec3{-0.2f, 0.08f, -0.05f}, core::kIdentityQuat});
        const LossRun r = runLosing(f, rig, {BindPoint::LeftFoot, BindPoint::RightFoot}, "LeftFoot", 3.0);
        EXPECT_LT(glm::length(r.beforeLoss - left.position), 1e-3f);
        EXPECT_LT(r.largestStep, 0.03f);  // a procedural step may follow: 6 cm lift over 0.25 s
        // The foot's pitch and roll blend out (procedural feet are flat).
        EXPECT_LT(std::abs(glm::dot(f.world[f.j("LeftFoot")].rotation * Vec3{0, 1, 0}, Vec3{0, 0, 1})), 0.02f);
    }
}

// The stages of solve(), run alone (full_body.hpp: sampleBinds ... solveFingers).

TEST(FullBodyStages, RunInOrderTheyAreSolve) {
    // Two solvers on the same moving rig: one through solve(), one stage by stage; every frame's
    // Pose must be identical, bit for bit, tracker loss and fading included.
    Fixture a, b;
    core::Pose staged = core::Pose::rest(core::humanoidLayout());
    double previous = -1e30;  // solve's time before its first frame
    for (int frame = 0; frame < 240; ++frame) {
        const double t = frame / 90.0;
        core::Rig rig = a.standing();
        const float sway = 0.15f * std::sin(static_cast<float>(t) * 3.0f);
        rig.set(BindPoint::Head, Transform{rig[BindPoint::Head].pose.position + Vec3{sway, -0.1f * std::abs(sway), 0.0f},
                                           rig[BindPoint::Head].pose.rotation * core::quatFromEulerDegrees({20.0f * sway, 0, 0})});
        if (frame < 120) rig.set(BindPoint::Waist, Transform{a.rest[a.j("Hips")].position + Vec3{sway, 0, 0}, core::kIdentityQuat} *
                                                        a.settings.offsets.waist);
        if (frame < 60 || frame > 180) {
            rig.set(BindPoint::LeftFoot, Transform{a.rest[a.j("LeftFoot")].position, core::kIdentityQuat} * a.settings.offsets.leftFoot);
            rig.set(BindPoint::RightFoot, Transform{a.rest[a.j("RightFoot")].position, core::kIdentityQuat} * a.settings.offsets.rightFoot);
        }
        rig.controllers[0].trigger = 0.5f;
        a.solve(rig, t);

        const double dt = t - previous;
        previous = t;
        const auto binds = b.solver.sampleBinds(rig, t);
        const auto targets = b.solver.targetsFrom(binds);
        Transform pelvis = b.solver.estimatePelvis(targets, binds);
        const auto feet = b.solver.placeFeet(targets, binds, pelvis, t, dt);
        pelvis = b.solver.fitPelvisToFeet(targets, pelvis, feet);
        b.solver.placeBody(pelvis, staged);
        const Quat facing = staged.anchorRotation;  // placeBody: the anchor faces the pelvis's yaw
        pelvis = b.solver.solveSpineAndHead(targets, pelvis, staged);
        b.solver.solveArms(targets, binds, facing, staged);
        b.solver.solveLegs(targets, binds, feet, pelvis, facing, staged);
        b.solver.solveFingers(rig, staged);

        ASSERT_EQ(staged.anchorPosition, a.pose.anchorPosition) << frame;
        ASSERT_EQ(staged.anchorRotation, a.pose.anchorRotation) << frame;
        ASSERT_EQ(staged.pelvisOffset, a.pose.pelvisOffset) << frame;
        for (size_t j = 0; j < staged.joints.size(); ++j) ASSERT_EQ(staged.joints[j], a.pose.joints[j]) << frame << " " << j;
    }
}

TEST(FullBodyStages, SampleBindsHoldsALostBindThenFadesIt) {
    Fixture f;
    core::Rig rig = f.standing();
    rig.set(BindPoint::Waist, Transform{Vec3{0.1f, 0.9f, 0.0f}, core::kIdentityQuat});
    auto binds = f.solver.sampleBinds(rig, 1.0);
    EXPECT_TRUE(binds[BindPoint::Waist].available);
    EXPECT_EQ(binds[BindPoint::Waist].fallback, 0.0f);
    EXPECT_FALSE(binds[BindPoint::Chest].available);  // never seen
    EXPECT_FALSE(binds[BindPoint::RightFoot].available);

    rig[BindPoint::Waist] = core::TrackedPose{};  // lost
    binds = f.solver.sampleBinds(rig, 1.0 + f.settings.holdSeconds * 0.5);
    EXPECT_TRUE(binds[BindPoint::Waist].available);  // held at its last pose
    EXPECT_EQ(binds[BindPoint::Waist].pose.position, (Vec3{0.1f, 0.9f, 0.0f}));
    EXPECT_EQ(binds[BindPoint::Waist].fallback, 0.0f);
    binds = f.solver.sampleBinds(rig, 1.0 + f.settings.holdSeconds + 0.5 * f.settings.blendSeconds);
    EXPECT_NEAR(binds[BindPoint::Waist].fallback, 0.5f, 1e-4f);  // half way into the fallback
    binds = f.solver.sampleBinds(rig, 1.0 + f.settings.holdSeconds + 2.0 * f.settings.blendSeconds);
    EXPECT_EQ(binds[BindPoint::Waist].fallback, 1.0f);
}

TEST(FullBodyStages, EstimatePelvisTakesATrackedWaistAndOtherwiseHangsBelowTheHead) {
    Fixture f;
    core::Rig rig = f.standing();
    const Transform waist{Vec3{0.2f, 0.85f, -0.1f}, core::quatFromEulerDegrees({0, 30, 0})};
    rig.set(BindPoint::Waist, waist * f.settings.offsets.waist);
    auto binds = f.solver.sampleBinds(rig, 0.0);
    auto targets = f.solver.targetsFrom(binds);
    EXPECT_EQ(targets.waistWeight, 1.0f);
    const Transform pelvis = f.solver.estimatePelvis(targets, binds);
    EXPECT_LT(glm::length(pelvis.position - waist.position), 1e-5f);
    EXPECT_LT(core::angleBetween(pelvis.rotation, waist.rotation), 1e-4f);

    // No waist tracker, standing at rest: the estimate is the rest Hips, below the head.
    Fixture g;
    binds = g.solver.sampleBinds(g.standing(), 0.0);
    targets = g.solver.targetsFrom(binds);
    EXPECT_EQ(targets.waistWeight, 0.0f);
    const Transform below = g.solver.estimatePelvis(targets, binds);
    EXPECT_LT(glm::length(below.position - g.rest[g.j("Hips")].position), 0.02f);
}

TEST(FullBodyStages, FitPelvisToFeetLowersAnEstimateOnlyAsFarAsAllowed) {
    Fixture f;
    const auto binds = f.solver.sampleBinds(f.standing(), 0.0);
    const auto targets = f.solver.targetsFrom(binds);
    Transform pelvis = f.solver.estimatePelvis(targets, binds);
    ik::FullBodySolver::FeetTargets feet;
    feet.position[0] = Vec3{pelvis.position.x + 0.1f, -0.3f, 0.0f};  // far below reach
    feet.position[1] = Vec3{pelvis.position.x - 0.1f, -0.3f, 0.0f};
    feet.tracked = true;
    const Transform fitted = f.solver.fitPelvisToFeet(targets, pelvis, feet);
    EXPECT_LT(fitted.position.y, pelvis.position.y);
    EXPECT_NEAR(pelvis.position.y - fitted.position.y, 0.03f, 1e-5f);  // bounded by kMaxPelvisDrop
    EXPECT_EQ(fitted.position.x, pelvis.position.x);
    feet.tracked = false;  // procedural feet pull much less
    EXPECT_NEAR(pelvis.position.y - f.solver.fitPelvisToFeet(targets, pelvis, feet).position.y, 0.005f, 1e-5f);
}
