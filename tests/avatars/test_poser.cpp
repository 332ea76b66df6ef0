// AvatarPoser: identity Pose = bind pose, the mannequin follows core forward kinematics, the anchor
// and pelvis place the body, skinned vertices follow their bones, retargeting onto avatars with
// other proportions / bone axes / an A-pose keeps every bone direction, unmapped joints compose,
// and computePalette allocates nothing.

#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"

#include "../support/allocation_counter.hpp"
#include "test_models.hpp"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

using posesynth::avatars::AvatarModel;
using posesynth::avatars::AvatarPoser;
using posesynth::avatars::makeMannequin;
using posesynth::avatars::PoserOptions;
namespace core = posesynth::core;
namespace test = posesynth::test;
using test::degreesBetween;
using test::expectSameBoneDirections;
using test::nodePos;
using test::randomPose;
using core::Quat;
using core::Vec3;

float maxAbsDiff(const glm::mat4& a, const glm::mat4& b) {
    float d = 0.0f;
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) d = std::max(d, std::abs(a[c][r] - b[c][r]));
    return d;
}

TEST(Poser, IdentityPoseIsTheBindPose) {
    const AvatarModel mannequin = makeMannequin(core::humanoidLayout());
    const AvatarModel variant = test::variantHumanoid();  // other proportions and bone axes, T-pose
    test::VariantOptions aPose;
    aPose.aPoseDegrees = 40.0f;
    const AvatarModel aModel = test::variantHumanoid(aPose);
    PoserOptions noAlign;
    noAlign.alignRestPose = false;
    const core::Pose rest = core::Pose::rest(core::humanoidLayout());
    struct Case {
        const AvatarModel* model;
        PoserOptions options;
    };
    for (const Case& c : {Case{&mannequin, {}}, Case{&variant, {}}, Case{&aModel, noAlign}}) {
        AvatarPoser poser(*c.model, c.options);
        std::vector<glm::mat4> palette(poser.paletteSize());
        poser.computePalette(rest, palette);
        for (size_t k = 0; k < palette.size(); ++k)
            EXPECT_LT(maxAbsDiff(palette[k], glm::mat4(1.0f)), 2e-5f) << c.model->name << " skin joint " << k;
    }
}

TEST(Poser, AnchorMovesTheWholeBodyRigidly) {
    const AvatarModel m = makeMannequin(core::humanoidLayout());
    AvatarPoser poser(m);
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    pose.anchorPosition = {1.0f, 0.0f, 2.0f};
    pose.anchorRotation = core::quatFromEulerDegrees({0.0f, 90.0f, 0.0f});
    std::vector<glm::mat4> palette(poser.paletteSize());
    poser.computePalette(pose, palette);
    glm::mat4 anchor = glm::mat4_cast(pose.anchorRotation);
    anchor[3] = glm::vec4(pose.anchorPosition, 1.0f);
    for (const glm::mat4& k : palette) EXPECT_LT(maxAbsDiff(k, anchor), 1e-5f);
}

TEST(Poser, MannequinFollowsCoreForwardKinematics) {
    const core::LayoutPtr layout = core::humanoidLayout();
    const AvatarModel m = makeMannequin(layout);
    AvatarPoser poser(m);
    core::Pose pose = randomPose(layout, 3, 60.0f);
    pose.pelvisOffset = {0.05f, -0.2f, 0.1f};
    std::vector<core::Transform> fk(layout->jointCount());
    core::computeWorldTransforms(pose, fk);
    std::vector<glm::mat4> palette(poser.paletteSize());
    poser.computePalette(pose, palette);
    for (size_t j = 0; j < layout->jointCount(); ++j) {
        EXPECT_LT(glm::length(nodePos(poser, static_cast<int32_t>(j)) - fk[j].position), 1e-5f) << layout->jointName(j);
        const glm::mat4 expectRot = glm::mat4_cast(fk[j].rotation);
        EXPECT_LT(maxAbsDiff(glm::mat4(glm::mat3(poser.nodeWorld()[j])), expectRot), 1e-5f) << layout->jointName(j);
    }
    // a skinned vertex rides on its bone: world = W_j * (p - rest_j)
    for (const auto& prim : m.primitives)
        for (size_t i = 0; i < prim.vertices.size(); i += 7) {
            const auto& v = prim.vertices[i];
            const size_t j = v.joints.x;
            const Vec3 skinned = Vec3(palette[j] * glm::vec4(v.position, 1.0f));
            const Vec3 restJoint = Vec3(glm::inverse(m.skinJoints[j].inverseBind)[3]);
            const Vec3 expected = core::transformPoint(fk[j], v.position - restJoint);
            EXPECT_LT(glm::length(skinned - expected), 1e-5f);
        }
}

TEST(Poser, RetargetingKeepsBoneDirectionsAcrossProportionsAxesAndAPose) {
    const core::LayoutPtr layout = core::humanoidLayout();
    const AvatarModel mannequin = makeMannequin(layout);
    const AvatarModel variant = test::variantHumanoid();
    test::VariantOptions ao;
    ao.aPoseDegrees = 40.0f;
    ao.seed = 11;
    const AvatarModel aModel = test::variantHumanoid(ao);
    AvatarPoser pm(mannequin), pv(variant), pa(aModel);
    for (unsigned seed = 1; seed <= 5; ++seed) {
        const core::Pose pose = randomPose(layout, seed, 50.0f);
        pm.computeNodeWorld(pose);
        pv.computeNodeWorld(pose);
        pa.computeNodeWorld(pose);
        expectSameBoneDirections(pm, mannequin, pv, variant, 1.0f);
        expectSameBoneDirections(pm, mannequin, pa, aModel, 1.0f);
    }
    // without rest alignment the A-pose arms stay 40 degrees lower than the mannequin's
    PoserOptions noAlign;
    noAlign.alignRestPose = false;
    AvatarPoser raw(aModel, noAlign);
    const core::Pose rest = core::Pose::rest(layout);
    pm.computeNodeWorld(rest);
    raw.computeNodeWorld(rest);
    const size_t up = *layout->findJoint("LeftUpperArm"), low = *layout->findJoint("LeftLowerArm");
    EXPECT_NEAR(degreesBetween(nodePos(pm, static_cast<int32_t>(low)) - nodePos(pm, static_cast<int32_t>(up)),
                               nodePos(raw, aModel.nodeOfJoint[low]) - nodePos(raw, aModel.nodeOfJoint[up])),
                40.0f, 0.5f);
}

TEST(Poser, PelvisOffsetScalesWithHipHeight) {
    const core::LayoutPtr layout = core::humanoidLayout();
    test::VariantOptions o;
    o.legScale = 1.2f;
    const AvatarModel tall = test::variantHumanoid(o);
    AvatarPoser poser(tall);
    EXPECT_NEAR(poser.pelvisScale(), 1.2f, 1e-4f);
    core::Pose pose = core::Pose::rest(layout);
    pose.pelvisOffset = {0.0f, -0.2f, 0.1f};
    poser.computeNodeWorld(pose);
    const Vec3 hips = nodePos(poser, tall.nodeOfJoint[0]);
    EXPECT_LT(glm::length(hips - Vec3{0.0f, 0.95f * 1.2f - 0.24f, 0.12f}), 1e-4f);
    // the feet stay with the hips (no IK here): the whole body moved
    const Vec3 foot = nodePos(poser, tall.nodeOfJoint[*layout->findJoint("LeftFoot")]);
    EXPECT_NEAR(foot.y, 0.08f * 1.2f - 0.24f, 1e-4f);
}

TEST(Poser, UnmappedLayoutJointsComposeIntoTheNextMappedBone) {
    const core::LayoutPtr layout = core::humanoidLayout();
    const AvatarModel mannequin = makeMannequin(layout);
    AvatarModel noChest = test::variantHumanoid();
    const size_t chest = *layout->findJoint("Chest");
    test::removeNode(noChest, static_cast<uint32_t>(noChest.nodeOfJoint[chest]));
    ASSERT_EQ(noChest.nodeOfJoint[chest], -1);
    AvatarPoser pm(mannequin), pn(noChest);
    core::Pose pose = core::Pose::rest(layout);
    pose.joints[chest] = core::quatFromEulerDegrees({0.0f, 0.0f, 35.0f});
    pose.joints[*layout->findJoint("UpperChest")] = core::quatFromEulerDegrees({20.0f, 0.0f, 0.0f});
    pm.computeNodeWorld(pose);
    pn.computeNodeWorld(pose);
    // UpperChest -> Neck and the arms carry the Chest's rotation on the avatar without a chest
    const size_t neck = *layout->findJoint("Neck"), uc = *layout->findJoint("UpperChest");
    const size_t hand = *layout->findJoint("LeftHand"), lower = *layout->findJoint("LeftLowerArm");
    for (const auto& [p, c] : {std::pair{uc, neck}, std::pair{lower, hand}})
        EXPECT_LT(degreesBetween(nodePos(pm, static_cast<int32_t>(c)) - nodePos(pm, static_cast<int32_t>(p)),
                                 nodePos(pn, noChest.nodeOfJoint[c]) - nodePos(pn, noChest.nodeOfJoint[p])),
                  1.0f);
}

TEST(Poser, ArmOnlyMannequinHangsFromItsAnchor) {
    const AvatarModel arm = makeMannequin(core::leftArmLayout());
    AvatarPoser poser(arm);
    core::Pose pose = core::Pose::rest(core::leftArmLayout());
    pose.anchorPosition = {0.1f, 1.3f, 0.05f};
    pose.joints[1] = core::quatFromEulerDegrees({0.0f, 0.0f, -90.0f});  // LeftUpperArm straight down
    poser.computeNodeWorld(pose);
    const Vec3 elbow = nodePos(poser, 2);
    EXPECT_LT(glm::length(elbow - Vec3{0.1f + 0.13f, 1.3f - 0.28f, 0.05f}), 1e-5f);
}

TEST(Poser, ComputePaletteAllocatesNothing) {
    const AvatarModel m = test::variantHumanoid();
    AvatarPoser poser(m);
    const core::Pose pose = randomPose(core::humanoidLayout(), 9, 40.0f);
    std::vector<glm::mat4> palette(poser.paletteSize());
    poser.computePalette(pose, palette);
    posesynth::test::AllocationCounter counter;
    for (int i = 0; i < 10; ++i) poser.computePalette(pose, palette);
    EXPECT_EQ(counter.stop(), 0u);
}

}  // namespace
