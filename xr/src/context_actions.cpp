// xr::Context, actions: the action set, the suggested bindings of every interaction profile, syncInput.
#include "context_impl.hpp"

#include <cstring>

namespace posesynth::xr {

namespace {

// The actions a controller binding can feed.
enum class HandAction : uint8_t { Grip, Aim, Trigger, Squeeze, Thumbstick, Primary, Secondary, Menu };

struct SuggestedBinding {
    InteractionProfile profile;
    HandAction action;
    const char* input;  // after /user/hand/<side>/
    int side;           // -1 both hands, 0 left, 1 right
};

// Every suggested controller binding, one row each: adding a controller profile (its enum value
// and path in binds.hpp / bindings.cpp) or an input is rows here, nothing else. Trackers bind by
// role (suggestBindings, XR_HTCX_vive_tracker_interaction).
constexpr SuggestedBinding kSuggestedBindings[] = {
    // khr/simple_controller
    {InteractionProfile::KhrSimple, HandAction::Grip, "input/grip/pose", -1},
    {InteractionProfile::KhrSimple, HandAction::Aim, "input/aim/pose", -1},
    {InteractionProfile::KhrSimple, HandAction::Trigger, "input/select/click", -1},
    {InteractionProfile::KhrSimple, HandAction::Menu, "input/menu/click", -1},
    // microsoft/motion_controller
    {InteractionProfile::MicrosoftMotion, HandAction::Grip, "input/grip/pose", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Aim, "input/aim/pose", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Trigger, "input/trigger/value", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Squeeze, "input/squeeze/click", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Thumbstick, "input/thumbstick", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Primary, "input/trackpad/click", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Secondary, "input/thumbstick/click", -1},
    {InteractionProfile::MicrosoftMotion, HandAction::Menu, "input/menu/click", -1},
    // oculus/touch_controller
    {InteractionProfile::OculusTouch, HandAction::Grip, "input/grip/pose", -1},
    {InteractionProfile::OculusTouch, HandAction::Aim, "input/aim/pose", -1},
    {InteractionProfile::OculusTouch, HandAction::Trigger, "input/trigger/value", -1},
    {InteractionProfile::OculusTouch, HandAction::Squeeze, "input/squeeze/value", -1},
    {InteractionProfile::OculusTouch, HandAction::Thumbstick, "input/thumbstick", -1},
    {InteractionProfile::OculusTouch, HandAction::Primary, "input/x/click", 0},
    {InteractionProfile::OculusTouch, HandAction::Secondary, "input/y/click", 0},
    {InteractionProfile::OculusTouch, HandAction::Primary, "input/a/click", 1},
    {InteractionProfile::OculusTouch, HandAction::Secondary, "input/b/click", 1},
    {InteractionProfile::OculusTouch, HandAction::Menu, "input/menu/click", 0},
    // valve/index_controller
    {InteractionProfile::ValveIndex, HandAction::Grip, "input/grip/pose", -1},
    {InteractionProfile::ValveIndex, HandAction::Aim, "input/aim/pose", -1},
    {InteractionProfile::ValveIndex, HandAction::Trigger, "input/trigger/value", -1},
    {InteractionProfile::ValveIndex, HandAction::Squeeze, "input/squeeze/value", -1},
    {InteractionProfile::ValveIndex, HandAction::Thumbstick, "input/thumbstick", -1},
    {InteractionProfile::ValveIndex, HandAction::Primary, "input/a/click", -1},
    {InteractionProfile::ValveIndex, HandAction::Secondary, "input/b/click", -1},
    // htc/vive_controller
    {InteractionProfile::HtcVive, HandAction::Grip, "input/grip/pose", -1},
    {InteractionProfile::HtcVive, HandAction::Aim, "input/aim/pose", -1},
    {InteractionProfile::HtcVive, HandAction::Trigger, "input/trigger/value", -1},
    {InteractionProfile::HtcVive, HandAction::Squeeze, "input/squeeze/click", -1},
    {InteractionProfile::HtcVive, HandAction::Thumbstick, "input/trackpad", -1},
    {InteractionProfile::HtcVive, HandAction::Primary, "input/trackpad/click", -1},
    {InteractionProfile::HtcVive, HandAction::Menu, "input/menu/click", -1},
};

void updateButton(ButtonState& b, bool held) {
    b.pressed = held && !b.held;
    b.released = !held && b.held;
    b.held = held;
}

// Hysteresis for analogue "pressed": down at threshold, up below 0.6 of it.
bool analogueHeld(bool wasHeld, float value, float threshold) {
    return wasHeld ? value >= threshold * 0.6f : value >= threshold;
}

}  // namespace

XrPath Context::Impl::path(const char* text) {
    XrPath p = XR_NULL_PATH;
    PS_XR(log, xrStringToPath(instance, text, &p));
    return p;
}

XrAction Context::Impl::createAction(const char* name, const char* localized, XrActionType type,
                                     uint32_t subactionCount, const XrPath* subactions) {
    XrActionCreateInfo ai{XR_TYPE_ACTION_CREATE_INFO};
    std::strncpy(ai.actionName, name, XR_MAX_ACTION_NAME_SIZE - 1);
    std::strncpy(ai.localizedActionName, localized, XR_MAX_LOCALIZED_ACTION_NAME_SIZE - 1);
    ai.actionType = type;
    ai.countSubactionPaths = subactionCount;
    ai.subactionPaths = subactions;
    XrAction a = XR_NULL_HANDLE;
    if (XR_FAILED(PS_XR(log, xrCreateAction(actionSet, &ai, &a)))) return XR_NULL_HANDLE;
    return a;
}

core::Status Context::Impl::createActions() {
    XrActionSetCreateInfo asi{XR_TYPE_ACTION_SET_CREATE_INFO};
    std::strncpy(asi.actionSetName, "posesynth", XR_MAX_ACTION_SET_NAME_SIZE - 1);
    std::strncpy(asi.localizedActionSetName, "PoseSynth", XR_MAX_LOCALIZED_ACTION_SET_NAME_SIZE - 1);
    if (XR_FAILED(PS_XR(log, xrCreateActionSet(instance, &asi, &actionSet))))
        return core::Status::error("cannot create the action set: " + describe(log.lastFailure));
    handPaths = {path("/user/hand/left"), path("/user/hand/right")};
    const BindConfig& bc = options.binds;
    if (bc.hands)
        gripAction = createAction("grip_pose", "Hand grip pose", XR_ACTION_TYPE_POSE_INPUT, 2, handPaths.data());
    if (bc.aim) aimAction = createAction("aim_pose", "Hand aim pose", XR_ACTION_TYPE_POSE_INPUT, 2, handPaths.data());
    if (bc.controllerInputs) {
        triggerAction = createAction("trigger", "Trigger", XR_ACTION_TYPE_FLOAT_INPUT, 2, handPaths.data());
        squeezeAction = createAction("squeeze", "Squeeze", XR_ACTION_TYPE_FLOAT_INPUT, 2, handPaths.data());
        thumbstickAction = createAction("thumbstick", "Thumbstick", XR_ACTION_TYPE_VECTOR2F_INPUT, 2, handPaths.data());
        primaryAction =
            createAction("primary_button", "Primary button", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
        secondaryAction =
            createAction("secondary_button", "Secondary button", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
        menuAction = createAction("menu", "Menu", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
    }
    roleBound.fill(false);
    std::vector<XrPath> roles;
    if (hasTrackers && bc.trackers) {
        for (size_t i = 0; i < kTrackerRoleCount; ++i) {
            if (bc.trackerBinds[i] == core::BindPoint::Invalid) continue;
            const std::string p =
                "/user/vive_tracker_htcx/role/" + std::string(trackerRoleName(static_cast<TrackerRole>(i)));
            rolePaths[i] = path(p.c_str());
            roleBound[i] = true;
            roles.push_back(rolePaths[i]);
        }
        if (!roles.empty())
            trackerAction = createAction("tracker_pose", "Tracker pose", XR_ACTION_TYPE_POSE_INPUT,
                                         static_cast<uint32_t>(roles.size()), roles.data());
    }
    suggestBindings();
    return core::Status::ok();
}

void Context::Impl::suggestBindings() {
    const BindConfig& bc = options.binds;
    auto actionFor = [this](HandAction a) {
        switch (a) {
            case HandAction::Grip:
                return gripAction;
            case HandAction::Aim:
                return aimAction;
            case HandAction::Trigger:
                return triggerAction;
            case HandAction::Squeeze:
                return squeezeAction;
            case HandAction::Thumbstick:
                return thumbstickAction;
            case HandAction::Primary:
                return primaryAction;
            case HandAction::Secondary:
                return secondaryAction;
            case HandAction::Menu:
                return menuAction;
        }
        return XrAction{XR_NULL_HANDLE};
    };
    for (size_t p = 1; p < static_cast<size_t>(InteractionProfile::Other); ++p) {
        const auto profile = static_cast<InteractionProfile>(p);
        if (!bc.profiles[p]) continue;
        std::vector<XrActionSuggestedBinding> out;
        for (const SuggestedBinding& b : kSuggestedBindings) {
            const XrAction action = actionFor(b.action);
            if (b.profile != profile || action == XR_NULL_HANDLE) continue;
            for (int side = 0; side < 2; ++side) {
                if (b.side >= 0 && b.side != side) continue;
                const std::string path_ = std::string(side == 0 ? "/user/hand/left/" : "/user/hand/right/") + b.input;
                out.push_back({action, path(path_.c_str())});
            }
        }
        if (out.empty()) continue;
        XrInteractionProfileSuggestedBinding sb{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
        const std::string profilePath(interactionProfileName(profile));
        sb.interactionProfile = path(profilePath.c_str());
        sb.countSuggestedBindings = static_cast<uint32_t>(out.size());
        sb.suggestedBindings = out.data();
        PS_XR(log, xrSuggestInteractionProfileBindings(instance, &sb));  // a profile the runtime lacks fails harmlessly
    }
    if (trackerAction != XR_NULL_HANDLE) {
        std::vector<XrActionSuggestedBinding> out;
        for (size_t i = 0; i < kTrackerRoleCount; ++i) {
            if (!roleBound[i]) continue;
            const std::string p = "/user/vive_tracker_htcx/role/" +
                                  std::string(trackerRoleName(static_cast<TrackerRole>(i))) + "/input/grip/pose";
            out.push_back({trackerAction, path(p.c_str())});
        }
        XrInteractionProfileSuggestedBinding sb{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
        sb.interactionProfile = path("/interaction_profiles/htc/vive_tracker_htcx");
        sb.countSuggestedBindings = static_cast<uint32_t>(out.size());
        sb.suggestedBindings = out.data();
        PS_XR(log, xrSuggestInteractionProfileBindings(instance, &sb));
    }
}

void Context::Impl::updateProfiles() {
    if (session == XR_NULL_HANDLE) return;
    for (int h = 0; h < 2; ++h) {
        XrInteractionProfileState ps{XR_TYPE_INTERACTION_PROFILE_STATE};
        if (XR_FAILED(PS_XR(log, xrGetCurrentInteractionProfile(session, handPaths[h], &ps)))) continue;
        if (ps.interactionProfile == XR_NULL_PATH) {
            profiles[h] = InteractionProfile::None;
            continue;
        }
        char text[XR_MAX_PATH_LENGTH];
        uint32_t len = 0;
        profiles[h] = InteractionProfile::Other;
        if (XR_FAILED(PS_XR(log, xrPathToString(instance, ps.interactionProfile, sizeof text, &len, text)))) continue;
        for (size_t p = 1; p < static_cast<size_t>(InteractionProfile::Other); ++p)
            if (interactionProfileName(static_cast<InteractionProfile>(p)) == text)
                profiles[h] = static_cast<InteractionProfile>(p);
    }
    profileChangedSinceSync = true;
}

float Context::Impl::floatState(XrAction a, XrPath sub) {
    if (a == XR_NULL_HANDLE) return 0.0f;
    XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
    gi.action = a;
    gi.subactionPath = sub;
    XrActionStateFloat s{XR_TYPE_ACTION_STATE_FLOAT};
    if (XR_FAILED(PS_XR(log, xrGetActionStateFloat(session, &gi, &s))) || s.isActive != XR_TRUE) return 0.0f;
    return s.currentState;
}

bool Context::Impl::boolState(XrAction a, XrPath sub) {
    if (a == XR_NULL_HANDLE) return false;
    XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
    gi.action = a;
    gi.subactionPath = sub;
    XrActionStateBoolean s{XR_TYPE_ACTION_STATE_BOOLEAN};
    if (XR_FAILED(PS_XR(log, xrGetActionStateBoolean(session, &gi, &s))) || s.isActive != XR_TRUE) return false;
    return s.currentState == XR_TRUE;
}

bool Context::Impl::syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input) {
    for (core::TrackedPose& p : rig.points) {
        p.positionValid = p.orientationValid = p.tracked = false;
    }
    for (core::HandJoints& h : rig.hands) h.valid = false;
    rig.sampleTime = t.predictedDisplayTimeSeconds;
    input.calibrate = false;
    input.interactionProfileChanged = profileChangedSinceSync;
    profileChangedSinceSync = false;
    if (!running || session == XR_NULL_HANDLE || !t.valid) {
        input.focused = false;
        return false;
    }
    const XrTime time = t.predictedDisplayTime;
    XrActiveActionSet active{actionSet, XR_NULL_PATH};
    XrActionsSyncInfo si{XR_TYPE_ACTIONS_SYNC_INFO};
    si.countActiveActionSets = 1;
    si.activeActionSets = &active;
    const XrResult sr = PS_XR(log, xrSyncActions(session, &si));
    if (XR_FAILED(sr)) {
        checkLoss();
        input.focused = false;
        return false;
    }
    input.focused = sr == XR_SUCCESS;  // XR_SESSION_NOT_FOCUSED: inputs inactive
    if (input.focused && !profilesQueried) {
        // Runtimes send INTERACTION_PROFILE_CHANGED when they bind; ask once in case one does not.
        profilesQueried = true;
        updateProfiles();
        input.interactionProfileChanged = true;
        profileChangedSinceSync = false;
    }

    locateBinds(rig, time);
    locateHands(rig, time);
    readControllers(rig, input);
    return true;
}

// Head, grips, aims and trackers at `time`, in the floor-level space.
void Context::Impl::locateBinds(core::Rig& rig, XrTime time) {
    if (floorEstimatePending) estimateFloor(time);
    const BindConfig& bc = options.binds;
    if (bc.head) rig[core::BindPoint::Head] = locate(viewSpace, time);
    if (bc.hands) {
        rig[core::BindPoint::LeftHand] = locate(gripSpaces[0], time);
        rig[core::BindPoint::RightHand] = locate(gripSpaces[1], time);
    }
    if (bc.aim) {
        rig[core::BindPoint::LeftAim] = locate(aimSpaces[0], time);
        rig[core::BindPoint::RightAim] = locate(aimSpaces[1], time);
    }
    // Several roles may feed one bind point (BindConfig::trackerBinds): a usable pose wins over
    // an unusable one, otherwise the first role in TrackerRole order.
    std::array<bool, core::kBindPointCount> trackerWritten{};
    for (size_t i = 0; i < kTrackerRoleCount; ++i) {
        if (!roleBound[i] || trackerSpaces[i] == XR_NULL_HANDLE) continue;
        const core::BindPoint bp = bc.trackerBinds[i];
        const core::TrackedPose loc = locate(trackerSpaces[i], time);
        const size_t b = static_cast<size_t>(bp);
        if (!trackerWritten[b] || (loc.usable() && !rig[bp].usable())) rig[bp] = loc;
        trackerWritten[b] = true;
    }
}

// XR_EXT_hand_tracking joints at `time` (a hand is valid only with every joint located).
void Context::Impl::locateHands(core::Rig& rig, XrTime time) {
    if (locateHandJoints != nullptr) {
        for (int h = 0; h < 2; ++h) {
            if (handTrackers[h] == XR_NULL_HANDLE) continue;
            XrHandJointLocationEXT joints[XR_HAND_JOINT_COUNT_EXT];
            XrHandJointLocationsEXT locs{XR_TYPE_HAND_JOINT_LOCATIONS_EXT};
            locs.jointCount = XR_HAND_JOINT_COUNT_EXT;
            locs.jointLocations = joints;
            XrHandJointsLocateInfoEXT li{XR_TYPE_HAND_JOINTS_LOCATE_INFO_EXT};
            li.baseSpace = floorSpace;
            li.time = time;
            if (XR_FAILED(PS_XR(log, locateHandJoints(handTrackers[h], &li, &locs))) || locs.isActive != XR_TRUE)
                continue;
            bool valid = true;
            constexpr XrSpaceLocationFlags need =
                XR_SPACE_LOCATION_POSITION_VALID_BIT | XR_SPACE_LOCATION_ORIENTATION_VALID_BIT;
            for (size_t j = 0; j < core::kHandJointCount; ++j) {
                valid = valid && (joints[j].locationFlags & need) == need;
                rig.hands[h].joints[j] = toTransform(joints[j].pose);
            }
            rig.hands[h].valid = valid;
        }
    }
}

// Triggers, grips, thumbsticks and buttons (with their press/release edges), then the calibrate gesture.
void Context::Impl::readControllers(core::Rig& rig, FrameInput& input) {
    const BindConfig& bc = options.binds;
    bool bothPrimary = true, anyMenuPressed = false, bothTriggers = true;
    for (int h = 0; h < 2; ++h) {
        core::ControllerInput& c = rig.controllers[h];
        HandButtons& b = buttons[h];
        if (bc.controllerInputs) {
            c.trigger = floatState(triggerAction, handPaths[h]);
            c.grip = floatState(squeezeAction, handPaths[h]);
            c.thumbstickX = c.thumbstickY = 0.0f;
            if (thumbstickAction != XR_NULL_HANDLE) {
                XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
                gi.action = thumbstickAction;
                gi.subactionPath = handPaths[h];
                XrActionStateVector2f v{XR_TYPE_ACTION_STATE_VECTOR2F};
                if (XR_SUCCEEDED(PS_XR(log, xrGetActionStateVector2f(session, &gi, &v))) && v.isActive == XR_TRUE) {
                    c.thumbstickX = v.currentState.x;
                    c.thumbstickY = v.currentState.y;
                }
            }
            c.primaryButton = boolState(primaryAction, handPaths[h]);
            c.secondaryButton = boolState(secondaryAction, handPaths[h]);
            updateButton(b.primary, c.primaryButton);
            updateButton(b.secondary, c.secondaryButton);
            updateButton(b.menu, boolState(menuAction, handPaths[h]));
            updateButton(b.trigger, analogueHeld(b.trigger.held, c.trigger, bc.triggerPressThreshold));
            updateButton(b.squeeze, analogueHeld(b.squeeze.held, c.grip, bc.triggerPressThreshold));
        }
        b.profile = profiles[h];
        input.hands[h] = b;
        bothPrimary = bothPrimary && b.primary.held;
        bothTriggers = bothTriggers && b.trigger.held;
        anyMenuPressed = anyMenuPressed || b.menu.pressed;
    }
    switch (bc.calibrate) {
        case CalibrateGesture::None:
            break;
        case CalibrateGesture::BothPrimary:
            input.calibrate = bothPrimary && !calibrateHeld;
            calibrateHeld = bothPrimary;
            break;
        case CalibrateGesture::BothTriggers:
            input.calibrate = bothTriggers && !calibrateHeld;
            calibrateHeld = bothTriggers;
            break;
        case CalibrateGesture::MenuClick:
            input.calibrate = anyMenuPressed;
            break;
    }
}

}  // namespace posesynth::xr
