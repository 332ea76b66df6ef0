// Procedural mannequins: every layout kind (humanoid, arm-only, tail, extra arms), one skin joint per
// layout joint, closed outward-facing geometry, flat normals that agree with the winding, vertices
// skinned to the bone they sit on, distinct group colours.

#include "posesynth/avatars/procedural.hpp"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace {

using posesynth::avatars::AvatarModel;
using posesynth::avatars::groupColor;
using posesynth::avatars::groupColorFor;
using posesynth::avatars::makeMannequin;
using posesynth::avatars::Primitive;
using posesynth::avatars::Vertex;
namespace core = posesynth::core;
using core::Vec3;

core::LayoutPtr tailedLayout() {
    core::RawLayout raw = core::humanoidRawLayout();
    raw.name = "tailed";
    raw.groups.push_back({"Tail",
                          {{"Tail1", "Hips", {0.0f, -0.05f, -0.12f}},
                           {"Tail2", "Tail1", {0.0f, -0.02f, -0.15f}},
                           {"Tail3", "Tail2", {0.0f, 0.0f, -0.15f}},
                           {"Tail4", "Tail3", {0.0f, 0.02f, -0.12f}}},
                          4});
    return core::PoseLayoutBuilder::buildOrError(raw).value();
}

// The humanoid with two more arms hanging from the upper chest, as groups of one layout.
core::LayoutPtr fourArmedLayout() {
    core::RawLayout raw = core::humanoidRawLayout();
    raw.name = "four_armed";
    raw.groups.push_back({"Extra Left Arm",
                          {{"ExtraLeftShoulder", "UpperChest", {0.06f, -0.04f, 0.05f}},
                           {"ExtraLeftUpperArm", "ExtraLeftShoulder", {0.1f, 0.0f, 0.0f}},
                           {"ExtraLeftLowerArm", "ExtraLeftUpperArm", {0.26f, 0.0f, 0.0f}},
                           {"ExtraLeftHand", "ExtraLeftLowerArm", {0.24f, 0.0f, 0.0f}}},
                          4});
    raw.groups.push_back({"Extra Right Arm",
                          {{"ExtraRightShoulder", "UpperChest", {-0.06f, -0.04f, 0.05f}},
                           {"ExtraRightUpperArm", "ExtraRightShoulder", {-0.1f, 0.0f, 0.0f}},
                           {"ExtraRightLowerArm", "ExtraRightUpperArm", {-0.26f, 0.0f, 0.0f}},
                           {"ExtraRightHand", "ExtraRightLowerArm", {-0.24f, 0.0f, 0.0f}}},
                          4});
    return core::PoseLayoutBuilder::buildOrError(raw).value();
}

std::vector<Vec3> restPositions(const core::PoseLayout& layout) {
    std::vector<Vec3> out(layout.jointCount());
    for (size_t j = 0; j < layout.jointCount(); ++j) {
        const int32_t p = layout.parent(j);
        out[j] = (p < 0 ? Vec3{0.0f} : out[static_cast<size_t>(p)]) + layout.restOffset(j);
    }
    return out;
}

float distanceToSegment(const Vec3& p, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const float len2 = glm::dot(ab, ab);
    const float t = len2 > 0.0f ? std::clamp(glm::dot(p - a, ab) / len2, 0.0f, 1.0f) : 0.0f;
    return glm::length(p - (a + t * ab));
}

size_t triangleCount(const AvatarModel& m) {
    size_t n = 0;
    for (const Primitive& p : m.primitives) n += p.indices.size() / 3;
    return n;
}

// Structural checks every mannequin must pass.
void checkMannequin(const AvatarModel& m, const core::PoseLayout& layout) {
    const size_t n = layout.jointCount();
    ASSERT_EQ(m.nodes.size(), n);
    ASSERT_EQ(m.skinJoints.size(), n);
    ASSERT_EQ(m.nodeOfJoint.size(), n);
    ASSERT_EQ(m.primitives.size(), layout.groupCount());
    ASSERT_EQ(m.materials.size(), layout.groupCount());
    const std::vector<Vec3> rest = restPositions(layout);
    for (size_t j = 0; j < n; ++j) {
        EXPECT_EQ(m.nodeOfJoint[j], static_cast<int32_t>(j));
        EXPECT_EQ(m.skinJoints[j].node, j);
        EXPECT_EQ(m.nodes[j].parent, layout.parent(j));
        EXPECT_EQ(m.nodes[j].name, layout.jointName(j));
        // inverse bind maps the joint's rest position to the origin
        const glm::vec4 o = m.skinJoints[j].inverseBind * glm::vec4(rest[j], 1.0f);
        EXPECT_NEAR(glm::length(glm::vec3(o)), 0.0f, 1e-5f) << layout.jointName(j);
    }
    for (size_t g = 0; g < m.primitives.size(); ++g) {
        const Primitive& p = m.primitives[g];
        EXPECT_EQ(p.material, g);
        ASSERT_FALSE(p.indices.empty()) << "group " << layout.groups()[g].label << " has no geometry";
        ASSERT_EQ(p.indices.size() % 3, 0u);
        double volume = 0.0;
        for (size_t t = 0; t < p.indices.size(); t += 3) {
            ASSERT_LT(p.indices[t], p.vertices.size());
            ASSERT_LT(p.indices[t + 1], p.vertices.size());
            ASSERT_LT(p.indices[t + 2], p.vertices.size());
            const Vertex& a = p.vertices[p.indices[t]];
            const Vertex& b = p.vertices[p.indices[t + 1]];
            const Vertex& c = p.vertices[p.indices[t + 2]];
            const Vec3 geometric = glm::cross(b.position - a.position, c.position - a.position);
            // CCW front face: the winding's normal agrees with the stored normals
            const Vec3 stored = a.normal + b.normal + c.normal;
            EXPECT_GT(glm::dot(geometric, stored), 0.0f) << "triangle " << t / 3 << " of group " << g;
            volume += glm::dot(a.position, glm::cross(b.position, c.position)) / 6.0;
            // all three vertices follow the same joint, rigidly
            EXPECT_EQ(a.joints.x, b.joints.x);
            EXPECT_EQ(a.joints.x, c.joints.x);
        }
        // closed, outward-facing pieces enclose a positive volume (inward-facing ones: negative)
        EXPECT_GT(volume, 0.0) << "group " << layout.groups()[g].label;
        for (const Vertex& v : p.vertices) {
            EXPECT_NEAR(glm::length(v.normal), 1.0f, 1e-4f);
            EXPECT_EQ(v.weights, glm::vec4(1, 0, 0, 0));
            ASSERT_LT(v.joints.x, n);
            // the joint a vertex follows is in the primitive's group
            EXPECT_EQ(layout.groupOf(v.joints.x), g);
            // and the vertex lies on that joint's geometry: near a bone to a child or the joint itself
            const size_t j = v.joints.x;
            float best = glm::length(v.position - rest[j]);
            for (size_t c = 0; c < n; ++c)
                if (layout.parent(c) == static_cast<int32_t>(j))
                    best = std::min(best, distanceToSegment(v.position, rest[j], rest[c]));
            EXPECT_LT(best, 0.25f) << "vertex of " << layout.jointName(j) << " far from its bone";
            EXPECT_TRUE(glm::all(glm::greaterThanEqual(v.position, m.boundsMin - 1e-6f)));
            EXPECT_TRUE(glm::all(glm::lessThanEqual(v.position, m.boundsMax + 1e-6f)));
        }
    }
}

TEST(Mannequin, HumanoidStandsOnTheGroundWithAReasonableTriangleCount) {
    const core::LayoutPtr layout = core::humanoidLayout();
    const AvatarModel m = makeMannequin(layout);
    checkMannequin(m, *layout);
    const size_t tris = triangleCount(m);
    EXPECT_GE(tris, 800u);
    EXPECT_LE(tris, 3000u);
    // feet near the floor, head top around 1.7 m, arms span ~1.8 m along X
    EXPECT_NEAR(m.boundsMin.y, 0.0f, 0.05f);
    EXPECT_GT(m.boundsMax.y, 1.6f);
    EXPECT_LT(m.boundsMax.y, 1.85f);
    EXPECT_GT(m.boundsMax.x, 0.85f);
    EXPECT_LT(m.boundsMin.x, -0.85f);
    EXPECT_EQ(m.name, "mannequin:humanoid");
}

TEST(Mannequin, ArmOnlyLayoutsKeepTheHumanoidArmColours) {
    const AvatarModel human = makeMannequin(core::humanoidLayout());
    for (const core::LayoutPtr& layout : {core::leftArmLayout(), core::rightArmLayout()}) {
        const AvatarModel arm = makeMannequin(layout);
        checkMannequin(arm, *layout);
        for (size_t g = 0; g < layout->groupCount(); ++g) {
            const size_t hg = *core::humanoidLayout()->findGroup(layout->groups()[g].label);
            EXPECT_EQ(arm.materials[g].baseColor, human.materials[hg].baseColor) << layout->groups()[g].label;
        }
        // the arm hangs from its anchor at the shoulder: the geometry starts near the origin
        EXPECT_LT(glm::length(glm::vec3(arm.boundsMin.y, arm.boundsMax.y, 0)), 0.2f);
    }
}

TEST(Mannequin, CustomLayoutsTailAndExtraArms) {
    for (const core::LayoutPtr& layout : {tailedLayout(), fourArmedLayout()}) {
        const AvatarModel m = makeMannequin(layout);
        checkMannequin(m, *layout);
        // the extra groups get colours of their own
        for (size_t g = 8; g < layout->groupCount(); ++g)
            for (size_t h = 0; h < g; ++h)
                EXPECT_NE(m.materials[g].baseColor, m.materials[h].baseColor) << g << " vs " << h;
    }
    const AvatarModel tailed = makeMannequin(tailedLayout());
    EXPECT_LT(tailed.boundsMin.z, -0.5f);  // the tail reaches back behind the body
}

TEST(Mannequin, GroupColoursAreSaturatedAndDistinct) {
    for (size_t i = 0; i < posesynth::avatars::kGroupColorCount; ++i) {
        const glm::vec4 c = groupColor(i);
        const float hi = std::max({c.r, c.g, c.b}), lo = std::min({c.r, c.g, c.b});
        EXPECT_GT(hi - lo, 0.5f) << "colour " << i << " is not saturated";
        for (size_t k = 0; k < i; ++k)
            EXPECT_GT(glm::length(glm::vec3(c) - glm::vec3(groupColor(k))), 0.3f) << i << " vs " << k;
    }
    const core::PoseLayout& h = *core::humanoidLayout();
    EXPECT_EQ(groupColorFor(h, *h.findGroup("Left Arm")), glm::vec4(1, 0, 0, 1));
    EXPECT_EQ(groupColorFor(*core::leftArmLayout(), 0), glm::vec4(1, 0, 0, 1));
}

TEST(Mannequin, ThicknessOptionScalesLimbs) {
    posesynth::avatars::MannequinOptions thick;
    thick.thickness = 2.0f;
    const AvatarModel a = makeMannequin(core::leftArmLayout());
    const AvatarModel b = makeMannequin(core::leftArmLayout(), thick);
    EXPECT_GT(b.boundsMax.y - b.boundsMin.y, 1.5f * (a.boundsMax.y - a.boundsMin.y));
}

}  // namespace
