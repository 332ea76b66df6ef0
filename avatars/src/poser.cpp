#include "posesynth/avatars/poser.hpp"

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <cassert>

namespace posesynth::avatars {

glm::mat4 restLocalMatrix(const Node& node) {
    glm::mat4 m = glm::mat4_cast(node.restLocal.rotation);
    m[0] *= node.restScale.x;
    m[1] *= node.restScale.y;
    m[2] *= node.restScale.z;
    m[3] = glm::vec4(node.restLocal.position, 1.0f);
    return m;
}

std::vector<glm::mat4> restModelMatrices(const AvatarModel& model) {
    std::vector<glm::mat4> out(model.nodes.size());
    for (size_t n = 0; n < model.nodes.size(); ++n) {
        const int32_t p = model.nodes[n].parent;
        assert(p < static_cast<int32_t>(n) && "nodes must be in parent-first order");
        const glm::mat4 local = restLocalMatrix(model.nodes[n]);
        out[n] = p < 0 ? local : out[static_cast<size_t>(p)] * local;
    }
    return out;
}

namespace {

// Shortest rotation taking direction a onto direction b (neither needs to be unit).
core::Quat rotationBetween(const glm::vec3& a, const glm::vec3& b) {
    const glm::vec3 u = glm::normalize(a), v = glm::normalize(b);
    const float d = glm::dot(u, v);
    if (d < -0.999999f) {
        glm::vec3 axis = glm::cross(glm::vec3{1, 0, 0}, u);
        if (glm::dot(axis, axis) < 1e-6f) axis = glm::cross(glm::vec3{0, 1, 0}, u);
        return glm::angleAxis(3.14159265358979f, glm::normalize(axis));
    }
    const glm::vec3 c = glm::cross(u, v);
    return glm::normalize(core::Quat{1.0f + d, c.x, c.y, c.z});
}

}  // namespace

void updateRestBounds(AvatarModel& model) {
    const std::vector<glm::mat4> rest = restModelMatrices(model);
    std::vector<glm::mat4> palette(model.skinJoints.size());
    for (size_t k = 0; k < palette.size(); ++k) {
        const SkinJoint& s = model.skinJoints[k];
        palette[k] = s.node < rest.size() ? rest[s.node] * s.inverseBind : glm::mat4(1.0f);
    }
    bool any = false;
    for (const Primitive& p : model.primitives)
        for (const Vertex& v : p.vertices) {
            glm::vec4 sum{0.0f};
            float total = 0.0f;
            for (int i = 0; i < 4; ++i)
                if (v.weights[i] > 0.0f && v.joints[i] < palette.size()) {
                    sum += v.weights[i] * (palette[v.joints[i]] * glm::vec4(v.position, 1.0f));
                    total += v.weights[i];
                }
            const glm::vec3 q = total > 0.0f ? glm::vec3(sum) / total : v.position;
            model.boundsMin = any ? glm::min(model.boundsMin, q) : q;
            model.boundsMax = any ? glm::max(model.boundsMax, q) : q;
            any = true;
        }
    if (!any) model.boundsMin = model.boundsMax = glm::vec3(0.0f);
}

AvatarPoser::AvatarPoser(const AvatarModel& model, const PoserOptions& options) : model_(&model) {
    const size_t nodes = model.nodes.size();
    restModel_ = restModelMatrices(model);
    restLocal_.resize(nodes);
    for (size_t n = 0; n < nodes; ++n) restLocal_[n] = restLocalMatrix(model.nodes[n]);
    nodeWorld_.assign(nodes, glm::mat4(1.0f));
    jointOfNode_.assign(nodes, -1);
    const size_t joints = model.layout ? model.layout->jointCount() : 0;
    jointWorldRot_.assign(joints, core::kIdentityQuat);
    for (size_t j = 0; j < std::min(joints, model.nodeOfJoint.size()); ++j) {
        const int32_t n = model.nodeOfJoint[j];
        if (n >= 0 && static_cast<size_t>(n) < nodes && jointOfNode_[static_cast<size_t>(n)] < 0)
            jointOfNode_[static_cast<size_t>(n)] = static_cast<int32_t>(j);
    }
    mappedAncestor_.assign(nodes, 0);
    for (size_t n = 0; n < nodes; ++n) {
        const int32_t p = model.nodes[n].parent;
        if (p >= 0)
            mappedAncestor_[n] = static_cast<uint8_t>(mappedAncestor_[static_cast<size_t>(p)] != 0 ||
                                                      jointOfNode_[static_cast<size_t>(p)] >= 0);
    }
    // Rest corrections, parents before children (layout order).
    correction_.assign(joints, core::kIdentityQuat);
    if (options.alignRestPose && joints > 0) {
        const core::PoseLayout& layout = *model.layout;
        const auto nodeOf = [&](size_t j) -> int32_t {
            if (j >= model.nodeOfJoint.size()) return -1;
            const int32_t n = model.nodeOfJoint[j];
            return n >= 0 && static_cast<size_t>(n) < nodes ? n : -1;
        };
        const auto mappedAncestor = [&](size_t j) -> int32_t {
            for (int32_t p = layout.parent(j); p != core::PoseLayout::kRoot; p = layout.parent(static_cast<size_t>(p)))
                if (nodeOf(static_cast<size_t>(p)) >= 0) return p;
            return -1;
        };
        std::vector<glm::vec3> layoutRest(joints);
        for (size_t j = 0; j < joints; ++j) {
            const int32_t p = layout.parent(j);
            layoutRest[j] = (p == core::PoseLayout::kRoot ? glm::vec3(0.0f) : layoutRest[static_cast<size_t>(p)]) +
                            layout.restOffset(j);
        }
        std::vector<int> childCount(joints, 0);
        std::vector<int32_t> onlyChild(joints, -1);
        for (size_t c = 0; c < joints; ++c) {
            const int32_t j = nodeOf(c) >= 0 ? mappedAncestor(c) : -1;
            if (j < 0) continue;
            const glm::vec3 a = glm::vec3(restModel_[static_cast<size_t>(nodeOf(c))][3]) -
                                glm::vec3(restModel_[static_cast<size_t>(nodeOf(static_cast<size_t>(j)))][3]);
            const glm::vec3 b = layoutRest[c] - layoutRest[static_cast<size_t>(j)];
            if (glm::length(a) < 1e-3f || glm::length(b) < 1e-3f) continue;
            ++childCount[static_cast<size_t>(j)];
            onlyChild[static_cast<size_t>(j)] = static_cast<int32_t>(c);
        }
        std::vector<uint8_t> aligned(joints, 0);
        for (size_t j = 0; j < joints; ++j) {
            const std::string& label = layout.groups()[layout.groupOf(j)].label;
            aligned[j] = std::find(options.alignGroups.begin(), options.alignGroups.end(), label) !=
                         options.alignGroups.end();
        }
        for (size_t j = 0; j < joints; ++j) {
            if (nodeOf(j) < 0 || !aligned[j]) continue;
            if (childCount[j] == 1) {
                const size_t c = static_cast<size_t>(onlyChild[j]);
                const glm::vec3 a = glm::vec3(restModel_[static_cast<size_t>(nodeOf(c))][3]) -
                                    glm::vec3(restModel_[static_cast<size_t>(nodeOf(j))][3]);
                correction_[j] = rotationBetween(a, layoutRest[c] - layoutRest[j]);
            } else {
                const int32_t p = mappedAncestor(j);
                correction_[j] = p >= 0 && aligned[static_cast<size_t>(p)] ? correction_[static_cast<size_t>(p)]
                                                                           : core::kIdentityQuat;
            }
        }
    }
    // Pelvis scale: the first mapped root joint's rest height, avatar over layout.
    for (size_t j = 0; j < joints; ++j) {
        if (model.layout->parent(j) != core::PoseLayout::kRoot || j >= model.nodeOfJoint.size()) continue;
        const int32_t n = model.nodeOfJoint[j];
        if (n < 0 || static_cast<size_t>(n) >= nodes) continue;
        const float avatarHeight = restModel_[static_cast<size_t>(n)][3].y;
        const float layoutHeight = model.layout->restOffset(j).y;
        if (avatarHeight > 1e-3f && layoutHeight > 1e-3f) pelvisScale_ = avatarHeight / layoutHeight;
        break;
    }
}

void AvatarPoser::computeNodeWorld(const core::Pose& pose) {
    const AvatarModel& model = *model_;
    assert((!model.layout || pose.joints.size() == jointWorldRot_.size()) && "Pose layout does not match the avatar's");
    const core::Quat anchorRot = pose.anchorRotation;
    // World rotation of every layout joint (rest-aligned frames: this is the world delta from rest).
    const size_t given = std::min(pose.joints.size(), jointWorldRot_.size());
    for (size_t j = 0; j < jointWorldRot_.size(); ++j) {
        const core::Quat local = j < given ? pose.joints[j] : core::kIdentityQuat;
        const int32_t p = model.layout->parent(j);
        jointWorldRot_[j] = (p == core::PoseLayout::kRoot ? anchorRot : jointWorldRot_[static_cast<size_t>(p)]) * local;
    }
    glm::mat4 anchor = glm::mat4_cast(anchorRot);
    anchor[3] = glm::vec4(pose.anchorPosition, 1.0f);

    for (size_t n = 0; n < model.nodes.size(); ++n) {
        const int32_t p = model.nodes[n].parent;
        const glm::mat4& parentWorld = p < 0 ? anchor : nodeWorld_[static_cast<size_t>(p)];
        const int32_t j = jointOfNode_[n];
        if (j < 0) {
            nodeWorld_[n] = parentWorld * restLocal_[n];
            continue;
        }
        const glm::vec3 restPos{restModel_[n][3]};
        glm::vec3 pos;
        if (mappedAncestor_[n] == 0)
            pos = pose.anchorPosition + anchorRot * (restPos + pose.pelvisOffset * pelvisScale_);
        else
            pos = glm::vec3(parentWorld * glm::vec4(model.nodes[n].restLocal.position, 1.0f));
        // world = T(pos) * R(delta) * T(-restPos) * restModel: rotates the rest node about its own
        // origin by the joint's world delta, then puts it at pos. Exact for any rest scale.
        glm::mat4 rot = glm::mat4_cast(jointWorldRot_[static_cast<size_t>(j)] * correction_[static_cast<size_t>(j)]);
        rot[3] = glm::vec4(pos - glm::mat3(rot) * restPos, 1.0f);
        nodeWorld_[n] = rot * restModel_[n];
    }
}

void AvatarPoser::computePalette(const core::Pose& pose, std::span<glm::mat4> out) {
    assert(out.size() >= paletteSize());
    computeNodeWorld(pose);
    const size_t count = std::min(out.size(), paletteSize());
    for (size_t k = 0; k < count; ++k) {
        const SkinJoint& sj = model_->skinJoints[k];
        out[k] = nodeWorld_[sj.node] * sj.inverseBind;
    }
}

}  // namespace posesynth::avatars
