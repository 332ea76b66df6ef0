#pragma once
// A Rig is one user's tracked points under vendor-neutral bind names (paper §3.3): the xr layer
// fills it from whichever OpenXR runtime is active, a recording or a motion-capture clip can fill
// it too, and PoseMappers (IK) turn it into a Pose. Plain data, no OpenXR types.

#include "posesynth/core/math.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace posesynth::core {

// Tracked points. Value 0 is invalid; names (bindName) are what experiment files use.
enum class BindPoint : uint8_t {
    Invalid = 0,
    Head,           // "HMD": the view (between the eyes); -Z forward, +Y up (OpenXR VIEW space)
    LeftHand,       // "Left Hand": controller grip pose
    RightHand,      // "Right Hand"
    LeftAim,        // "Left Aim": controller aim (pointing) pose
    RightAim,       // "Right Aim"
    Waist,          // "Waist": a pelvis tracker
    Chest,          // "Chest"
    LeftFoot,       // "Left Foot"
    RightFoot,      // "Right Foot"
    LeftKnee,       // "Left Knee"
    RightKnee,      // "Right Knee"
    LeftElbow,      // "Left Elbow"
    RightElbow,     // "Right Elbow"
    LeftShoulder,   // "Left Shoulder"
    RightShoulder,  // "Right Shoulder"
    Count
};
inline constexpr size_t kBindPointCount = static_cast<size_t>(BindPoint::Count);

std::string_view bindName(BindPoint point);
std::optional<BindPoint> bindFromName(std::string_view name);

struct TrackedPose {
    Transform pose;  // in the floor-level world frame, metres
    bool positionValid = false;
    bool orientationValid = false;
    bool tracked = false;  // valid and currently tracked (not inferred or held by the runtime)
    bool usable() const { return positionValid && orientationValid; }
};

struct ControllerInput {
    float trigger = 0.0f;  // [0, 1]
    float grip = 0.0f;     // [0, 1]
    float thumbstickX = 0.0f;
    float thumbstickY = 0.0f;
    bool primaryButton = false;
    bool secondaryButton = false;
};

// Articulated hand tracking (XR_EXT_hand_tracking): 26 joints per hand in the extension's order:
// palm, wrist, thumb metacarpal/proximal/distal/tip, then index, middle, ring and little each
// metacarpal/proximal/intermediate/distal/tip.
inline constexpr size_t kHandJointCount = 26;
struct HandJoints {
    bool valid = false;  // every joint's position is valid this frame
    std::array<Transform, kHandJointCount> joints{};
};

struct Rig {
    double sampleTime = 0.0;  // the time the poses are for (predicted display time)
    std::array<TrackedPose, kBindPointCount> points{};
    std::array<ControllerInput, 2> controllers{};  // 0 left, 1 right
    std::array<HandJoints, 2> hands{};             // 0 left, 1 right

    TrackedPose& operator[](BindPoint p) { return points[static_cast<size_t>(p)]; }
    const TrackedPose& operator[](BindPoint p) const { return points[static_cast<size_t>(p)]; }
    void set(BindPoint p, const Transform& pose) { (*this)[p] = TrackedPose{pose, true, true, true}; }
};

}  // namespace posesynth::core
