#pragma once
// A BVH motion-capture clip mapped onto the humanoid layout: the skeleton matched by joint names,
// a humanoid layout calibrated to the performer's proportions, and per-frame bone transforms in
// PoseSynth's rest-aligned convention. Used to replay a recorded performer through the IK (the
// devices a headset would have reported) and as ground truth for the IK accuracy benchmark.
//
// Conventions (printed by the tools that use them):
// - Mapping: the clip's skeleton is matched against known naming schemes (CMU/cgspeed,
//   Mixamo-like, Biovision/MotionBuilder "Collar" style), each a table of humanoid joint ->
//   candidate BVH names. A clip maps when the required joints (Hips, Head, arms from the upper
//   arm down, legs from the upper leg to the foot) are all present and every mapped joint's
//   mapped humanoid parent is one of its BVH ancestors.
//   CMU deviates from the name-for-name table in one place: the humanoid Neck is CMU "Neck1",
//   because CMU "Neck" has a zero offset from "Spine1" (it would make a zero-length
//   UpperChest->Neck bone and leave the bend point Neck1 unused).
// - Units: CMU clips use kCmuMetresPerUnit (2.54 cm / 0.45, the cgspeed conversion). Other clips:
//   the candidate unit (m, cm, mm, inch, CMU) that makes the rest hip height closest to 0.92 m.
// - Axes: BVH is taken as +Y up. The rest pose's facing (left hip -> right hip and the toe
//   direction) is snapped to one of four horizontal axes and the whole clip is yawed by a multiple
//   of 90 degrees so that the performer faces +Z with the left on +X (PoseSynth's convention).
// - Rest frame: CMU clips begin with a frame of the rest pose (whole-number angles) before the
//   motion. By default (PrepareOptions::skipFrames = -1) such a first frame is dropped before
//   anything else, for the floor and for playback alike: see startsWithRestFrame().
// - Ground: the clip is shifted vertically so that the lowest foot/toe joint over the whole clip
//   (after the skipped frames) sits at soleHeight; the layout's hips stand (rest hips height above the lowest rest
//   foot/toe joint + soleHeight) above the anchor.
// - Bones: a "bone world transform" is PoseSynth's rest-aligned frame: position = the BVH joint's
//   world position (metres, yawed, grounded); rotation = Y * R_world * inverse(R_rest_world) *
//   inverse(Y) (Y = the yaw), which is identity in the BVH rest pose (all channels zero).

#include "posesynth/avatars/bvh.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/result.hpp"

#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace posesynth::avatars {

// 2.54 cm / 0.45: the scale of the cgspeed CMU BVH conversion (its units are 0.45 inch).
inline constexpr float kCmuMetresPerUnit = 0.056444f;
inline constexpr float kDefaultSoleHeight = 0.02f;  // foot/toe joint centres above the floor

// A naming scheme of motion-capture / game rigs: humanoid layout joint -> candidate bone names
// (compared case-insensitively, after dropping any "prefix:" such as "mixamorig:"). Shared by the
// BVH mapping and the glTF name-based mapping (gltf.hpp).
struct HumanoidNamingScheme {
    std::string name;                  // "cmu", "mixamo", "biovision"
    std::vector<std::string> markers;  // names only this scheme uses (a tie-breaker)
    std::map<std::string, std::vector<std::string>, std::less<>> candidates;  // humanoid -> bone names
};
const std::vector<HumanoidNamingScheme>& humanoidNamingSchemes();

// The humanoid joints a clip can be compared on (humanoid layout names), in layout order.
std::span<const std::string_view> mappableJointNames();

struct SkeletonMapping {
    std::string scheme;  // "cmu", "mixamo", "biovision"
    // For every joint of core::humanoidLayout() (same indices as the calibrated layout): the index
    // of its BVH counterpart in BvhClip::joints, or -1.
    std::vector<int> bvhJoint;
    std::vector<std::string> unmapped;  // mappable humanoid joints without a counterpart (optional ones)

    int bvhJointOf(std::string_view humanoidName) const;
};

// Maps the clip's skeleton, or says which required joints no scheme could find.
core::Result<SkeletonMapping> mapSkeleton(const avatars::BvhClip& clip);

// Rest pose (every channel zero) world transforms of the clip's joints, translations in file units
// times clip.unitsToMetres.
std::vector<core::Transform> restWorldTransforms(const avatars::BvhClip& clip);

struct UnitsChoice {
    float metresPerUnit = 1.0f;
    std::string how;  // e.g. "CMU standard 0.056444 m/unit", "detected: cm (rest hip height 0.92 m)"
};
// overrideMetresPerUnit > 0 wins. Ignores clip.unitsToMetres.
UnitsChoice chooseUnits(const avatars::BvhClip& clip, const SkeletonMapping& mapping,
                        float overrideMetresPerUnit = 0.0f);

struct Facing {
    int yawDegrees = 0;                        // 0, 90, 180 or 270: applied about +Y
    core::Quat yaw{core::kIdentityQuat};       // rotation applied to the whole clip
    core::Vec3 restForward{0.0f, 0.0f, 1.0f};  // detected rest facing before the yaw (horizontal, unit)
};
// From the rest pose: forward = (left hip - right hip) x up, plus the feet's heel->toe direction.
Facing detectFacing(const avatars::BvhClip& clip, const SkeletonMapping& mapping);

// True when the clip's first frame is a rest-pose frame put before the motion (CMU's): every
// rotation channel of frame 1 is a whole number of degrees, some rotation channel of frame 2 is
// not, and some rotation channel jumps by more than kRestFrameJumpDegrees from frame 1 to frame 2
// and by more than ten times the largest jump from frame 2 to frame 3. Needs at least 3 frames.
inline constexpr float kRestFrameJumpDegrees = 20.0f;
bool startsWithRestFrame(const avatars::BvhClip& clip);

struct PrepareOptions {
    float metresPerUnit = 0.0f;  // 0: chooseUnits()
    float soleHeight = kDefaultSoleHeight;
    size_t maxFrames = 0;  // 0: every frame (counted after the skipped frames)
    // Frames dropped from the start before anything else: -1 = one when startsWithRestFrame(),
    // else none; 0 = none; N = the first N (an error when no frame would be left).
    int skipFrames = -1;
};

struct PreparedClip {
    std::string name;
    avatars::BvhClip clip;  // unitsToMetres set
    SkeletonMapping mapping;
    UnitsChoice units;
    Facing facing;
    float soleHeight = kDefaultSoleHeight;
    float groundShift = 0.0f;                   // metres added to every y after scaling and yawing
    size_t skippedFrames = 0;                   // dropped from the file's start (clip holds the rest)
    std::string skippedWhy;                     // "a rest-pose frame (detected)", "skip_frames = N"
    core::LayoutPtr layout;                     // humanoid calibrated to the clip's rest pose
    std::vector<core::Quat> restWorldRotation;  // per BVH joint (identity for BVH rest)
    size_t frameCount = 0;                      // evaluated frames (maxFrames applied)
    double frameTime = 0.0;
    // Layout joints with a BVH counterpart (the ones the metrics use).
    std::vector<uint32_t> evaluatedJoints;
    // Bones (parent, child) for the rotation error: child evaluated, parent its nearest evaluated
    // layout ancestor, rest length >= 1 cm.
    std::vector<std::pair<uint32_t, uint32_t>> bones;
};

core::Result<PreparedClip> prepareClip(avatars::BvhClip clip, std::string name, const PrepareOptions& options = {});
// loadBvhFile + prepareClip; errors name the file.
core::Result<PreparedClip> loadAndPrepare(const std::string& path, const PrepareOptions& options = {});

// Reusable per-frame buffers (no allocation per frame once sized).
struct FrameScratch {
    std::vector<core::Transform> bvhWorld;
};

// Rest-aligned world transform ("bone world transform") of every layout joint at `frame`; joints
// without a BVH counterpart ride rigidly on their parent (its rotation, at their rest offset). out.size() == layout joint count.
void groundTruthBones(const PreparedClip& prepared, size_t frame, FrameScratch& scratch,
                      std::span<core::Transform> out);

}  // namespace posesynth::avatars
