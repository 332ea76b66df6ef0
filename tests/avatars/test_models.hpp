#pragma once
// Test avatars that differ from the mannequin the way real rigs do: other proportions, arbitrary
// bone axes (every node has its own rest rotation), A-pose arms, a missing bone.

#include "posesynth/avatars/model.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/core/pose_layout.hpp"

#include <glm/gtc/matrix_transform.hpp>

#include "posesynth/avatars/poser.hpp"
#include "posesynth/core/pose.hpp"

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

namespace posesynth::test {

struct VariantOptions {
    float armScale = 0.9f;
    float legScale = 1.1f;
    float spineScale = 1.2f;
    float aPoseDegrees = 0.0f;  // arms lowered from the T-pose by this much
    bool randomAxes = true;     // every node gets an arbitrary rest rotation
    unsigned seed = 7;
};

inline bool inGroup(const core::RawLayout& raw, size_t g, const char* word) {
    return raw.groups[g].label.find(word) != std::string::npos;
}

// A humanoid avatar (driven by core::humanoidLayout()) with other proportions and bone axes.
inline avatars::AvatarModel variantHumanoid(const VariantOptions& o = {}) {
    core::RawLayout raw = core::humanoidRawLayout();
    raw.name = "variant";
    for (size_t g = 0; g < raw.groups.size(); ++g)
        for (core::RawJoint& j : raw.groups[g].joints) {
            if (inGroup(raw, g, "Arm") || inGroup(raw, g, "Finger")) j.restOffset *= o.armScale;
            if (inGroup(raw, g, "Leg")) j.restOffset *= o.legScale;
            if (inGroup(raw, g, "Spine") || inGroup(raw, g, "Head")) j.restOffset *= o.spineScale;
            const bool left = raw.groups[g].label.find("Left") != std::string::npos;
            const bool armBelowShoulder =
                (inGroup(raw, g, "Arm") && j.name.find("Shoulder") == std::string::npos) || inGroup(raw, g, "Finger");
            if (armBelowShoulder && o.aPoseDegrees != 0.0f)
                j.restOffset = glm::angleAxis(glm::radians(left ? -o.aPoseDegrees : o.aPoseDegrees),
                                              core::Vec3{0, 0, 1}) *
                               j.restOffset;
        }
    // Legs longer: lift the hips so the feet stay on the floor.
    raw.groups[0].joints[0].restOffset = core::Vec3{0.0f, 0.95f * o.legScale, 0.0f};
    const core::LayoutPtr shaped = core::PoseLayoutBuilder::buildOrError(raw).value();
    avatars::AvatarModel m = avatars::makeMannequin(shaped);
    m.name = "variant";
    m.layout = core::humanoidLayout();
    if (!o.randomAxes) return m;

    // Re-express every node in an arbitrary frame: world rest positions stay, axes change.
    std::mt19937 rng(o.seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::vector<glm::vec3> pos(m.nodes.size());
    std::vector<core::Quat> rot(m.nodes.size());
    for (size_t n = 0; n < m.nodes.size(); ++n) {
        const int32_t p = m.nodes[n].parent;
        pos[n] = (p < 0 ? glm::vec3(0.0f) : pos[static_cast<size_t>(p)]) + m.nodes[n].restLocal.position;
        rot[n] = glm::normalize(core::Quat{u(rng), u(rng), u(rng), u(rng)});
    }
    for (size_t n = 0; n < m.nodes.size(); ++n) {
        const int32_t p = m.nodes[n].parent;
        const core::Transform parentWorld = p < 0 ? core::Transform{} : core::Transform{pos[static_cast<size_t>(p)], rot[static_cast<size_t>(p)]};
        m.nodes[n].restLocal = core::inverse(parentWorld) * core::Transform{pos[n], rot[n]};
        glm::mat4 world = glm::mat4_cast(rot[n]);
        world[3] = glm::vec4(pos[n], 1.0f);
        m.skinJoints[n].inverseBind = glm::inverse(world);
    }
    return m;
}

// Removes node `victim` (a node with a parent): its children hang from its parent, its vertices
// follow the parent's skin joint, layout joints mapped to it become unmapped.
inline void removeNode(avatars::AvatarModel& m, uint32_t victim) {
    const int32_t parent = m.nodes[victim].parent;
    const auto remap = [&](int32_t n) { return n > static_cast<int32_t>(victim) ? n - 1 : n; };
    // skin joint of the victim -> skin joint of its parent (mannequins: skin joint k = node k)
    uint32_t victimSkin = 0, parentSkin = 0;
    for (uint32_t k = 0; k < m.skinJoints.size(); ++k) {
        if (m.skinJoints[k].node == victim) victimSkin = k;
        if (static_cast<int32_t>(m.skinJoints[k].node) == parent) parentSkin = k;
    }
    for (avatars::Primitive& p : m.primitives)
        for (avatars::Vertex& v : p.vertices) {
            uint16_t& j = v.joints.x;
            if (j == victimSkin) j = static_cast<uint16_t>(parentSkin);
            if (j > victimSkin) --j;
        }
    m.skinJoints.erase(m.skinJoints.begin() + victimSkin);
    for (avatars::SkinJoint& s : m.skinJoints) s.node = static_cast<uint32_t>(remap(static_cast<int32_t>(s.node)));
    const core::Transform victimLocal = m.nodes[victim].restLocal;
    for (avatars::Node& n : m.nodes)
        if (n.parent == static_cast<int32_t>(victim)) {
            n.parent = parent;
            n.restLocal = victimLocal * n.restLocal;
        }
    m.nodes.erase(m.nodes.begin() + victim);
    for (avatars::Node& n : m.nodes) n.parent = remap(n.parent);
    for (int32_t& n : m.nodeOfJoint) n = n == static_cast<int32_t>(victim) ? -1 : remap(n);
}

inline core::Pose randomPose(const core::LayoutPtr& layout, unsigned seed, float maxDegrees) {
    core::Pose pose = core::Pose::rest(layout);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-maxDegrees, maxDegrees);
    for (core::Quat& q : pose.joints) q = core::quatFromEulerDegrees({u(rng), u(rng), u(rng)});
    pose.anchorPosition = {0.3f, 0.0f, -1.2f};
    pose.anchorRotation = core::quatFromEulerDegrees({0.0f, 130.0f, 0.0f});
    return pose;
}

inline core::Vec3 nodePos(const avatars::AvatarPoser& p, int32_t node) { return core::Vec3(p.nodeWorld()[static_cast<size_t>(node)][3]); }

inline float degreesBetween(const core::Vec3& a, const core::Vec3& b) {
    const float c = glm::dot(glm::normalize(a), glm::normalize(b));
    return glm::degrees(std::acos(std::clamp(c, -1.0f, 1.0f)));
}

// Every layout bone parent -> child whose two joints are mapped, in the avatar's posed world.
inline void expectSameBoneDirections(const avatars::AvatarPoser& a, const avatars::AvatarModel& ma, const avatars::AvatarPoser& b,
                              const avatars::AvatarModel& mb, float maxDegrees, int minBones = 40) {
    const core::PoseLayout& layout = *ma.layout;
    int compared = 0;
    for (size_t c = 0; c < layout.jointCount(); ++c) {
        const int32_t p = layout.parent(c);
        if (p < 0) continue;
        const int32_t a0 = ma.nodeOfJoint[static_cast<size_t>(p)], a1 = ma.nodeOfJoint[c];
        const int32_t b0 = mb.nodeOfJoint[static_cast<size_t>(p)], b1 = mb.nodeOfJoint[c];
        if (a0 < 0 || a1 < 0 || b0 < 0 || b1 < 0) continue;
        const core::Vec3 da = nodePos(a, a1) - nodePos(a, a0), db = nodePos(b, b1) - nodePos(b, b0);
        if (glm::length(da) < 0.01f || glm::length(db) < 0.01f) continue;
        EXPECT_LT(degreesBetween(da, db), maxDegrees) << layout.jointName(static_cast<size_t>(p)) << " -> " << layout.jointName(c);
        ++compared;
    }
    EXPECT_GT(compared, minBones);
}

}  // namespace posesynth::test
