// The IK accuracy bench's BVH -> humanoid mapping (tests/ik_bench/mocap_eval.hpp): names, units,
// facing, calibrated layout, rest-aligned bone frames, device poses and the metrics, on small
// hand-written clips; plus (when assimp-testmodels is installed) the real CMU clip 01_01.

#include "mocap_eval.hpp"

#include <gtest/gtest.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace {

using namespace posesynth;
using core::Quat;
using core::Transform;
using core::Vec3;
using ik_eval::TrackingMode;

// ---------------------------------------------------------------------------------------------
// A tiny BVH writer: joints with an offset, every joint 3 rotation channels (root also 3 position
// channels), End Sites on the leaves.

struct TestJoint {
    std::string name;
    int parent;
    Vec3 offset;
};

// A CMU-named skeleton (cgspeed conventions: zero-offset LHipJoint/LowerBack/Neck/LeftShoulder)
// facing +Z, left on +X, in CMU units (1 unit = 0.056444 m). Hip height above the toes = 16.
std::vector<TestJoint> cmuSkeleton() {
    return {
        {"Hips", -1, {0, 0, 0}},                    // 0
        {"LHipJoint", 0, {0, 0, 0}},                // 1
        {"LeftUpLeg", 1, {1.5f, -1.5f, 0.5f}},      // 2
        {"LeftLeg", 2, {0.0f, -7.0f, 0.0f}},        // 3
        {"LeftFoot", 3, {0.0f, -7.0f, 0.0f}},       // 4
        {"LeftToeBase", 4, {0.0f, -0.5f, 2.3f}},    // 5
        {"RHipJoint", 0, {0, 0, 0}},                // 6
        {"RightUpLeg", 6, {-1.5f, -1.5f, 0.5f}},    // 7
        {"RightLeg", 7, {0.0f, -7.0f, 0.0f}},       // 8
        {"RightFoot", 8, {0.0f, -7.0f, 0.0f}},      // 9
        {"RightToeBase", 9, {0.0f, -0.5f, 2.3f}},   // 10
        {"LowerBack", 0, {0, 0, 0}},                // 11
        {"Spine", 11, {0.0f, 2.0f, -0.2f}},         // 12
        {"Spine1", 12, {0.0f, 2.0f, 0.0f}},         // 13
        {"Neck", 13, {0, 0, 0}},                    // 14
        {"Neck1", 14, {0.0f, 1.7f, 0.2f}},          // 15
        {"Head", 15, {0.0f, 1.8f, -0.1f}},          // 16
        {"LeftShoulder", 13, {0, 0, 0}},            // 17
        {"LeftArm", 17, {3.3f, 1.2f, -0.3f}},       // 18
        {"LeftForeArm", 18, {5.0f, 0.0f, 0.0f}},    // 19
        {"LeftHand", 19, {3.5f, 0.0f, 0.0f}},       // 20
        {"RightShoulder", 13, {0, 0, 0}},           // 21
        {"RightArm", 21, {-3.3f, 1.2f, -0.3f}},     // 22
        {"RightForeArm", 22, {-5.0f, 0.0f, 0.0f}},  // 23
        {"RightHand", 23, {-3.5f, 0.0f, 0.0f}},     // 24
    };
}

// A Biovision "Collar" style skeleton in centimetres: here "LeftShoulder" is the upper arm.
std::vector<TestJoint> biovisionSkeleton() {
    return {
        {"Hips", -1, {0, 0, 0}},           {"Ab", 0, {0, 8, 0}},
        {"Chest", 1, {0, 22, 0}},          {"Neck", 2, {0, 22, 0}},
        {"Head", 3, {0, 11, 0}},           {"LeftCollar", 2, {0, 22, 0}},
        {"LeftShoulder", 5, {20, 0, 0}},   {"LeftElbow", 6, {26, 0, 0}},
        {"LeftWrist", 7, {23, 0, 0}},      {"RightCollar", 2, {0, 22, 0}},
        {"RightShoulder", 9, {-20, 0, 0}}, {"RightElbow", 10, {-26, 0, 0}},
        {"RightWrist", 11, {-23, 0, 0}},   {"LeftHip", 0, {12, 0, 0}},
        {"LeftKnee", 13, {0, -42, 0}},     {"LeftAnkle", 14, {0, -43, 0}},
        {"LeftToes", 15, {0, -6.5f, 15}},  {"RightHip", 0, {-12, 0, 0}},
        {"RightKnee", 17, {0, -42, 0}},    {"RightAnkle", 18, {0, -43, 0}},
        {"RightToes", 19, {0, -6.5f, 15}},
    };
}

// Per frame: root position, and Euler (Z, X, Y order as written) per joint name.
struct TestFrame {
    Vec3 root{0.0f};
    std::map<std::string, Vec3> zxy;  // degrees, in channel order Zrotation Xrotation Yrotation
};

// The skeleton and its motion turned about +Y by `yawDegrees` (0, 90 or 180), as if recorded
// facing another way: offsets and root positions are turned, and every local rotation R becomes
// Y R Y^-1. With R = Rz(a) Rx(b) Ry(c): 180 degrees gives Rz(-a) Rx(-b) Ry(c); 90 degrees turns
// the X axis into -Z and Z into X, giving Rx(a) Rz(-b) Ry(c) (written as channels X Z Y).
std::string writeBvh(std::vector<TestJoint> joints, const std::vector<TestFrame>& frames, int yawDegrees = 0) {
    EXPECT_TRUE(yawDegrees == 0 || yawDegrees == 90 || yawDegrees == 180);
    const Quat turn = glm::angleAxis(glm::radians(static_cast<float>(yawDegrees)), Vec3{0, 1, 0});
    for (TestJoint& j : joints) j.offset = turn * j.offset;
    const std::string order = yawDegrees == 90 ? "Xrotation Zrotation Yrotation" : "Zrotation Xrotation Yrotation";
    auto turned = [&](Vec3 zxy) {
        if (yawDegrees == 180) return Vec3{-zxy.x, -zxy.y, zxy.z};
        if (yawDegrees == 90) return Vec3{zxy.x, -zxy.y, zxy.z};
        return zxy;
    };
    std::vector<std::vector<size_t>> children(joints.size());
    for (size_t i = 1; i < joints.size(); ++i) children[static_cast<size_t>(joints[i].parent)].push_back(i);
    std::string text = "HIERARCHY\n";
    auto num = [](float v) { return std::to_string(v); };
    std::function<void(size_t, int)> write = [&](size_t j, int depth) {
        const std::string pad(static_cast<size_t>(depth) * 2, ' ');
        text += pad + (j == 0 ? "ROOT " : "JOINT ") + joints[j].name + "\n" + pad + "{\n";
        text += pad + "  OFFSET " + num(joints[j].offset.x) + " " + num(joints[j].offset.y) + " " +
                num(joints[j].offset.z) + "\n";
        text += pad + (j == 0 ? "  CHANNELS 6 Xposition Yposition Zposition " : "  CHANNELS 3 ") + order + "\n";
        for (const size_t c : children[j]) write(c, depth + 1);
        if (children[j].empty())
            text += pad + "  End Site\n" + pad + "  {\n" + pad + "    OFFSET 0 0.5 0\n" + pad + "  }\n";
        text += pad + "}\n";
    };
    write(0, 0);
    text += "MOTION\nFrames: " + std::to_string(frames.size()) + "\nFrame Time: 0.0333333\n";
    for (const TestFrame& f : frames) {
        const Vec3 root = turn * f.root;
        text += num(root.x) + " " + num(root.y) + " " + num(root.z);
        for (const TestJoint& j : joints) {
            const auto it = f.zxy.find(j.name);
            const Vec3 e = turned(it == f.zxy.end() ? Vec3{0.0f} : it->second);
            text += " " + num(e.x) + " " + num(e.y) + " " + num(e.z);
        }
        text += "\n";
    }
    return text;
}

// Frame 0: rest pose (all rotations zero) standing; frames 1-2: arms, legs, spine and head moved.
std::vector<TestFrame> cmuFrames() {
    std::vector<TestFrame> f(3);
    f[0].root = {0.0f, 16.5f, 0.0f};
    f[1].root = {1.0f, 16.0f, 2.0f};
    f[1].zxy = {{"Hips", {5, 10, 30}},       {"LeftArm", {-60, 10, 20}}, {"RightForeArm", {10, 0, -70}},
                {"LeftUpLeg", {0, -40, 0}},  {"LeftLeg", {0, 60, 0}},    {"Spine", {0, 15, 5}},
                {"Neck1", {0, 10, 20}},      {"Head", {5, -10, 30}},     {"LeftHand", {20, 30, 10}},
                {"RightHand", {-10, 5, 40}}, {"RightFoot", {0, 20, 10}}};
    f[2].root = {2.0f, 15.5f, 4.0f};
    f[2].zxy = {{"Hips", {-5, 20, 60}}, {"RightArm", {50, -20, 10}}, {"Spine1", {0, 20, 0}}, {"LeftFoot", {0, -20, 5}}};
    return f;
}

ik_eval::PreparedClip prepare(const std::string& text, const std::string& name = "test.bvh") {
    core::Result<avatars::BvhClip> clip = avatars::parseBvh(text, name);
    EXPECT_TRUE(clip.isOk()) << clip.message();
    core::Result<ik_eval::PreparedClip> prepared = ik_eval::prepareClip(std::move(clip.value()), name);
    EXPECT_TRUE(prepared.isOk()) << prepared.message();
    return std::move(prepared.value());
}

size_t joint(const core::PoseLayout& layout, const char* name) {
    const auto j = layout.findJoint(name);
    EXPECT_TRUE(j.has_value()) << name;
    return j.value_or(0);
}

void expectNear(const Vec3& a, const Vec3& b, float tol, const std::string& what) {
    EXPECT_LT(glm::length(a - b), tol) << what << ": (" << a.x << ", " << a.y << ", " << a.z << ") vs (" << b.x << ", "
                                       << b.y << ", " << b.z << ")";
}

void expectSameRotation(const Quat& a, const Quat& b, float tolRadians, const std::string& what) {
    EXPECT_LT(core::angleBetween(a, b), tolRadians) << what;
}

// The humanoid name -> the BVH name every test skeleton uses for it.
const std::map<std::string, std::string> kCmuExpected{
    {"Hips", "Hips"},
    {"Spine", "LowerBack"},
    {"Chest", "Spine"},
    {"UpperChest", "Spine1"},
    {"Neck", "Neck1"},  // CMU "Neck" sits on Spine1 (zero offset); Neck1 is the neck's base
    {"Head", "Head"},
    {"LeftShoulder", "LeftShoulder"},
    {"LeftUpperArm", "LeftArm"},
    {"LeftLowerArm", "LeftForeArm"},
    {"LeftHand", "LeftHand"},
    {"RightShoulder", "RightShoulder"},
    {"RightUpperArm", "RightArm"},
    {"RightLowerArm", "RightForeArm"},
    {"RightHand", "RightHand"},
    {"LeftUpperLeg", "LeftUpLeg"},
    {"LeftLowerLeg", "LeftLeg"},
    {"LeftFoot", "LeftFoot"},
    {"LeftToes", "LeftToeBase"},
    {"RightUpperLeg", "RightUpLeg"},
    {"RightLowerLeg", "RightLeg"},
    {"RightFoot", "RightFoot"},
    {"RightToes", "RightToeBase"},
};

void expectMapsAsCmu(const avatars::BvhClip& clip, const ik_eval::SkeletonMapping& mapping) {
    EXPECT_EQ(mapping.scheme, "cmu");
    EXPECT_TRUE(mapping.unmapped.empty());
    for (const std::string_view name : ik_eval::mappableJointNames()) {
        const int b = mapping.bvhJointOf(name);
        ASSERT_GE(b, 0) << name;
        EXPECT_EQ(clip.joints[static_cast<size_t>(b)].name, kCmuExpected.at(std::string(name))) << name;
    }
}

// ---------------------------------------------------------------------------------------------

TEST(BvhMapping, CmuNamesMapOntoTheHumanoid) {
    const auto clip = avatars::parseBvh(writeBvh(cmuSkeleton(), cmuFrames()), "cmu.bvh");
    ASSERT_TRUE(clip.isOk()) << clip.message();
    const auto mapping = ik_eval::mapSkeleton(clip.value());
    ASSERT_TRUE(mapping.isOk()) << mapping.message();
    expectMapsAsCmu(clip.value(), mapping.value());
}

TEST(BvhMapping, BiovisionShoulderIsTheUpperArm) {
    TestFrame rest;
    rest.root = {0, 92, 0};
    const auto clip = avatars::parseBvh(writeBvh(biovisionSkeleton(), {rest, rest}), "bio.bvh");
    ASSERT_TRUE(clip.isOk()) << clip.message();
    const auto mapping = ik_eval::mapSkeleton(clip.value());
    ASSERT_TRUE(mapping.isOk()) << mapping.message();
    const auto& m = mapping.value();
    EXPECT_EQ(m.scheme, "biovision");
    auto bvhName = [&](const char* humanoid) {
        const int b = m.bvhJointOf(humanoid);
        return b >= 0 ? clip.value().joints[static_cast<size_t>(b)].name : std::string("(none)");
    };
    EXPECT_EQ(bvhName("LeftShoulder"), "LeftCollar");
    EXPECT_EQ(bvhName("LeftUpperArm"), "LeftShoulder");
    EXPECT_EQ(bvhName("RightLowerArm"), "RightElbow");
    EXPECT_EQ(bvhName("RightHand"), "RightWrist");
    EXPECT_EQ(bvhName("Spine"), "Ab");
    EXPECT_EQ(bvhName("LeftUpperLeg"), "LeftHip");
    EXPECT_EQ(bvhName("LeftFoot"), "LeftAnkle");
    EXPECT_EQ(bvhName("UpperChest"), "(none)");

    // Centimetres are detected from the rest hip height, and the unmapped UpperChest is placed
    // between Chest and Neck so that the Neck still lands on the BVH's neck.
    const ik_eval::PreparedClip p = prepare(writeBvh(biovisionSkeleton(), {rest, rest}), "bio.bvh");
    EXPECT_FLOAT_EQ(p.units.metresPerUnit, 0.01f);
    core::Pose pose = core::Pose::rest(p.layout);
    std::vector<Transform> world(p.layout->jointCount());
    core::computeWorldTransforms(pose, world);
    const auto& L = *p.layout;
    expectNear(world[joint(L, "Neck")].position - world[joint(L, "Chest")].position, {0, 0.22f, 0}, 1e-5f,
               "Chest->Neck");
    expectNear(world[joint(L, "LeftShoulder")].position - world[joint(L, "Chest")].position, {0, 0.22f, 0}, 1e-5f,
               "Chest->LeftShoulder");
}

TEST(BvhMapping, UnmappableSkeletonIsReportedNotFatal) {
    std::vector<TestJoint> joints{{"Root", -1, {0, 0, 0}}, {"Torso", 0, {0, 10, 0}}, {"Skull", 1, {0, 10, 0}}};
    const auto clip = avatars::parseBvh(writeBvh(joints, {TestFrame{}}), "odd.bvh");
    ASSERT_TRUE(clip.isOk()) << clip.message();
    const auto prepared = ik_eval::prepareClip(clip.value(), "odd.bvh");
    ASSERT_FALSE(prepared.isOk());
    EXPECT_NE(prepared.message().find("odd.bvh"), std::string::npos) << prepared.message();
    EXPECT_NE(prepared.message().find("no Hips"), std::string::npos) << prepared.message();
    EXPECT_NE(prepared.message().find("no LeftHand"), std::string::npos) << prepared.message();
}

TEST(BvhMapping, BadFilesNameTheFile) {
    const auto missing = ik_eval::loadAndPrepare("/nonexistent/dir/walk.bvh");
    ASSERT_FALSE(missing.isOk());
    EXPECT_NE(missing.message().find("/nonexistent/dir/walk.bvh"), std::string::npos) << missing.message();

    const std::string path = (std::filesystem::temp_directory_path() / "posesynth_bad_mapping_test.bvh").string();
    {
        std::ofstream out(path);
        out << "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n";
    }
    const auto malformed = ik_eval::loadAndPrepare(path);
    std::filesystem::remove(path);
    ASSERT_FALSE(malformed.isOk());
    EXPECT_NE(malformed.message().find(path), std::string::npos) << malformed.message();
}

TEST(BvhMapping, CmuUnitsAreTheDocumentedScale) {
    const ik_eval::PreparedClip p = prepare(writeBvh(cmuSkeleton(), cmuFrames()));
    EXPECT_FLOAT_EQ(p.units.metresPerUnit, ik_eval::kCmuMetresPerUnit);
    EXPECT_NEAR(ik_eval::kCmuMetresPerUnit, 0.0254 / 0.45, 1e-6);
}

TEST(BvhMapping, CalibratedLayoutHasTheBvhBoneLengths) {
    const std::string text = writeBvh(cmuSkeleton(), cmuFrames());
    const ik_eval::PreparedClip p = prepare(text);
    const float k = ik_eval::kCmuMetresPerUnit;
    const core::PoseLayout& L = *p.layout;
    std::vector<Transform> world(L.jointCount());
    core::computeWorldTransforms(core::Pose::rest(p.layout), world);

    // Rest world positions from the BVH offsets, by hand.
    const std::vector<TestJoint> sk = cmuSkeleton();
    std::map<std::string, Vec3> bvhRest;
    for (const TestJoint& j : sk)
        bvhRest[j.name] = (j.parent >= 0 ? bvhRest[sk[static_cast<size_t>(j.parent)].name] : Vec3{0.0f}) + j.offset * k;

    // Every mapped bone (humanoid parent -> child, both mapped) has the BVH's length and direction.
    int checked = 0;
    for (const auto& [humanoid, bvh] : kCmuExpected) {
        const size_t j = joint(L, humanoid.c_str());
        const int32_t parent = L.parent(j);
        if (parent < 0) continue;
        const std::string& parentBvh = kCmuExpected.at(L.jointName(static_cast<size_t>(parent)));
        const Vec3 expected = bvhRest.at(bvh) - bvhRest.at(parentBvh);
        const Vec3 got = world[j].position - world[static_cast<size_t>(parent)].position;
        EXPECT_NEAR(glm::length(got), glm::length(expected), 1e-5f) << humanoid;
        expectNear(got, expected, 1e-5f, humanoid);
        ++checked;
    }
    EXPECT_EQ(checked, 21);
    // A few by number: upper leg 7 units, lower arm 3.5 units.
    EXPECT_NEAR(glm::length(L.restOffset(joint(L, "LeftLowerLeg"))), 7.0f * k, 1e-5f);
    EXPECT_NEAR(glm::length(L.restOffset(joint(L, "RightHand"))), 3.5f * k, 1e-5f);
    // Hips stand at their height above the lowest foot/toe joint (16 units) plus the sole.
    expectNear(L.restOffset(joint(L, "Hips")), {0.0f, 16.0f * k + p.soleHeight, 0.0f}, 1e-5f, "Hips above the anchor");
    // Joints without a counterpart keep the humanoid's defaults.
    const core::PoseLayout& H = *core::humanoidLayout();
    for (const char* name : {"Jaw", "LeftToesEnd", "RightIndexProximal", "LeftThumbTip"})
        expectNear(L.restOffset(joint(L, name)), H.restOffset(joint(H, name)), 1e-6f, name);
    // The bones the rotation error uses skip zero-length links (Hips->Spine, UpperChest->Shoulder).
    for (const auto& [a, b] : p.bones) EXPECT_GT(glm::length(world[b].position - world[a].position), 0.01f);
    EXPECT_EQ(p.evaluatedJoints.size(), 22u);
}

TEST(BvhMapping, RestAlignedRotationIsIdentityAtRest) {
    for (const int recordedYaw : {0, 180, 90}) {
        const ik_eval::PreparedClip p = prepare(writeBvh(cmuSkeleton(), cmuFrames(), recordedYaw));
        std::vector<Transform> bones(p.layout->jointCount());
        ik_eval::FrameScratch scratch;
        ik_eval::groundTruthBones(p, 0, scratch, bones);
        for (const uint32_t j : p.evaluatedJoints)
            expectSameRotation(bones[j].rotation, core::kIdentityQuat, 1e-5f,
                               p.layout->jointName(j) + " at yaw " + std::to_string(recordedYaw));
        // ... and at the rest pose the bone positions are the calibrated layout's rest positions
        // (standing on the anchor frame, up to the root's horizontal position in the clip).
        std::vector<Transform> world(p.layout->jointCount());
        core::computeWorldTransforms(core::Pose::rest(p.layout), world);
        const Vec3 hipsDelta = bones[0].position - world[0].position;
        for (const uint32_t j : p.evaluatedJoints)
            expectNear(bones[j].position - hipsDelta, world[j].position, 1e-4f,
                       p.layout->jointName(j) + " rest position");
        // A moved frame is not the identity (the test would pass with a broken clip otherwise).
        ik_eval::groundTruthBones(p, 1, scratch, bones);
        EXPECT_GT(core::angleBetween(bones[joint(*p.layout, "LeftUpperArm")].rotation, core::kIdentityQuat), 0.5f);
    }
}

TEST(BvhMapping, FacingDetectionTurnsTheSkeletonToPlusZ) {
    const ik_eval::PreparedClip forward = prepare(writeBvh(cmuSkeleton(), cmuFrames(), 0));
    const ik_eval::PreparedClip backward = prepare(writeBvh(cmuSkeleton(), cmuFrames(), 180));  // faces -Z
    const ik_eval::PreparedClip sideways = prepare(writeBvh(cmuSkeleton(), cmuFrames(), 90));   // faces +X
    EXPECT_EQ(forward.facing.yawDegrees, 0);
    EXPECT_EQ(backward.facing.yawDegrees, 180);
    EXPECT_EQ(sideways.facing.yawDegrees, 270);
    expectNear(backward.facing.restForward, {0, 0, -1}, 1e-5f, "detected -Z");

    for (const ik_eval::PreparedClip* p : {&backward, &sideways}) {
        const core::PoseLayout& L = *p->layout;
        // Left on +X, toes forward (+Z) in the calibrated layout...
        EXPECT_GT(L.restOffset(joint(L, "LeftUpperLeg")).x, 0.0f);
        EXPECT_GT(L.restOffset(joint(L, "LeftToes")).z, 0.0f);
        EXPECT_GT(L.restOffset(joint(L, "LeftUpperArm")).x, 0.0f);
        EXPECT_LT(L.restOffset(joint(L, "RightUpperArm")).x, 0.0f);
        // ... equal to the forward-recorded clip's layout, and so is every frame of the ground truth
        // (the yawed recording is the same motion turned about +Y).
        for (size_t j = 0; j < L.jointCount(); ++j)
            expectNear(L.restOffset(j), forward.layout->restOffset(j), 1e-4f, L.jointName(j));
        std::vector<Transform> a(L.jointCount()), b(L.jointCount());
        ik_eval::FrameScratch s;
        for (size_t f = 0; f < 3; ++f) {
            ik_eval::groundTruthBones(forward, f, s, a);
            ik_eval::groundTruthBones(*p, f, s, b);
            for (const uint32_t j : forward.evaluatedJoints) {
                expectNear(b[j].position, a[j].position, 1e-4f, L.jointName(j) + " frame " + std::to_string(f));
                expectSameRotation(b[j].rotation, a[j].rotation, 1e-4f, L.jointName(j) + " frame " + std::to_string(f));
            }
        }
    }
}

TEST(BvhMapping, DevicePosesAreBoneWorldTransformsTimesOffsets) {
    const std::string text = writeBvh(cmuSkeleton(), cmuFrames());
    const ik_eval::PreparedClip p = prepare(text);
    const ik::DeviceOffsets offsets;  // the solver's defaults
    const core::PoseLayout& L = *p.layout;

    // The expected bone world transforms straight from the BVH, independent of the mapping code:
    // position = BVH world position (metres) lifted by the ground shift, rotation = BVH world
    // rotation (the rest rotations are identity, and this clip needs no yaw).
    const auto clip = avatars::parseBvh(text, "again.bvh");
    ASSERT_TRUE(clip.isOk());
    avatars::BvhClip c = clip.value();
    c.unitsToMetres = ik_eval::kCmuMetresPerUnit;
    std::vector<Transform> bvhWorld(c.joints.size());
    auto bvhBone = [&](const char* name) {
        Transform t = bvhWorld[*c.findJoint(name)];
        t.position.y += p.groundShift;
        return t;
    };
    // The ground: lowest foot/toe joint over the clip at the sole height.
    float lowest = 1e9f;
    for (size_t f = 0; f < c.frameCount; ++f) {
        c.worldTransforms(f, bvhWorld);
        for (const char* n : {"LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"})
            lowest = std::min(lowest, bvhWorld[*c.findJoint(n)].position.y);
    }
    EXPECT_NEAR(p.groundShift, p.soleHeight - lowest, 1e-6f);

    std::vector<Transform> bones(L.jointCount());
    ik_eval::FrameScratch scratch;
    core::Rig rig;
    for (size_t f = 0; f < c.frameCount; ++f) {
        c.worldTransforms(f, bvhWorld);
        ik_eval::groundTruthBones(p, f, scratch, bones);
        for (const TrackingMode mode :
             {TrackingMode::ThreePoint, TrackingMode::FourPoint, TrackingMode::FourPointChest, TrackingMode::FivePoint,
              TrackingMode::SixPoint, TrackingMode::SevenPoint}) {
            const double t = static_cast<double>(f) * p.frameTime;
            ik_eval::fillRig(L, bones, offsets, mode, t, rig);
            EXPECT_DOUBLE_EQ(rig.sampleTime, t);
            struct Expect {
                core::BindPoint point;
                const char* bvhName;
                Transform offset;
                int tracker;  // 0 always, 1 waist, 2 chest, 3 feet
            };
            const Expect expects[] = {
                {core::BindPoint::Head, "Head", offsets.head, 0},
                {core::BindPoint::LeftHand, "LeftHand", offsets.leftHand, 0},
                {core::BindPoint::RightHand, "RightHand", offsets.rightHand, 0},
                {core::BindPoint::Waist, "Hips", offsets.waist, 1},
                {core::BindPoint::Chest, "Spine1", offsets.chest, 2},  // CMU Spine1 = UpperChest
                {core::BindPoint::LeftFoot, "LeftFoot", offsets.leftFoot, 3},
                {core::BindPoint::RightFoot, "RightFoot", offsets.rightFoot, 3},
            };
            for (const Expect& e : expects) {
                const std::string what = std::string(core::bindName(e.point)) + " frame " + std::to_string(f) + " " +
                                         std::string(ik_eval::modeName(mode));
                const bool worn = e.tracker == 0 || (e.tracker == 1 && mode.waist) || (e.tracker == 2 && mode.chest) ||
                                  (e.tracker == 3 && mode.feet);
                if (!worn) {
                    EXPECT_FALSE(rig[e.point].usable()) << what;
                    continue;
                }
                ASSERT_TRUE(rig[e.point].usable()) << what;
                const Transform expected = bvhBone(e.bvhName) * e.offset;
                expectNear(rig[e.point].pose.position, expected.position, 1e-5f, what);
                expectSameRotation(rig[e.point].pose.rotation, expected.rotation, 1e-4f, what);
            }
            for (const core::BindPoint other :
                 {core::BindPoint::LeftElbow, core::BindPoint::LeftKnee, core::BindPoint::RightShoulder})
                EXPECT_FALSE(rig[other].usable());
        }
    }
    // The HMD of the default offsets sits in front of the head (+Z) and looks forward (-Z view axis
    // along the body's +Z) at rest.
    ik_eval::groundTruthBones(p, 0, scratch, bones);
    ik_eval::fillRig(L, bones, offsets, TrackingMode::ThreePoint, 0.0, rig);
    const Transform& hmd = rig[core::BindPoint::Head].pose;
    EXPECT_GT(hmd.position.z, bones[joint(L, "Head")].position.z);
    expectNear(hmd.rotation * Vec3{0, 0, -1}, {0, 0, 1}, 1e-5f, "HMD view direction at rest");
}

TEST(BvhMapping, MetricsOfTruthAndOfAFiveCentimetreOffset) {
    const ik_eval::PreparedClip p = prepare(writeBvh(cmuSkeleton(), cmuFrames()));
    const ik::DeviceOffsets offsets;
    ik_eval::FrameScratch scratch;
    std::vector<Transform> bones(p.layout->jointCount());
    auto truthPredictor = [&](Vec3 shift) {
        return [&p, &scratch, &bones, shift](const core::Rig&, size_t frame, std::span<Vec3> out) {
            ik_eval::groundTruthBones(p, frame, scratch, bones);
            for (size_t j = 0; j < out.size(); ++j) out[j] = bones[j].position + shift;
        };
    };
    const ik_eval::Evaluation exact =
        ik_eval::evaluateWith(p, TrackingMode::SixPoint, offsets, truthPredictor({0, 0, 0}));
    EXPECT_EQ(exact.metrics.frames, 3u);
    EXPECT_NEAR(exact.metrics.mpjpeCm, 0.0, 1e-9);
    EXPECT_NEAR(exact.metrics.mpjreDeg, 0.0, 1e-6);
    EXPECT_NEAR(exact.metrics.jitterPredicted, exact.metrics.jitterGroundTruth, 1e-9);
    for (const double v : exact.metrics.perJointMeanCm) EXPECT_NEAR(v, 0.0, 1e-9);

    const Vec3 shift = glm::normalize(Vec3{1.0f, -2.0f, 0.5f}) * 0.05f;
    const ik_eval::Evaluation off = ik_eval::evaluateWith(p, TrackingMode::ThreePoint, offsets, truthPredictor(shift));
    EXPECT_NEAR(off.metrics.mpjpeCm, 5.0, 1e-4);
    EXPECT_NEAR(off.metrics.mpjreDeg, 0.0, 1e-3);  // a translation keeps every bone direction
    ASSERT_EQ(off.metrics.perFrameCm.size(), 3u * p.evaluatedJoints.size());
    for (const float v : off.metrics.perFrameCm) EXPECT_NEAR(v, 5.0f, 1e-3f);

    // Rotation error on hand-made positions: one bone of two turned by 90 degrees -> mean 45.
    const std::vector<Vec3> truth{{0, 0, 0}, {0, 1, 0}, {0, 2, 0}};
    const std::vector<Vec3> bent{{0, 0, 0}, {0, 1, 0}, {1, 1, 0}};
    const std::vector<uint32_t> joints{0, 1, 2};
    const std::vector<std::pair<uint32_t, uint32_t>> chain{{0, 1}, {1, 2}};
    const ik_eval::Metrics m = ik_eval::computeMetrics(bent, truth, 3, 1, joints, chain, 1.0 / 60.0);
    EXPECT_NEAR(m.mpjreDeg, 45.0, 1e-4);
    EXPECT_NEAR(m.mpjpeCm, 100.0 * std::sqrt(2.0) / 3.0, 1e-3);

    // Jitter: a joint moving with constant jerk j has |third difference| / dt^3 = j.
    const double dt = 0.01;
    std::vector<Vec3> path, still;
    for (int f = 0; f < 6; ++f) {
        const double t = f * dt;
        path.push_back({static_cast<float>(2.0 * t * t * t / 6.0), 0.0f, 0.0f});  // jerk 2 m/s^3
        still.push_back({0.0f, 0.0f, 0.0f});
    }
    const std::vector<uint32_t> one{0};
    const ik_eval::Metrics jm = ik_eval::computeMetrics(path, still, 1, 6, one, {}, dt);
    EXPECT_NEAR(jm.jitterPredicted, 2.0, 0.05);
    EXPECT_NEAR(jm.jitterGroundTruth, 0.0, 1e-12);
}

TEST(BvhMapping, NonFinitePredictionsAreCountedNotAveraged) {
    const std::vector<Vec3> truth{{0, 0, 0}, {0, 0, 0}};
    const std::vector<Vec3> predicted{{0.05f, 0, 0}, {std::nanf(""), 0, 0}};
    const std::vector<uint32_t> joints{0};
    const ik_eval::Metrics m = ik_eval::computeMetrics(predicted, truth, 1, 2, joints, {}, 0.01);
    EXPECT_EQ(m.nonFiniteFrames, 1u);
    EXPECT_NEAR(m.mpjpeCm, 5.0, 1e-4);
}

TEST(BvhMapping, PlotIsAnSvgWithAxesAndLegend) {
    const ik_eval::PreparedClip p = prepare(writeBvh(cmuSkeleton(), cmuFrames()), "a<b>.bvh");
    ik_eval::FrameScratch scratch;
    std::vector<Transform> bones(p.layout->jointCount());
    const auto ev =
        ik_eval::evaluateWith(p, TrackingMode::ThreePoint, {}, [&](const core::Rig&, size_t f, std::span<Vec3> out) {
            ik_eval::groundTruthBones(p, f, scratch, bones);
            for (size_t j = 0; j < out.size(); ++j)
                out[j] = bones[j].position + Vec3{0.01f * static_cast<float>(f), 0, 0};
        });
    const std::string svg = ik_eval::errorPlotSvg(p, ev);
    EXPECT_EQ(svg.rfind("<svg", 0), 0u);
    EXPECT_NE(svg.find("</svg>"), std::string::npos);
    EXPECT_NE(svg.find("time (s)"), std::string::npos);
    EXPECT_NE(svg.find("position error (cm)"), std::string::npos);
    EXPECT_NE(svg.find("a&lt;b&gt;.bvh"), std::string::npos);  // escaped title
    for (const char* group : {"Spine", "Head", "Left Arm", "Right Arm", "Left Leg", "Right Leg"})
        EXPECT_NE(svg.find(std::string(">") + group + "<"), std::string::npos) << group;
    EXPECT_EQ(svg.find("Left Finger"), std::string::npos);  // no mapped joints, no series
    EXPECT_NE(svg.find("<polyline"), std::string::npos);
}

TEST(BvhMapping, RealCmuClipMapsEveryJoint) {
    const std::string path = "/usr/share/assimp/models/BVH/01_01.bvh";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not installed (apt-get install assimp-testmodels)";
    const auto clip = avatars::loadBvhFile(path);
    ASSERT_TRUE(clip.isOk()) << clip.message();
    const auto mapping = ik_eval::mapSkeleton(clip.value());
    ASSERT_TRUE(mapping.isOk()) << mapping.message();
    expectMapsAsCmu(clip.value(), mapping.value());

    ik_eval::PrepareOptions options;
    options.maxFrames = 240;
    const auto prepared = ik_eval::prepareClip(clip.value(), path, options);
    ASSERT_TRUE(prepared.isOk()) << prepared.message();
    const ik_eval::PreparedClip& p = prepared.value();
    EXPECT_FLOAT_EQ(p.units.metresPerUnit, ik_eval::kCmuMetresPerUnit);
    EXPECT_EQ(p.facing.yawDegrees, 0);  // CMU: left hip on +X, toes toward +Z
    EXPECT_EQ(p.frameCount, 240u);
    EXPECT_EQ(p.evaluatedJoints.size(), 22u);
    // A plausible adult: hips 0.8-1.1 m, the head joint (skull base) 1.3-1.8 m above the floor at
    // rest (CMU subject 01's torso is short: 1.37 m).
    std::vector<Transform> world(p.layout->jointCount());
    core::computeWorldTransforms(core::Pose::rest(p.layout), world);
    EXPECT_GT(world[joint(*p.layout, "Hips")].position.y, 0.8f);
    EXPECT_LT(world[joint(*p.layout, "Hips")].position.y, 1.1f);
    EXPECT_GT(world[joint(*p.layout, "Head")].position.y, 1.3f);
    EXPECT_LT(world[joint(*p.layout, "Head")].position.y, 1.8f);
    // Standing on the floor: over the first frames the feet are near the ground, never below it.
    ik_eval::FrameScratch scratch;
    std::vector<Transform> bones(p.layout->jointCount());
    for (size_t f = 0; f < p.frameCount; f += 10) {
        ik_eval::groundTruthBones(p, f, scratch, bones);
        EXPECT_GE(bones[joint(*p.layout, "LeftToes")].position.y, p.soleHeight - 1e-4f);
        EXPECT_LT(bones[joint(*p.layout, "LeftToes")].position.y, 0.5f);
    }
}

}  // namespace
