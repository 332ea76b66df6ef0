#pragma once
// The Pose: the data every part of PoseSynth exchanges (paper §3.2; docs/pose.md).

#include "posesynth/core/math.hpp"
#include "posesynth/core/pose_layout.hpp"

#include <span>
#include <vector>

namespace posesynth::core {

struct Pose {
    LayoutPtr layout;
    // Where the avatar stands: its ground point and facing, in the world (floor-level) frame.
    Vec3 anchorPosition{0.0f};
    Quat anchorRotation{kIdentityQuat};
    // Displacement of the root joints from their rest position, in the anchor frame
    // (crouching lowers it). Zero at rest.
    Vec3 pelvisOffset{0.0f};
    // One local rotation per joint, relative to the joint's rest frame. All identity = rest pose.
    std::vector<Quat> joints;

    // The rest pose of a layout, standing at the origin.
    static Pose rest(LayoutPtr layout);
    Transform anchor() const { return {anchorPosition, anchorRotation}; }
    size_t jointCount() const { return joints.size(); }
};

// Copies anchor, pelvis offset and joint rotations (not the layout) between Poses of the same
// joint count. Allocates nothing: the per-frame way to copy a Pose.
void copyPoseValues(const Pose& from, Pose& to);

// Forward kinematics: world transform of every joint. out.size() must equal the joint count.
// Rest frames are aligned with the anchor frame, so an identity Pose places each joint at the
// sum of its rest offsets. Allocates nothing.
void computeWorldTransforms(const Pose& pose, std::span<Transform> out);

// What sanitizePose() changed.
struct SanitizeReport {
    uint32_t replaced = 0;    // non-finite or zero-length values replaced from the fallback
    uint32_t normalised = 0;  // rotations that were not unit
};

// Makes a Pose safe to pass on: a non-finite or degenerate value is replaced by the value in
// `fallback` (same layout), and non-unit rotations are normalised. A fallback value that is itself
// bad becomes identity/zero. Allocates nothing.
SanitizeReport sanitizePose(Pose& pose, const Pose& fallback);

}  // namespace posesynth::core
