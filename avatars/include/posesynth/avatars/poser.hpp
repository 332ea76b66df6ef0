#pragma once
// Poses an AvatarModel with a core::Pose: node world matrices and the skinning palette the
// renderer uploads. Retargeting (docs/avatars.md "Retargeting"): a mapped node's world rotation is
// the Pose joint's world rotation (rest-aligned, so it is the joint's world delta from the rest
// pose, anchor included) times the node's own rest world rotation; bone lengths stay the avatar's;
// the root moves by the pelvis offset scaled by avatar hip height / layout hip height.

#include "posesynth/avatars/model.hpp"
#include "posesynth/core/pose.hpp"

#include <glm/mat4x4.hpp>

#include <span>
#include <string>
#include <vector>

namespace posesynth::avatars {

struct PoserOptions {
    // Rest-pose alignment: when the avatar's rest pose differs from the layout's (an A-pose model
    // under the humanoid's T-pose), each mapped joint with exactly one mapped child bone gets a
    // constant correction C_j = the shortest rotation taking the avatar's rest bone direction onto
    // the layout's; joints with several or no mapped children inherit their mapped parent's C.
    // A node's world rotation is then D_j * C_j * R_rest. An identity Pose then shows the layout's
    // rest pose (e.g. a T-pose) rather than the avatar's bind pose; for an avatar whose rest bone
    // directions already match the layout's (the mannequin, T-pose models) C_j is ~identity.
    // false: C_j = identity, an identity Pose is exactly the bind pose.
    bool alignRestPose = true;
    // Only joints of these groups are aligned (elsewhere C_j = identity): limbs whose rest
    // direction is a convention (T- vs A-pose). Spines, necks and feet keep the avatar's own rest
    // shape, which is part of its look (a leaning neck, a foot's arch).
    std::vector<std::string> alignGroups{"Left Arm", "Right Arm", "Left Finger", "Right Finger"};
};

class AvatarPoser {
public:
    // Keeps a reference to `model`, which must outlive the poser and not change. All buffers are
    // allocated here; computeNodeWorld/computePalette allocate nothing.
    explicit AvatarPoser(const AvatarModel& model, const PoserOptions& options = {});

    size_t paletteSize() const { return model_->skinJoints.size(); }
    size_t nodeCount() const { return model_->nodes.size(); }

    // Poses the nodes: nodeWorld() then holds world-from-node matrices. A Pose whose joint count
    // differs from the model's layout is a programmer error (assert); in release builds the missing
    // joints count as identity and extra ones are ignored.
    void computeNodeWorld(const core::Pose& pose);
    std::span<const glm::mat4> nodeWorld() const { return nodeWorld_; }

    // computeNodeWorld(pose), then out[k] = nodeWorld[skinJoints[k].node] * skinJoints[k].inverseBind
    // (world-from-bind). out.size() must be >= paletteSize(); further entries are left alone.
    void computePalette(const core::Pose& pose, std::span<glm::mat4> out);

    // Rest (bind) world matrices of the nodes in model space, and the model's rest hip height /
    // the layout's (the pelvis-offset scale; 1 when either is not positive).
    std::span<const glm::mat4> restNodeModel() const { return restModel_; }
    float pelvisScale() const { return pelvisScale_; }
    // The rest correction C_j per layout joint (identity when unmapped or alignRestPose is off).
    std::span<const core::Quat> restCorrection() const { return correction_; }

private:
    const AvatarModel* model_;
    std::vector<glm::mat4> restModel_;   // model-from-node at rest
    std::vector<glm::mat4> restLocal_;   // parent-from-node at rest
    std::vector<int32_t> jointOfNode_;   // layout joint driving the node, or -1
    std::vector<uint8_t> mappedAncestor_;  // 1 when some ancestor node is mapped
    std::vector<core::Quat> jointWorldRot_;
    std::vector<core::Quat> correction_;
    std::vector<glm::mat4> nodeWorld_;
    float pelvisScale_ = 1.0f;
};

// Model-from-node rest matrices of every node (nodes are in parent-first order).
std::vector<glm::mat4> restModelMatrices(const AvatarModel& model);
// Parent-from-node rest matrix of one node (T * R * S).
glm::mat4 restLocalMatrix(const Node& node);
// Sets model.boundsMin/Max to the bounds of the mesh as the rest pose shows it: every vertex
// skinned with restModel(node) * inverseBind (equal to the raw positions when the inverse bind
// matrices are the inverses of the nodes' rest matrices; not for files whose vertices live in
// another bind space, e.g. centimetres under a 0.01 armature).
void updateRestBounds(AvatarModel& model);

}  // namespace posesynth::avatars
