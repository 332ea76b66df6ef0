#pragma once
// Which tracked points and inputs the xr layer binds, as plain data (the experiment loader fills
// it), and the per-frame input state beyond core::Rig (menu, button edges, the calibrate gesture).

#include "posesynth/core/rig.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace posesynth::xr {

// XR_HTCX_vive_tracker_interaction roles the layer binds ("/user/vive_tracker_htcx/role/<name>"):
// the tracker sites of core::kBodySites, numbered 0 .. kTrackerRoleCount-1 in table order (an index
// into core::kTrackerSites, not a list of its own).
enum class TrackerRole : uint8_t {};
inline constexpr size_t kTrackerRoleCount = core::kTrackerSiteCount;
std::string_view trackerRoleName(TrackerRole role);  // "waist", "left_foot", ... (the site's snake name)
std::optional<TrackerRole> trackerRoleFromName(std::string_view name);
std::optional<TrackerRole> trackerRoleOf(core::BindPoint point);  // nullopt unless a tracker site
core::BindPoint defaultBindPoint(TrackerRole role);  // waist -> Waist, left_foot -> LeftFoot, ...

// Interaction profiles the layer suggests bindings for.
enum class InteractionProfile : uint8_t {
    None = 0,         // nothing bound (yet) on that hand
    KhrSimple,        // /interaction_profiles/khr/simple_controller
    MicrosoftMotion,  // /interaction_profiles/microsoft/motion_controller
    OculusTouch,      // /interaction_profiles/oculus/touch_controller
    ValveIndex,       // /interaction_profiles/valve/index_controller
    HtcVive,          // /interaction_profiles/htc/vive_controller
    Other,            // a profile the runtime chose that we did not suggest
    Count
};
std::string_view interactionProfileName(InteractionProfile profile);  // the OpenXR path

// When the app's "calibrate" action fires (FrameInput::calibrate).
enum class CalibrateGesture : uint8_t {
    None = 0,
    BothPrimary,   // primary button (A/X, trackpad click, ...) held on both hands: fires when the second goes down
    MenuClick,     // menu button pressed on either hand
    BothTriggers,  // both triggers past triggerPressThreshold
};

// Defaults: every bind and input on; trackers map to the bind point of the same name; every
// profile suggested; calibrate = both primary buttons.
struct BindConfig {
    bool head = true;          // "HMD" from the VIEW reference space
    bool hands = true;         // "Left/Right Hand" (grip pose)
    bool aim = true;           // "Left/Right Aim" (aim pose)
    bool trackers = true;      // vive trackers (when XR_HTCX_vive_tracker_interaction is present)
    bool handJoints = true;    // 26 joints per hand (when XR_EXT_hand_tracking is present)
    bool controllerInputs = true;  // trigger, squeeze, thumbstick, buttons, menu
    // Where each tracker role goes in the rig; core::BindPoint::Invalid leaves that role unbound.
    std::array<core::BindPoint, kTrackerRoleCount> trackerBinds = core::kTrackerSites;
    // Suggested bindings per interaction profile (index = InteractionProfile value).
    std::array<bool, static_cast<size_t>(InteractionProfile::Count)> profiles{false, true, true, true, true, true, false};
    CalibrateGesture calibrate = CalibrateGesture::BothPrimary;
    float triggerPressThreshold = 0.75f;  // trigger/squeeze "pressed" edges (released again below 0.6 of it)
};

// What one frame's input adds to the rig's analogue values (core::Rig::controllers).
struct ButtonState {
    bool held = false;
    bool pressed = false;   // went down this frame
    bool released = false;  // went up this frame
};
struct HandButtons {
    ButtonState primary, secondary, menu, trigger, squeeze;
    InteractionProfile profile = InteractionProfile::None;
};
struct FrameInput {
    std::array<HandButtons, 2> hands{};  // 0 left, 1 right
    bool calibrate = false;              // the BindConfig::calibrate gesture fired this frame
    bool focused = false;                // inputs are live only while the session is FOCUSED
    bool interactionProfileChanged = false;
};

}  // namespace posesynth::xr
