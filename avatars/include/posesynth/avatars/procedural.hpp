#pragma once
// Procedural avatars: a mannequin generated from any Pose layout (the humanoid, the arm-only
// layouts, custom layouts such as a tail or extra arms). docs/avatars.md describes the geometry
// and the colour of every joint group.

#include "posesynth/avatars/model.hpp"
#include "posesynth/core/pose_layout.hpp"

#include <glm/vec4.hpp>

#include <cstddef>
#include <string_view>

namespace posesynth::avatars {

struct MannequinOptions {
    float thickness = 1.0f;     // multiplies every limb's cross-section
    float torsoWidth = 0.26f;   // left-right size of the bones of groups labelled "Spine" (m)
    float torsoDepth = 0.16f;   // front-back size of those bones (m)
    float headRadius = 0.11f;   // ellipsoid around a joint named "Head" (m)
    int headSegments = 12;      // longitude segments of the head ellipsoid (>= 4)
};

// A saturated colour per joint group index, in the humanoid's group order: Spine yellow, Head
// magenta, Left Arm red, Right Arm blue, Left Finger orange, Right Finger cyan, Left Leg green,
// Right Leg violet, then more colours for further groups (cycling after kGroupColorCount).
inline constexpr size_t kGroupColorCount = 14;
glm::vec4 groupColor(size_t groupIndex);

// The colour a mannequin gives group `group` of `layout`: a group whose label is one of the
// humanoid's gets that humanoid group's colour (so "Left Arm" is red on the arm-only layouts too);
// other groups take the colours after the humanoid's eight, in their order in the layout.
glm::vec4 groupColorFor(const core::PoseLayout& layout, size_t group);

// The humanoid group index whose label is `label`, or -1.
int humanoidGroupIndex(std::string_view label);

// A mannequin for any layout. One node and one skin joint per layout joint (nodeOfJoint[j] = j,
// skinJoints[j].node = j), rest = the layout's rest pose (node rest rotations identity, rest
// positions = rest offsets; model space = the anchor frame). One primitive and one material per
// joint group. Each bone (joint -> child with length >= 1 mm) is a tapered box skinned rigidly to
// the joint it hangs from; a joint named "Head" is an ellipsoid; leaf joints (no child) get a
// small cube. Flat normals, counter-clockwise front faces seen from outside.
AvatarModel makeMannequin(core::LayoutPtr layout, const MannequinOptions& options = {});

}  // namespace posesynth::avatars
