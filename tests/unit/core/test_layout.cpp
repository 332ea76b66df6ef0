// PoseLayout builder validation, the built-in layouts and forward kinematics.

#include "test_helpers.hpp"

#include "posesynth/core/pose.hpp"
#include "posesynth/core/pose_layout.hpp"

#include <gtest/gtest.h>

#include <array>
#include <limits>
#include <map>
#include <utility>
#include <vector>

using namespace posesynth::core;
using namespace posesynth::test;

namespace {

RawLayout smallRaw() {
    RawLayout raw{"small",
                  {{"Body", {{"Root", "", {0, 1, 0}}, {"Mid", "Root", {0, 0.5f, 0}}}, 2},
                   {"Arm", {{"Upper", "Mid", {0.2f, 0, 0}}, {"Lower", "Upper", {0.3f, 0, 0}}}, 2}}};
    return raw;
}

std::vector<LayoutError> errorsOf(const RawLayout& raw) {
    auto built = PoseLayoutBuilder::build(raw);
    if (std::holds_alternative<LayoutPtr>(built)) return {};
    return std::get<std::vector<LayoutError>>(built);
}

// The error at (group, joint) whose message contains `part`, if any.
const LayoutError* findError(const std::vector<LayoutError>& errors, int group, int joint, const std::string& part) {
    for (const LayoutError& e : errors)
        if (e.group == group && e.joint == joint && contains(e.message, part)) return &e;
    return nullptr;
}

std::string describe(const std::vector<LayoutError>& errors) {
    std::string s;
    for (const auto& e : errors)
        s += "[" + std::to_string(e.group) + "," + std::to_string(e.joint) + "] " + e.message + "\n";
    return s;
}

// Sum of rest offsets from the root to the joint, found through parent names (independent of FK).
Vec3 restPositionByNames(const PoseLayout& layout, const std::string& joint) {
    Vec3 sum{0.0f};
    std::optional<size_t> j = layout.findJoint(joint);
    while (j) {
        sum += layout.restOffset(*j);
        const int32_t parent = layout.parent(*j);
        if (parent == PoseLayout::kRoot) break;
        j = static_cast<size_t>(parent);
    }
    return sum;
}

size_t jointIndex(const PoseLayout& layout, const std::string& name) {
    const auto j = layout.findJoint(name);
    EXPECT_TRUE(j.has_value()) << name;
    return j.value_or(0);
}

}  // namespace

TEST(LayoutBuilder, BuildsValidRawData) {
    auto built = PoseLayoutBuilder::build(smallRaw());
    ASSERT_TRUE(std::holds_alternative<LayoutPtr>(built)) << describe(errorsOf(smallRaw()));
    const LayoutPtr layout = std::get<LayoutPtr>(built);
    EXPECT_EQ(layout->name(), "small");
    ASSERT_EQ(layout->groupCount(), 2u);
    ASSERT_EQ(layout->jointCount(), 4u);
    EXPECT_EQ(layout->groups()[1].label, "Arm");
    EXPECT_EQ(layout->groups()[1].first, 2u);
    EXPECT_EQ(layout->groups()[1].count, 2u);
    EXPECT_EQ(layout->parent(0), PoseLayout::kRoot);
    EXPECT_EQ(layout->parent(2), 1);
    EXPECT_EQ(layout->parent(3), 2);
    EXPECT_EQ(layout->groupOf(3), 1u);
    EXPECT_EQ(layout->findJoint("Lower"), std::optional<size_t>(3));
    EXPECT_EQ(layout->findGroup("Arm"), std::optional<size_t>(1));
    EXPECT_FALSE(layout->findGroup("Leg").has_value());
    EXPECT_TRUE(near(layout->restOffset(3), {0.3f, 0, 0}));
}

TEST(LayoutBuilder, RejectsDuplicateLabels) {
    RawLayout raw = smallRaw();
    raw.groups[1].label = "Body";
    const auto errors = errorsOf(raw);
    ASSERT_FALSE(errors.empty());
    EXPECT_NE(findError(errors, 1, -1, "Body"), nullptr) << describe(errors);
}

TEST(LayoutBuilder, RejectsDuplicateJointNames) {
    RawLayout raw = smallRaw();
    raw.groups[1].joints[1].name = "Root";
    raw.groups[1].joints[1].parent = "Upper";
    const auto errors = errorsOf(raw);
    ASSERT_FALSE(errors.empty());
    EXPECT_NE(findError(errors, 1, 1, "Root"), nullptr) << describe(errors);
}

TEST(LayoutBuilder, RejectsParentDeclaredAfterChild) {
    RawLayout raw = smallRaw();
    std::swap(raw.groups[1].joints[0], raw.groups[1].joints[1]);  // Lower (parent Upper) before Upper
    const auto errors = errorsOf(raw);
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_NE(findError(errors, 1, 0, "Upper"), nullptr) << describe(errors);
}

TEST(LayoutBuilder, RejectsUnknownParent) {
    RawLayout raw = smallRaw();
    raw.groups[1].joints[1].parent = "Nowhere";
    const auto errors = errorsOf(raw);
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_NE(findError(errors, 1, 1, "Nowhere"), nullptr) << describe(errors);
}

TEST(LayoutBuilder, RejectsDeclaredCountMismatch) {
    RawLayout raw = smallRaw();
    raw.groups[1].declaredCount = 3;
    const auto errors = errorsOf(raw);
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_NE(findError(errors, 1, -1, "3"), nullptr) << describe(errors);
    // No declared count (-1) is fine.
    raw.groups[1].declaredCount = -1;
    EXPECT_TRUE(errorsOf(raw).empty());
}

TEST(LayoutBuilder, RejectsEmptyGroup) {
    RawLayout raw = smallRaw();
    raw.groups.push_back({"Tail", {}, -1});
    const auto errors = errorsOf(raw);
    ASSERT_EQ(errors.size(), 1u) << describe(errors);
    EXPECT_NE(findError(errors, 2, -1, "Tail"), nullptr) << describe(errors);
}

TEST(LayoutBuilder, RejectsNonFiniteOffsets) {
    for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
        RawLayout raw = smallRaw();
        raw.groups[0].joints[1].restOffset.y = bad;
        const auto errors = errorsOf(raw);
        ASSERT_EQ(errors.size(), 1u) << describe(errors);
        EXPECT_NE(findError(errors, 0, 1, "Mid"), nullptr) << describe(errors);
    }
}

TEST(LayoutBuilder, RejectsMissingNameAndGroups) {
    EXPECT_FALSE(errorsOf(RawLayout{"", smallRaw().groups}).empty());
    EXPECT_FALSE(errorsOf(RawLayout{"nothing", {}}).empty());
}

TEST(LayoutBuilder, ReportsEveryProblemNotJustTheFirst) {
    RawLayout raw = smallRaw();
    raw.groups[0].declaredCount = 5;                                                // group 0
    raw.groups[1].joints[0].parent = "Ghost";                                       // group 1, joint 0
    raw.groups[1].joints[1].restOffset.x = std::numeric_limits<float>::infinity();  // group 1, joint 1
    const auto errors = errorsOf(raw);
    EXPECT_EQ(errors.size(), 3u) << describe(errors);
    EXPECT_NE(findError(errors, 0, -1, "5"), nullptr) << describe(errors);
    EXPECT_NE(findError(errors, 1, 0, "Ghost"), nullptr) << describe(errors);
    EXPECT_NE(findError(errors, 1, 1, "Lower"), nullptr) << describe(errors);

    const auto joined = PoseLayoutBuilder::buildOrError(raw);
    ASSERT_FALSE(joined.isOk());
    EXPECT_TRUE(contains(joined.message(), "Ghost"));
}

TEST(LayoutHumanoid, HasThePaperGroupsInOrder) {
    const PoseLayout& h = *humanoidLayout();
    EXPECT_EQ(h.name(), "humanoid");
    const std::vector<std::pair<std::string, uint32_t>> expected{
        {"Spine", 4},        {"Head", 3},          {"Left Arm", 4}, {"Right Arm", 4},
        {"Left Finger", 20}, {"Right Finger", 20}, {"Left Leg", 5}, {"Right Leg", 5}};
    ASSERT_EQ(h.groupCount(), expected.size());
    uint32_t first = 0;
    for (size_t g = 0; g < expected.size(); ++g) {
        EXPECT_EQ(h.groups()[g].label, expected[g].first);
        EXPECT_EQ(h.groups()[g].count, expected[g].second);
        EXPECT_EQ(h.groups()[g].first, first);
        for (uint32_t j = first; j < first + expected[g].second; ++j) EXPECT_EQ(h.groupOf(j), g);
        first += expected[g].second;
    }
    EXPECT_EQ(first, 65u);
    EXPECT_EQ(h.jointCount(), 65u);
    // Parents come before children, and exactly one joint hangs from the anchor (the hips).
    int roots = 0;
    for (size_t j = 0; j < h.jointCount(); ++j) {
        if (h.parent(j) == PoseLayout::kRoot) {
            ++roots;
        } else {
            EXPECT_LT(static_cast<size_t>(h.parent(j)), j);
        }
    }
    EXPECT_EQ(roots, 1);
    EXPECT_EQ(h.jointName(0), "Hips");
    EXPECT_EQ(builtinLayout("humanoid"), humanoidLayout());
    EXPECT_EQ(builtinLayout("no_such_layout"), nullptr);
}

TEST(LayoutHumanoid, IsLeftRightSymmetric) {
    const PoseLayout& h = *humanoidLayout();
    int pairs = 0;
    for (size_t j = 0; j < h.jointCount(); ++j) {
        const std::string& name = h.jointName(j);
        if (name.rfind("Left", 0) != 0) {
            if (name.rfind("Right", 0) != 0) {
                EXPECT_NEAR(h.restOffset(j).x, 0.0f, 1e-7f) << name;  // centre line
            }
            continue;
        }
        const std::string partnerName = "Right" + name.substr(4);
        const auto partner = h.findJoint(partnerName);
        ASSERT_TRUE(partner.has_value()) << partnerName;
        const Vec3 l = h.restOffset(j), r = h.restOffset(*partner);
        EXPECT_EQ(r.x, -l.x) << name;
        EXPECT_EQ(r.y, l.y) << name;
        EXPECT_EQ(r.z, l.z) << name;
        // Parents correspond too (a left joint's parent is the left partner, or a centre joint).
        const int32_t lp = h.parent(j), rp = h.parent(*partner);
        ASSERT_NE(lp, PoseLayout::kRoot);
        std::string expectedParent = h.jointName(static_cast<size_t>(lp));
        if (expectedParent.rfind("Left", 0) == 0) expectedParent = "Right" + expectedParent.substr(4);
        EXPECT_EQ(h.jointName(static_cast<size_t>(rp)), expectedParent);
        // Same position inside paired groups.
        const auto& lg = h.groups()[h.groupOf(j)];
        const auto& rg = h.groups()[h.groupOf(*partner)];
        EXPECT_EQ(j - lg.first, *partner - rg.first);
        ++pairs;
    }
    EXPECT_EQ(pairs, 4 + 20 + 5);
}

TEST(LayoutArmOnly, GroupsMatchTheHumanoidArm) {
    const PoseLayout& h = *humanoidLayout();
    for (const auto& [layout, side] :
         {std::pair{leftArmLayout(), std::string("Left")}, std::pair{rightArmLayout(), std::string("Right")}}) {
        ASSERT_EQ(layout->groupCount(), 2u);
        EXPECT_EQ(layout->jointCount(), 24u);
        const std::array<std::string, 2> labels{side + " Arm", side + " Finger"};
        for (size_t g = 0; g < 2; ++g) {
            EXPECT_EQ(layout->groups()[g].label, labels[g]);
            const auto hg = h.findGroup(labels[g]);
            ASSERT_TRUE(hg.has_value());
            EXPECT_EQ(layout->groups()[g].count, h.groups()[*hg].count);
            // Same joint names at the same group positions, so a humanoid arm pose applies directly.
            for (uint32_t k = 0; k < layout->groups()[g].count; ++k)
                EXPECT_EQ(layout->jointName(layout->groups()[g].first + k), h.jointName(h.groups()[*hg].first + k));
        }
    }
    EXPECT_EQ(leftArmLayout()->name(), "left_arm");
    EXPECT_EQ(rightArmLayout()->name(), "right_arm");
    EXPECT_EQ(builtinLayout("left_arm"), leftArmLayout());
    EXPECT_EQ(builtinLayout("right_arm"), rightArmLayout());
}

TEST(LayoutSameShape, ComparesLabelsAndCountsInOrder) {
    const LayoutPtr& h = humanoidLayout();
    EXPECT_TRUE(h->sameShape(*h));
    EXPECT_FALSE(h->sameShape(*leftArmLayout()));
    EXPECT_FALSE(leftArmLayout()->sameShape(*rightArmLayout()));
    EXPECT_TRUE(leftArmLayout()->sameShape(*leftArmLayout()));

    // A separately built humanoid (another object) has the same shape.
    const auto rebuilt = PoseLayoutBuilder::buildOrError(humanoidRawLayout());
    ASSERT_TRUE(rebuilt.isOk());
    EXPECT_NE(rebuilt.value().get(), h.get());
    EXPECT_TRUE(h->sameShape(*rebuilt.value()));

    // Different joint names and offsets but the same labels and counts: same shape.
    RawLayout renamed = humanoidRawLayout();
    renamed.name = "renamed";
    for (auto& g : renamed.groups)
        for (auto& j : g.joints) {
            j.name = "x" + j.name;
            if (!j.parent.empty()) j.parent = "x" + j.parent;
            j.restOffset *= 2.0f;
        }
    const auto r = PoseLayoutBuilder::buildOrError(renamed);
    ASSERT_TRUE(r.isOk()) << r.message();
    EXPECT_TRUE(h->sameShape(*r.value()));

    // One group with another count: not the same shape.
    RawLayout shorter = humanoidRawLayout();
    shorter.groups[1].joints.pop_back();
    shorter.groups[1].declaredCount = 2;
    const auto s = PoseLayoutBuilder::buildOrError(shorter);
    ASSERT_TRUE(s.isOk()) << s.message();
    EXPECT_FALSE(h->sameShape(*s.value()));

    // Same groups in another order, or another label: not the same shape.
    const RawLayout base = smallRaw();
    RawLayout reordered{"reordered",
                        {{"Arm", {{"U", "", {}}, {"L", "U", {}}}, 2}, {"Body", {{"R", "", {}}, {"M", "R", {}}}, 2}}};
    RawLayout relabelled{"relabelled", {base.groups[0], {"Arm2", base.groups[1].joints, 2}}};
    RawLayout other{"other", {base.groups[0], {"Arm", {{"U", "Mid", {}}, {"L", "U", {}}}, 2}}};
    const auto a = PoseLayoutBuilder::buildOrError(base);
    const auto b = PoseLayoutBuilder::buildOrError(reordered);
    const auto c = PoseLayoutBuilder::buildOrError(relabelled);
    const auto d = PoseLayoutBuilder::buildOrError(other);
    ASSERT_TRUE(a.isOk() && b.isOk() && c.isOk() && d.isOk());
    EXPECT_FALSE(a.value()->sameShape(*b.value()));
    EXPECT_FALSE(a.value()->sameShape(*c.value()));
    EXPECT_TRUE(a.value()->sameShape(*d.value()));
}

TEST(ForwardKinematics, RestPosePlacesJointsAtSumsOfRestOffsets) {
    const LayoutPtr& h = humanoidLayout();
    const Pose rest = Pose::rest(h);
    std::vector<Transform> world(h->jointCount());
    computeWorldTransforms(rest, world);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        EXPECT_TRUE(near(world[j].position, restPositionByNames(*h, h->jointName(j)))) << h->jointName(j);
        EXPECT_TRUE(sameRotation(world[j].rotation, kIdentityQuat));
    }
    // T-pose geometry: the left hand is on +X, the right hand its mirror image, above the hips.
    const Vec3 left = world[jointIndex(*h, "LeftHand")].position;
    const Vec3 right = world[jointIndex(*h, "RightHand")].position;
    EXPECT_GT(left.x, 0.3f);
    EXPECT_TRUE(near(right, {-left.x, left.y, left.z}));
    EXPECT_GT(left.y, world[jointIndex(*h, "Hips")].position.y);
}

TEST(ForwardKinematics, RotatingTheLeftUpperArmAboutZRaisesTheHand) {
    const LayoutPtr& h = humanoidLayout();
    Pose pose = Pose::rest(h);
    const size_t upper = jointIndex(*h, "LeftUpperArm");
    pose.joints[upper] = axisAngle({0, 0, 1}, deg(90.0f));
    std::vector<Transform> world(h->jointCount());
    computeWorldTransforms(pose, world);

    const Vec3 shoulderToUpper = restPositionByNames(*h, "LeftUpperArm");
    const float forearm = h->restOffset(jointIndex(*h, "LeftLowerArm")).x;
    const float hand = h->restOffset(jointIndex(*h, "LeftHand")).x;
    // The upper arm itself does not move; the arm below it now points up (+X turned to +Y).
    EXPECT_TRUE(near(world[upper].position, shoulderToUpper));
    EXPECT_TRUE(near(world[jointIndex(*h, "LeftLowerArm")].position, shoulderToUpper + Vec3{0, forearm, 0}));
    EXPECT_TRUE(near(world[jointIndex(*h, "LeftHand")].position, shoulderToUpper + Vec3{0, forearm + hand, 0}));
    EXPECT_TRUE(sameRotation(world[jointIndex(*h, "LeftHand")].rotation, axisAngle({0, 0, 1}, deg(90.0f))));
    // A finger tip, offset (a, b, c) from the hand in total, turns to (-b, a, c).
    const Vec3 tipRest = restPositionByNames(*h, "LeftIndexTip") - restPositionByNames(*h, "LeftHand");
    EXPECT_TRUE(near(world[jointIndex(*h, "LeftIndexTip")].position,
                     world[jointIndex(*h, "LeftHand")].position + Vec3{-tipRest.y, tipRest.x, tipRest.z}));
    // The right side is unaffected.
    EXPECT_TRUE(near(world[jointIndex(*h, "RightHand")].position, restPositionByNames(*h, "RightHand")));
}

TEST(ForwardKinematics, AppliesPelvisOffsetAndAnchor) {
    const LayoutPtr& h = humanoidLayout();
    Pose pose = Pose::rest(h);
    pose.pelvisOffset = {0.0f, -0.3f, 0.1f};
    std::vector<Transform> world(h->jointCount());
    computeWorldTransforms(pose, world);
    for (size_t j = 0; j < h->jointCount(); ++j)
        EXPECT_TRUE(near(world[j].position, restPositionByNames(*h, h->jointName(j)) + pose.pelvisOffset));

    // Anchor: 90 deg about Y maps (x, y, z) to (z, y, -x), then translate. The pelvis offset is in
    // the anchor frame, so it turns too.
    pose.anchorPosition = {2.0f, 0.0f, -1.0f};
    pose.anchorRotation = axisAngle({0, 1, 0}, deg(90.0f));
    computeWorldTransforms(pose, world);
    for (size_t j = 0; j < h->jointCount(); ++j) {
        const Vec3 local = restPositionByNames(*h, h->jointName(j)) + pose.pelvisOffset;
        EXPECT_TRUE(near(world[j].position, pose.anchorPosition + Vec3{local.z, local.y, -local.x})) << h->jointName(j);
        EXPECT_TRUE(sameRotation(world[j].rotation, pose.anchorRotation));
    }
}

TEST(ForwardKinematics, ChainsLocalRotations) {
    // Spine bent 90 deg about X at the hips: everything above the hips swings from +Y to +Z.
    const LayoutPtr& h = humanoidLayout();
    Pose pose = Pose::rest(h);
    pose.joints[jointIndex(*h, "Hips")] = axisAngle({1, 0, 0}, deg(90.0f));
    pose.joints[jointIndex(*h, "Chest")] = axisAngle({1, 0, 0}, deg(-90.0f));
    std::vector<Transform> world(h->jointCount());
    computeWorldTransforms(pose, world);
    const Vec3 hips = restPositionByNames(*h, "Hips");
    const float spine = h->restOffset(jointIndex(*h, "Spine")).y;
    const float chest = h->restOffset(jointIndex(*h, "Chest")).y;
    const float upper = h->restOffset(jointIndex(*h, "UpperChest")).y;
    EXPECT_TRUE(near(world[jointIndex(*h, "Spine")].position, hips + Vec3{0, 0, spine}));
    EXPECT_TRUE(near(world[jointIndex(*h, "Chest")].position, hips + Vec3{0, 0, spine + chest}));
    // The chest undoes the bend: the upper chest goes straight up from the chest again.
    EXPECT_TRUE(near(world[jointIndex(*h, "UpperChest")].position, hips + Vec3{0, upper, spine + chest}));
    EXPECT_TRUE(sameRotation(world[jointIndex(*h, "UpperChest")].rotation, kIdentityQuat));
}
