#include "posesynth/xr/context.hpp"

#include "check.hpp"
#include "posesynth/xr/runtimes.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <thread>

// OpenXR structs are written `XrFoo foo{XR_TYPE_FOO}`: the type tag, every other member zero
// (the spec's own idiom), which -Wextra's missing-field-initializers would flag on every struct.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

namespace posesynth::xr {

namespace {

using Clock = std::chrono::steady_clock;

constexpr XrViewConfigurationType kViewConfig = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;
bool coreValidationLayerEnabled() {
    const char* layers = std::getenv("XR_ENABLE_API_LAYERS");
    return layers && std::strstr(layers, "core_validation");
}

constexpr float kLocalFloorEstimate = 1.6f;  // LOCAL fallback: the floor is this far below the first head pose

core::Transform toTransform(const XrPosef& p) {
    // OpenXR and our world frame share axes (right-handed, +Y up, metres).
    return {core::Vec3(p.position.x, p.position.y, p.position.z),
            core::Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)};
}

XrPosef toPosef(const core::Transform& t) {
    XrPosef p{};
    p.orientation = {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w};
    p.position = {t.position.x, t.position.y, t.position.z};
    return p;
}

XrPosef identityPose() {
    XrPosef p{};
    p.orientation.w = 1.0f;
    return p;
}

uint32_t toVkVersion(XrVersion v) {
    return VK_MAKE_API_VERSION(0, XR_VERSION_MAJOR(v), XR_VERSION_MINOR(v), XR_VERSION_PATCH(v));
}

SessionState fromXr(XrSessionState s) {
    switch (s) {
        case XR_SESSION_STATE_IDLE: return SessionState::Idle;
        case XR_SESSION_STATE_READY: return SessionState::Ready;
        case XR_SESSION_STATE_SYNCHRONIZED: return SessionState::Synchronized;
        case XR_SESSION_STATE_VISIBLE: return SessionState::Visible;
        case XR_SESSION_STATE_FOCUSED: return SessionState::Focused;
        case XR_SESSION_STATE_STOPPING: return SessionState::Stopping;
        case XR_SESSION_STATE_LOSS_PENDING: return SessionState::LossPending;
        case XR_SESSION_STATE_EXITING: return SessionState::Exiting;
        default: return SessionState::Unknown;
    }
}

std::vector<std::string> splitSpaces(const std::string& s) {
    std::vector<std::string> out;
    std::istringstream in(s);
    std::string item;
    while (in >> item) out.push_back(item);
    return out;
}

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

const char* stateName(SessionState state) {
    switch (state) {
        case SessionState::Unknown: return "UNKNOWN";
        case SessionState::Idle: return "IDLE";
        case SessionState::Ready: return "READY";
        case SessionState::Synchronized: return "SYNCHRONIZED";
        case SessionState::Visible: return "VISIBLE";
        case SessionState::Focused: return "FOCUSED";
        case SessionState::Stopping: return "STOPPING";
        case SessionState::LossPending: return "LOSS_PENDING";
        case SessionState::Exiting: return "EXITING";
        case SessionState::Lost: return "LOST";
    }
    return "?";
}

struct Context::Impl {
    ContextOptions options;
    detail::CallLog log;
    ContextStats stats;

    // --- instance level (recreated after a loss)
    XrInstance instance = XR_NULL_HANDLE;
    XrSystemId systemId = XR_NULL_SYSTEM_ID;
    std::string runtimeName, manifest, systemName;
    std::vector<std::string> extensions;
    bool hasEnable2 = false, hasEnable1 = false, hasHeadless = false, hasTimespec = false, hasTrackers = false,
         hasHandTracking = false, hasLocalFloor = false, systemHandTracking = false;
    GraphicsApi api = GraphicsApi::None;
    uint32_t recommendedWidth = 0, recommendedHeight = 0;
    XrEnvironmentBlendMode blendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;

    PFN_xrGetVulkanGraphicsRequirements2KHR getRequirements2 = nullptr;
    PFN_xrCreateVulkanInstanceKHR createVkInstance2 = nullptr;
    PFN_xrGetVulkanGraphicsDevice2KHR getDevice2 = nullptr;
    PFN_xrCreateVulkanDeviceKHR createVkDevice2 = nullptr;
    PFN_xrGetVulkanGraphicsRequirementsKHR getRequirements1 = nullptr;
    PFN_xrGetVulkanInstanceExtensionsKHR getInstanceExtensions1 = nullptr;
    PFN_xrGetVulkanDeviceExtensionsKHR getDeviceExtensions1 = nullptr;
    PFN_xrGetVulkanGraphicsDeviceKHR getDevice1 = nullptr;
    PFN_xrConvertTimespecTimeToTimeKHR convertTimespec = nullptr;
    PFN_xrConvertTimeToTimespecTimeKHR convertToTimespec = nullptr;
    PFN_xrCreateHandTrackerEXT createHandTracker = nullptr;
    PFN_xrDestroyHandTrackerEXT destroyHandTracker = nullptr;
    PFN_xrLocateHandJointsEXT locateHandJoints = nullptr;
    bool requirementsCalled = false;

    XrActionSet actionSet = XR_NULL_HANDLE;
    XrAction gripAction = XR_NULL_HANDLE, aimAction = XR_NULL_HANDLE, triggerAction = XR_NULL_HANDLE,
             squeezeAction = XR_NULL_HANDLE, thumbstickAction = XR_NULL_HANDLE, primaryAction = XR_NULL_HANDLE,
             secondaryAction = XR_NULL_HANDLE, menuAction = XR_NULL_HANDLE, trackerAction = XR_NULL_HANDLE;
    std::array<XrPath, 2> handPaths{XR_NULL_PATH, XR_NULL_PATH};
    std::array<XrPath, kTrackerRoleCount> rolePaths{};
    std::array<bool, kTrackerRoleCount> roleBound{};

    // --- session level
    bool sessionWanted = false;
    bool sessionHeadless = false;
    VulkanBinding binding;
    XrSession session = XR_NULL_HANDLE;
    SessionState state = SessionState::Unknown;
    bool running = false;
    XrSpace viewSpace = XR_NULL_HANDLE, floorSpace = XR_NULL_HANDLE;
    const char* floorKind = "none";
    bool floorEstimatePending = false;
    std::array<XrSpace, 2> gripSpaces{XR_NULL_HANDLE, XR_NULL_HANDLE}, aimSpaces{XR_NULL_HANDLE, XR_NULL_HANDLE};
    std::array<XrSpace, kTrackerRoleCount> trackerSpaces{};
    std::array<XrHandTrackerEXT, 2> handTrackers{XR_NULL_HANDLE, XR_NULL_HANDLE};
    std::array<XrSwapchain, 2> swapchainHandles{XR_NULL_HANDLE, XR_NULL_HANDLE};
    std::array<SwapchainImages, 2> swapchains{};
    std::array<int32_t, 2> acquired{-1, -1};
    uint32_t swapchainGeneration = 0;
    Views views;
    XrTime runtimeDisplayTime = 0;  // what xrWaitFrame answered (xrEndFrame's displayTime)
    XrTime firstDisplayTime = 0;
    XrTime lastDisplayTime = 0;
    bool frameBegun = false;
    bool pacedByLayer = false;      // headless session on a runtime without a frame loop (see context.hpp)
    int64_t nextPacedSlotNs = 0;    // CLOCK_MONOTONIC time of the next layer-paced frame
    std::array<HandButtons, 2> buttons{};
    std::array<InteractionProfile, 2> profiles{InteractionProfile::None, InteractionProfile::None};
    bool calibrateHeld = false;
    bool profileChangedSinceSync = false;
    bool profilesQueried = false;

    // --- recovery
    bool lost = false;
    bool lossReported = false;  // a PollResult has carried the Lost transition
    Clock::time_point lostSince{}, nextRetry{};
    int retryDelayMs = 0;
    std::string recoveryError;

    ~Impl() {
        destroySession();
        destroyInstance();
    }

    bool hasExtension(const char* name) const {
        return std::find(extensions.begin(), extensions.end(), name) != extensions.end();
    }

    template <class Fn>
    void loadFunction(const char* name, Fn& fn) {
        PFN_xrVoidFunction f = nullptr;
        if (XR_SUCCEEDED(PS_XR(log, xrGetInstanceProcAddr(instance, name, &f)))) fn = reinterpret_cast<Fn>(f);
    }

    // The message for "no runtime could be started": which one was tried and how to pick another.
    std::string unavailableMessage(const char* call, XrResult r) const {
        std::string msg = "OpenXR runtime ";
        const std::optional<std::filesystem::path> tried = activeRuntimeManifest();
        if (tried) {
            core::Result<RuntimeInfo> info = readRuntimeManifest(*tried);
            // The name `posesynth runtimes` and `--runtime` know it by ("sim" for ours).
            const std::optional<RuntimeInfo> listed = activeRuntime();
            std::string name = listed ? listed->name : info ? info->name : tried->stem().string();
            msg += "'" + name + "' (manifest " + tried->string();
            if (info && !info->libraryExists) msg += ", library " + info->library.string() + " not found";
            if (!info) msg += "; " + info.message();
            msg += ")";
        } else {
            msg += "(none configured: no XR_RUNTIME_JSON and no active_runtime.json)";
        }
        msg += " is not available: ";
        msg += call;
        msg += " returned ";
        msg += detail::resultName(r);
        msg += ". Choose another runtime with `--runtime NAME|PATH` (`posesynth runtimes` lists them) or set XR_RUNTIME_JSON.";
        return msg;
    }

    core::Status createInstance() {
        const std::optional<std::filesystem::path> tried = activeRuntimeManifest();
        manifest = tried ? tried->string() : std::string();

        uint32_t count = 0;
        XrResult r = PS_XR(log, xrEnumerateInstanceExtensionProperties(nullptr, 0, &count, nullptr));
        if (XR_FAILED(r)) return core::Status::error(unavailableMessage("xrEnumerateInstanceExtensionProperties", r));
        std::vector<XrExtensionProperties> props(count, XrExtensionProperties{XR_TYPE_EXTENSION_PROPERTIES, nullptr, {}, 0});
        r = PS_XR(log, xrEnumerateInstanceExtensionProperties(nullptr, count, &count, props.data()));
        if (XR_FAILED(r)) return core::Status::error(unavailableMessage("xrEnumerateInstanceExtensionProperties", r));
        auto offered = [&](const char* name) {
            return std::any_of(props.begin(), props.end(), [&](const XrExtensionProperties& p) {
                return std::strcmp(p.extensionName, name) == 0;
            });
        };

        extensions.clear();
        if (options.headless) {
            if (!offered(XR_MND_HEADLESS_EXTENSION_NAME))
                return core::Status::error("the OpenXR runtime (manifest " + manifest +
                                           ") does not offer XR_MND_headless, which a headless session needs");
            extensions.emplace_back(XR_MND_HEADLESS_EXTENSION_NAME);
        } else if (offered(XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME) &&
                   (options.preferVulkanEnable2 || !offered(XR_KHR_VULKAN_ENABLE_EXTENSION_NAME))) {
            extensions.emplace_back(XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME);
        } else if (offered(XR_KHR_VULKAN_ENABLE_EXTENSION_NAME)) {
            extensions.emplace_back(XR_KHR_VULKAN_ENABLE_EXTENSION_NAME);
        } else {
            return core::Status::error("the OpenXR runtime (manifest " + manifest +
                                       ") offers neither XR_KHR_vulkan_enable2 nor XR_KHR_vulkan_enable");
        }
        for (const char* optional : {XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME, XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME,
                                     XR_EXT_HAND_TRACKING_EXTENSION_NAME, XR_EXT_LOCAL_FLOOR_EXTENSION_NAME}) {
            if (optional == std::string_view(XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME) && !options.binds.trackers) continue;
            if (optional == std::string_view(XR_EXT_HAND_TRACKING_EXTENSION_NAME) && !options.binds.handJoints) continue;
            // The 1.0.20 core validation layer (Debian's) predates XR_EXT_local_floor and rejects
            // its reference-space enum as invalid; with that layer on, STAGE serves as the floor.
            if (optional == std::string_view(XR_EXT_LOCAL_FLOOR_EXTENSION_NAME) && coreValidationLayerEnabled()) continue;
            if (offered(optional)) extensions.emplace_back(optional);
        }
        hasEnable2 = hasExtension(XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME);
        hasEnable1 = hasExtension(XR_KHR_VULKAN_ENABLE_EXTENSION_NAME);
        hasHeadless = hasExtension(XR_MND_HEADLESS_EXTENSION_NAME);
        hasTimespec = hasExtension(XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME);
        hasTrackers = hasExtension(XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME);
        hasHandTracking = hasExtension(XR_EXT_HAND_TRACKING_EXTENSION_NAME);
        hasLocalFloor = hasExtension(XR_EXT_LOCAL_FLOOR_EXTENSION_NAME);
        api = hasHeadless ? GraphicsApi::Headless : hasEnable2 ? GraphicsApi::VulkanEnable2 : GraphicsApi::VulkanEnable;

        std::vector<const char*> names;
        for (const std::string& e : extensions) names.push_back(e.c_str());
        XrInstanceCreateInfo ci{XR_TYPE_INSTANCE_CREATE_INFO};
        std::strncpy(ci.applicationInfo.applicationName, options.applicationName.c_str(), XR_MAX_APPLICATION_NAME_SIZE - 1);
        std::strncpy(ci.applicationInfo.engineName, "PoseSynth", XR_MAX_ENGINE_NAME_SIZE - 1);
        ci.applicationInfo.applicationVersion = 1;
        ci.applicationInfo.engineVersion = 1;
        ci.applicationInfo.apiVersion = XR_MAKE_VERSION(1, 0, 0);  // the 1.0.20 loader refuses 1.1
        ci.enabledExtensionCount = static_cast<uint32_t>(names.size());
        ci.enabledExtensionNames = names.data();
        r = PS_XR(log, xrCreateInstance(&ci, &instance));
        if (XR_FAILED(r)) {
            instance = XR_NULL_HANDLE;
            return core::Status::error(unavailableMessage("xrCreateInstance", r));
        }
        ++stats.instancesCreated;

        XrInstanceProperties ip{XR_TYPE_INSTANCE_PROPERTIES};
        if (XR_SUCCEEDED(PS_XR(log, xrGetInstanceProperties(instance, &ip)))) runtimeName = ip.runtimeName;

        if (hasEnable2) {
            loadFunction("xrGetVulkanGraphicsRequirements2KHR", getRequirements2);
            loadFunction("xrCreateVulkanInstanceKHR", createVkInstance2);
            loadFunction("xrGetVulkanGraphicsDevice2KHR", getDevice2);
            loadFunction("xrCreateVulkanDeviceKHR", createVkDevice2);
        }
        if (hasEnable1) {
            loadFunction("xrGetVulkanGraphicsRequirementsKHR", getRequirements1);
            loadFunction("xrGetVulkanInstanceExtensionsKHR", getInstanceExtensions1);
            loadFunction("xrGetVulkanDeviceExtensionsKHR", getDeviceExtensions1);
            loadFunction("xrGetVulkanGraphicsDeviceKHR", getDevice1);
        }
        if (hasTimespec) {
            loadFunction("xrConvertTimespecTimeToTimeKHR", convertTimespec);
            loadFunction("xrConvertTimeToTimespecTimeKHR", convertToTimespec);
        }
        if (hasHandTracking) {
            loadFunction("xrCreateHandTrackerEXT", createHandTracker);
            loadFunction("xrDestroyHandTrackerEXT", destroyHandTracker);
            loadFunction("xrLocateHandJointsEXT", locateHandJoints);
        }
        requirementsCalled = false;

        XrSystemGetInfo si{XR_TYPE_SYSTEM_GET_INFO};
        si.formFactor = XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY;
        r = PS_XR(log, xrGetSystem(instance, &si, &systemId));
        if (XR_FAILED(r)) {
            const std::string msg = "no head-mounted display: " + describe(log.lastFailure) + " (runtime '" + runtimeName + "')";
            destroyInstance();
            return core::Status::error(msg);
        }
        XrSystemHandTrackingPropertiesEXT handProps{XR_TYPE_SYSTEM_HAND_TRACKING_PROPERTIES_EXT};
        XrSystemProperties sp{XR_TYPE_SYSTEM_PROPERTIES};
        if (hasHandTracking) sp.next = &handProps;
        if (XR_SUCCEEDED(PS_XR(log, xrGetSystemProperties(instance, systemId, &sp)))) {
            systemName = sp.systemName;
            systemHandTracking = hasHandTracking && handProps.supportsHandTracking == XR_TRUE;
        }

        uint32_t viewCount = 0;
        if (XR_SUCCEEDED(PS_XR(log, xrEnumerateViewConfigurationViews(instance, systemId, kViewConfig, 0, &viewCount, nullptr))) &&
            viewCount > 0) {
            std::vector<XrViewConfigurationView> vcv(viewCount, XrViewConfigurationView{XR_TYPE_VIEW_CONFIGURATION_VIEW});
            if (XR_SUCCEEDED(PS_XR(log, xrEnumerateViewConfigurationViews(instance, systemId, kViewConfig, viewCount, &viewCount,
                                                                          vcv.data())))) {
                recommendedWidth = vcv[0].recommendedImageRectWidth;
                recommendedHeight = vcv[0].recommendedImageRectHeight;
            }
        }
        uint32_t blendCount = 0;
        XrEnvironmentBlendMode modes[8];
        if (XR_SUCCEEDED(PS_XR(log, xrEnumerateEnvironmentBlendModes(instance, systemId, kViewConfig, 8, &blendCount, modes))) &&
            blendCount > 0)
            blendMode = modes[0];

        core::Status actions = createActions();
        if (!actions) {
            destroyInstance();
            return actions;
        }
        return core::Status::ok();
    }

    XrPath path(const char* text) {
        XrPath p = XR_NULL_PATH;
        PS_XR(log, xrStringToPath(instance, text, &p));
        return p;
    }

    XrAction createAction(const char* name, const char* localized, XrActionType type, uint32_t subactionCount,
                          const XrPath* subactions) {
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

    core::Status createActions() {
        XrActionSetCreateInfo asi{XR_TYPE_ACTION_SET_CREATE_INFO};
        std::strncpy(asi.actionSetName, "posesynth", XR_MAX_ACTION_SET_NAME_SIZE - 1);
        std::strncpy(asi.localizedActionSetName, "PoseSynth", XR_MAX_LOCALIZED_ACTION_SET_NAME_SIZE - 1);
        if (XR_FAILED(PS_XR(log, xrCreateActionSet(instance, &asi, &actionSet))))
            return core::Status::error("cannot create the action set: " + describe(log.lastFailure));
        handPaths = {path("/user/hand/left"), path("/user/hand/right")};
        const BindConfig& bc = options.binds;
        if (bc.hands) gripAction = createAction("grip_pose", "Hand grip pose", XR_ACTION_TYPE_POSE_INPUT, 2, handPaths.data());
        if (bc.aim) aimAction = createAction("aim_pose", "Hand aim pose", XR_ACTION_TYPE_POSE_INPUT, 2, handPaths.data());
        if (bc.controllerInputs) {
            triggerAction = createAction("trigger", "Trigger", XR_ACTION_TYPE_FLOAT_INPUT, 2, handPaths.data());
            squeezeAction = createAction("squeeze", "Squeeze", XR_ACTION_TYPE_FLOAT_INPUT, 2, handPaths.data());
            thumbstickAction = createAction("thumbstick", "Thumbstick", XR_ACTION_TYPE_VECTOR2F_INPUT, 2, handPaths.data());
            primaryAction = createAction("primary_button", "Primary button", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
            secondaryAction =
                createAction("secondary_button", "Secondary button", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
            menuAction = createAction("menu", "Menu", XR_ACTION_TYPE_BOOLEAN_INPUT, 2, handPaths.data());
        }
        roleBound.fill(false);
        std::vector<XrPath> roles;
        if (hasTrackers && bc.trackers) {
            for (size_t i = 0; i < kTrackerRoleCount; ++i) {
                if (bc.trackerBinds[i] == core::BindPoint::Invalid) continue;
                const std::string p = "/user/vive_tracker_htcx/role/" + std::string(trackerRoleName(static_cast<TrackerRole>(i)));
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

    void suggestBindings() {
        const BindConfig& bc = options.binds;
        struct Binding {
            XrAction action;
            const char* suffix;  // after /user/hand/<side>/
            int side;            // -1 both, 0 left, 1 right
        };
        auto suggest = [&](InteractionProfile profile, std::initializer_list<Binding> list) {
            if (!bc.profiles[static_cast<size_t>(profile)]) return;
            std::vector<XrActionSuggestedBinding> out;
            for (const Binding& b : list) {
                if (b.action == XR_NULL_HANDLE) continue;
                for (int side = 0; side < 2; ++side) {
                    if (b.side >= 0 && b.side != side) continue;
                    const std::string p = std::string(side == 0 ? "/user/hand/left/" : "/user/hand/right/") + b.suffix;
                    out.push_back({b.action, path(p.c_str())});
                }
            }
            if (out.empty()) return;
            XrInteractionProfileSuggestedBinding sb{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
            const std::string profilePath(interactionProfileName(profile));
            sb.interactionProfile = path(profilePath.c_str());
            sb.countSuggestedBindings = static_cast<uint32_t>(out.size());
            sb.suggestedBindings = out.data();
            PS_XR(log, xrSuggestInteractionProfileBindings(instance, &sb));  // a profile the runtime lacks fails harmlessly
        };
        suggest(InteractionProfile::KhrSimple, {{gripAction, "input/grip/pose", -1},
                                                {aimAction, "input/aim/pose", -1},
                                                {triggerAction, "input/select/click", -1},
                                                {menuAction, "input/menu/click", -1}});
        suggest(InteractionProfile::MicrosoftMotion, {{gripAction, "input/grip/pose", -1},
                                                      {aimAction, "input/aim/pose", -1},
                                                      {triggerAction, "input/trigger/value", -1},
                                                      {squeezeAction, "input/squeeze/click", -1},
                                                      {thumbstickAction, "input/thumbstick", -1},
                                                      {primaryAction, "input/trackpad/click", -1},
                                                      {secondaryAction, "input/thumbstick/click", -1},
                                                      {menuAction, "input/menu/click", -1}});
        suggest(InteractionProfile::OculusTouch, {{gripAction, "input/grip/pose", -1},
                                                  {aimAction, "input/aim/pose", -1},
                                                  {triggerAction, "input/trigger/value", -1},
                                                  {squeezeAction, "input/squeeze/value", -1},
                                                  {thumbstickAction, "input/thumbstick", -1},
                                                  {primaryAction, "input/x/click", 0},
                                                  {secondaryAction, "input/y/click", 0},
                                                  {primaryAction, "input/a/click", 1},
                                                  {secondaryAction, "input/b/click", 1},
                                                  {menuAction, "input/menu/click", 0}});
        suggest(InteractionProfile::ValveIndex, {{gripAction, "input/grip/pose", -1},
                                                 {aimAction, "input/aim/pose", -1},
                                                 {triggerAction, "input/trigger/value", -1},
                                                 {squeezeAction, "input/squeeze/value", -1},
                                                 {thumbstickAction, "input/thumbstick", -1},
                                                 {primaryAction, "input/a/click", -1},
                                                 {secondaryAction, "input/b/click", -1}});
        suggest(InteractionProfile::HtcVive, {{gripAction, "input/grip/pose", -1},
                                              {aimAction, "input/aim/pose", -1},
                                              {triggerAction, "input/trigger/value", -1},
                                              {squeezeAction, "input/squeeze/click", -1},
                                              {thumbstickAction, "input/trackpad", -1},
                                              {primaryAction, "input/trackpad/click", -1},
                                              {menuAction, "input/menu/click", -1}});
        if (trackerAction != XR_NULL_HANDLE) {
            std::vector<XrActionSuggestedBinding> out;
            for (size_t i = 0; i < kTrackerRoleCount; ++i) {
                if (!roleBound[i]) continue;
                const std::string p =
                    "/user/vive_tracker_htcx/role/" + std::string(trackerRoleName(static_cast<TrackerRole>(i))) + "/input/grip/pose";
                out.push_back({trackerAction, path(p.c_str())});
            }
            XrInteractionProfileSuggestedBinding sb{XR_TYPE_INTERACTION_PROFILE_SUGGESTED_BINDING};
            sb.interactionProfile = path("/interaction_profiles/htc/vive_tracker_htcx");
            sb.countSuggestedBindings = static_cast<uint32_t>(out.size());
            sb.suggestedBindings = out.data();
            PS_XR(log, xrSuggestInteractionProfileBindings(instance, &sb));
        }
    }

    void destroyInstance() {
        if (instance == XR_NULL_HANDLE) return;
        if (actionSet != XR_NULL_HANDLE) PS_XR(log, xrDestroyActionSet(actionSet));
        actionSet = XR_NULL_HANDLE;
        gripAction = aimAction = triggerAction = squeezeAction = thumbstickAction = primaryAction = secondaryAction =
            menuAction = trackerAction = XR_NULL_HANDLE;
        PS_XR(log, xrDestroyInstance(instance));
        instance = XR_NULL_HANDLE;
        systemId = XR_NULL_SYSTEM_ID;
        getRequirements2 = nullptr;
        createVkInstance2 = nullptr;
        getDevice2 = nullptr;
        createVkDevice2 = nullptr;
        getRequirements1 = nullptr;
        getInstanceExtensions1 = nullptr;
        getDeviceExtensions1 = nullptr;
        getDevice1 = nullptr;
        convertTimespec = nullptr;
        convertToTimespec = nullptr;
        createHandTracker = nullptr;
        destroyHandTracker = nullptr;
        locateHandJoints = nullptr;
    }

    // ---------------------------------------------------------------- graphics seam

    core::Result<VulkanRequirements> vulkanRequirements() {
        if (instance == XR_NULL_HANDLE) return core::Result<VulkanRequirements>::failure("no OpenXR instance");
        VulkanRequirements req;
        req.api = api;
        if (api == GraphicsApi::VulkanEnable2 && getRequirements2 != nullptr) {
            XrGraphicsRequirementsVulkan2KHR g{XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN2_KHR};
            if (XR_FAILED(PS_XR(log, getRequirements2(instance, systemId, &g))))
                return core::Result<VulkanRequirements>::failure(describe(log.lastFailure));
            req.minApiVersion = toVkVersion(g.minApiVersionSupported);
            req.maxApiVersion = toVkVersion(g.maxApiVersionSupported);
        } else if (api == GraphicsApi::VulkanEnable && getRequirements1 != nullptr) {
            XrGraphicsRequirementsVulkanKHR g{XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN_KHR};
            if (XR_FAILED(PS_XR(log, getRequirements1(instance, systemId, &g))))
                return core::Result<VulkanRequirements>::failure(describe(log.lastFailure));
            req.minApiVersion = toVkVersion(g.minApiVersionSupported);
            req.maxApiVersion = toVkVersion(g.maxApiVersionSupported);
            char buffer[4096];
            uint32_t n = 0;
            if (XR_SUCCEEDED(PS_XR(log, getInstanceExtensions1(instance, systemId, sizeof buffer, &n, buffer))))
                req.instanceExtensions = splitSpaces(std::string(buffer, n > 0 ? n - 1 : 0));
            if (XR_SUCCEEDED(PS_XR(log, getDeviceExtensions1(instance, systemId, sizeof buffer, &n, buffer))))
                req.deviceExtensions = splitSpaces(std::string(buffer, n > 0 ? n - 1 : 0));
        } else {
            return core::Result<VulkanRequirements>::failure("the session is headless: no Vulkan graphics binding");
        }
        requirementsCalled = true;
        return req;
    }

    core::Status ensureRequirements() {
        if (requirementsCalled) return core::Status::ok();
        core::Result<VulkanRequirements> r = vulkanRequirements();
        return r ? core::Status::ok() : r.status();
    }

    core::Status createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* out) {
        if (core::Status s = ensureRequirements(); !s) return s;
        if (api == GraphicsApi::VulkanEnable2) {
            XrVulkanInstanceCreateInfoKHR ci{XR_TYPE_VULKAN_INSTANCE_CREATE_INFO_KHR};
            ci.systemId = systemId;
            ci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
            ci.vulkanCreateInfo = &info;
            VkResult vr = VK_SUCCESS;
            if (XR_FAILED(PS_XR(log, createVkInstance2(instance, &ci, out, &vr))))
                return core::Status::error(describe(log.lastFailure));
            if (vr != VK_SUCCESS)
                return core::Status::error("xrCreateVulkanInstanceKHR: vkCreateInstance returned " + std::to_string(vr));
            return core::Status::ok();
        }
        // v1: the app enables what the runtime lists itself.
        core::Result<VulkanRequirements> req = vulkanRequirements();
        if (!req) return req.status();
        std::vector<const char*> names(info.ppEnabledExtensionNames, info.ppEnabledExtensionNames + info.enabledExtensionCount);
        for (const std::string& e : req->instanceExtensions)
            if (std::none_of(names.begin(), names.end(), [&](const char* n) { return e == n; })) names.push_back(e.c_str());
        VkInstanceCreateInfo copy = info;
        copy.enabledExtensionCount = static_cast<uint32_t>(names.size());
        copy.ppEnabledExtensionNames = names.data();
        const VkResult vr = vkCreateInstance(&copy, nullptr, out);
        return vr == VK_SUCCESS ? core::Status::ok() : core::Status::error("vkCreateInstance returned " + std::to_string(vr));
    }

    core::Result<VkPhysicalDevice> physicalDevice(VkInstance vk) {
        if (core::Status s = ensureRequirements(); !s) return s;
        VkPhysicalDevice pd = VK_NULL_HANDLE;
        if (api == GraphicsApi::VulkanEnable2) {
            XrVulkanGraphicsDeviceGetInfoKHR gi{XR_TYPE_VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR};
            gi.systemId = systemId;
            gi.vulkanInstance = vk;
            if (XR_FAILED(PS_XR(log, getDevice2(instance, &gi, &pd)))) return core::Status::error(describe(log.lastFailure));
        } else if (XR_FAILED(PS_XR(log, getDevice1(instance, systemId, vk, &pd)))) {
            return core::Status::error(describe(log.lastFailure));
        }
        return pd;
    }

    core::Status createVulkanDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo& info, VkDevice* out) {
        if (core::Status s = ensureRequirements(); !s) return s;
        if (api == GraphicsApi::VulkanEnable2) {
            XrVulkanDeviceCreateInfoKHR ci{XR_TYPE_VULKAN_DEVICE_CREATE_INFO_KHR};
            ci.systemId = systemId;
            ci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
            ci.vulkanPhysicalDevice = pd;
            ci.vulkanCreateInfo = &info;
            VkResult vr = VK_SUCCESS;
            if (XR_FAILED(PS_XR(log, createVkDevice2(instance, &ci, out, &vr)))) return core::Status::error(describe(log.lastFailure));
            if (vr != VK_SUCCESS) return core::Status::error("xrCreateVulkanDeviceKHR: vkCreateDevice returned " + std::to_string(vr));
            return core::Status::ok();
        }
        core::Result<VulkanRequirements> req = vulkanRequirements();
        if (!req) return req.status();
        std::vector<const char*> names(info.ppEnabledExtensionNames, info.ppEnabledExtensionNames + info.enabledExtensionCount);
        for (const std::string& e : req->deviceExtensions)
            if (std::none_of(names.begin(), names.end(), [&](const char* n) { return e == n; })) names.push_back(e.c_str());
        VkDeviceCreateInfo copy = info;
        copy.enabledExtensionCount = static_cast<uint32_t>(names.size());
        copy.ppEnabledExtensionNames = names.data();
        const VkResult vr = vkCreateDevice(pd, &copy, nullptr, out);
        return vr == VK_SUCCESS ? core::Status::ok() : core::Status::error("vkCreateDevice returned " + std::to_string(vr));
    }

    // ---------------------------------------------------------------- session

    core::Status createSession() {
        if (instance == XR_NULL_HANDLE) return core::Status::error("no OpenXR instance");
        XrSessionCreateInfo ci{XR_TYPE_SESSION_CREATE_INFO};
        ci.systemId = systemId;
        XrGraphicsBindingVulkan2KHR gb{XR_TYPE_GRAPHICS_BINDING_VULKAN2_KHR};
        if (!sessionHeadless) {
            if (core::Status s = ensureRequirements(); !s) return s;
            // After a recovery the runtime must still want the renderer's device.
            core::Result<VkPhysicalDevice> pd = physicalDevice(binding.instance);
            if (!pd) return pd.status();
            if (pd.value() != binding.physicalDevice)
                return core::Status::error("the OpenXR runtime wants a different VkPhysicalDevice than the renderer's; "
                                           "recreate the Vulkan device with Context::physicalDevice()");
            gb.instance = binding.instance;
            gb.physicalDevice = binding.physicalDevice;
            gb.device = binding.device;
            gb.queueFamilyIndex = binding.queueFamilyIndex;
            gb.queueIndex = binding.queueIndex;
            ci.next = &gb;
        }
        if (XR_FAILED(PS_XR(log, xrCreateSession(instance, &ci, &session)))) {
            session = XR_NULL_HANDLE;
            return core::Status::error("cannot create the OpenXR session: " + describe(log.lastFailure));
        }
        state = SessionState::Idle;
        running = false;
        frameBegun = false;

        XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
        rs.poseInReferenceSpace = identityPose();
        rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_VIEW;
        PS_XR(log, xrCreateReferenceSpace(session, &rs, &viewSpace));

        uint32_t n = 0;
        XrReferenceSpaceType types[16];
        PS_XR(log, xrEnumerateReferenceSpaces(session, 16, &n, types));
        auto offers = [&](XrReferenceSpaceType t) { return std::find(types, types + n, t) != types + n; };
        // LOCAL_FLOOR, else STAGE, else LOCAL with the floor estimated at the first head pose. A
        // space the runtime lists but refuses (e.g. an API layer that predates XR_EXT_local_floor)
        // falls through to the next.
        floorEstimatePending = false;
        floorSpace = XR_NULL_HANDLE;
        struct Candidate {
            XrReferenceSpaceType type;
            const char* kind;
            bool usable;
        };
        const Candidate candidates[] = {
            {XR_REFERENCE_SPACE_TYPE_LOCAL_FLOOR_EXT, "LOCAL_FLOOR",
             hasLocalFloor && offers(XR_REFERENCE_SPACE_TYPE_LOCAL_FLOOR_EXT) &&
                 (options.floorSpace == FloorSpace::Auto || options.floorSpace == FloorSpace::LocalFloor)},
            {XR_REFERENCE_SPACE_TYPE_STAGE, "STAGE",
             offers(XR_REFERENCE_SPACE_TYPE_STAGE) && options.floorSpace != FloorSpace::LocalEstimate},
            {XR_REFERENCE_SPACE_TYPE_LOCAL, "LOCAL-1.6m", true}};
        for (const Candidate& c : candidates) {
            if (!c.usable) continue;
            rs.referenceSpaceType = c.type;
            if (XR_SUCCEEDED(PS_XR(log, xrCreateReferenceSpace(session, &rs, &floorSpace)))) {
                floorKind = c.kind;
                floorEstimatePending = c.type == XR_REFERENCE_SPACE_TYPE_LOCAL;
                break;
            }
            floorSpace = XR_NULL_HANDLE;
        }
        if (floorSpace == XR_NULL_HANDLE)
            return core::Status::error("cannot create the floor-level space: " + describe(log.lastFailure));

        auto actionSpace = [&](XrAction a, XrPath sub, XrSpace& out) {
            if (a == XR_NULL_HANDLE) return;
            XrActionSpaceCreateInfo as{XR_TYPE_ACTION_SPACE_CREATE_INFO};
            as.action = a;
            as.subactionPath = sub;
            as.poseInActionSpace = identityPose();
            PS_XR(log, xrCreateActionSpace(session, &as, &out));
        };
        for (int h = 0; h < 2; ++h) {
            actionSpace(gripAction, handPaths[h], gripSpaces[h]);
            actionSpace(aimAction, handPaths[h], aimSpaces[h]);
        }
        for (size_t i = 0; i < kTrackerRoleCount; ++i)
            if (roleBound[i]) actionSpace(trackerAction, rolePaths[i], trackerSpaces[i]);

        XrSessionActionSetsAttachInfo ai{XR_TYPE_SESSION_ACTION_SETS_ATTACH_INFO};
        ai.countActionSets = 1;
        ai.actionSets = &actionSet;
        PS_XR(log, xrAttachSessionActionSets(session, &ai));

        if (systemHandTracking && options.binds.handJoints && createHandTracker != nullptr) {
            for (int h = 0; h < 2; ++h) {
                XrHandTrackerCreateInfoEXT hi{XR_TYPE_HAND_TRACKER_CREATE_INFO_EXT};
                hi.hand = h == 0 ? XR_HAND_LEFT_EXT : XR_HAND_RIGHT_EXT;
                hi.handJointSet = XR_HAND_JOINT_SET_DEFAULT_EXT;
                PS_XR(log, createHandTracker(session, &hi, &handTrackers[h]));
            }
        }
        if (!sessionHeadless) {
            core::Status s = createSwapchains();
            if (!s) return s;
        }
        profiles = {InteractionProfile::None, InteractionProfile::None};
        profilesQueried = false;
        buttons = {};
        calibrateHeld = false;
        return core::Status::ok();
    }

    core::Status createSwapchains() {
        uint32_t n = 0;
        if (XR_FAILED(PS_XR(log, xrEnumerateSwapchainFormats(session, 0, &n, nullptr))))
            return core::Status::error(describe(log.lastFailure));
        std::vector<int64_t> formats(n);
        if (XR_FAILED(PS_XR(log, xrEnumerateSwapchainFormats(session, n, &n, formats.data()))) || n == 0)
            return core::Status::error("the runtime offers no swapchain format: " + describe(log.lastFailure));
        int64_t chosen = formats[0];
        for (VkFormat want : options.swapchainFormats) {
            if (std::find(formats.begin(), formats.end(), static_cast<int64_t>(want)) != formats.end()) {
                chosen = want;
                break;
            }
        }
        for (int eye = 0; eye < 2; ++eye) {
            XrSwapchainCreateInfo sc{XR_TYPE_SWAPCHAIN_CREATE_INFO};
            sc.usageFlags = XR_SWAPCHAIN_USAGE_COLOR_ATTACHMENT_BIT | XR_SWAPCHAIN_USAGE_SAMPLED_BIT |
                            XR_SWAPCHAIN_USAGE_TRANSFER_SRC_BIT | XR_SWAPCHAIN_USAGE_TRANSFER_DST_BIT;
            sc.format = chosen;
            sc.sampleCount = 1;
            sc.width = recommendedWidth;
            sc.height = recommendedHeight;
            sc.faceCount = 1;
            sc.arraySize = 1;
            sc.mipCount = 1;
            if (XR_FAILED(PS_XR(log, xrCreateSwapchain(session, &sc, &swapchainHandles[eye]))))
                return core::Status::error("cannot create the eye swapchain: " + describe(log.lastFailure));
            uint32_t count = 0;
            PS_XR(log, xrEnumerateSwapchainImages(swapchainHandles[eye], 0, &count, nullptr));
            std::vector<XrSwapchainImageVulkan2KHR> imgs(count, XrSwapchainImageVulkan2KHR{XR_TYPE_SWAPCHAIN_IMAGE_VULKAN2_KHR});
            if (XR_FAILED(PS_XR(log, xrEnumerateSwapchainImages(swapchainHandles[eye], count, &count,
                                                               reinterpret_cast<XrSwapchainImageBaseHeader*>(imgs.data())))))
                return core::Status::error("cannot list the swapchain images: " + describe(log.lastFailure));
            SwapchainImages& out = swapchains[eye];
            out.format = static_cast<VkFormat>(chosen);
            out.width = recommendedWidth;
            out.height = recommendedHeight;
            out.sampleCount = 1;
            out.images.clear();
            for (const XrSwapchainImageVulkan2KHR& i : imgs) out.images.push_back(i.image);
            acquired[eye] = -1;
        }
        ++swapchainGeneration;
        return core::Status::ok();
    }

    void destroySession() {
        if (session == XR_NULL_HANDLE) return;
        for (XrHandTrackerEXT& h : handTrackers) {
            if (h != XR_NULL_HANDLE && destroyHandTracker != nullptr) PS_XR(log, destroyHandTracker(h));
            h = XR_NULL_HANDLE;
        }
        auto destroySpace = [&](XrSpace& s) {
            if (s != XR_NULL_HANDLE) PS_XR(log, xrDestroySpace(s));
            s = XR_NULL_HANDLE;
        };
        for (XrSpace& s : gripSpaces) destroySpace(s);
        for (XrSpace& s : aimSpaces) destroySpace(s);
        for (XrSpace& s : trackerSpaces) destroySpace(s);
        destroySpace(viewSpace);
        destroySpace(floorSpace);
        for (XrSwapchain& s : swapchainHandles) {
            if (s != XR_NULL_HANDLE) PS_XR(log, xrDestroySwapchain(s));
            s = XR_NULL_HANDLE;
        }
        for (SwapchainImages& s : swapchains) s = SwapchainImages{};
        PS_XR(log, xrDestroySession(session));
        session = XR_NULL_HANDLE;
        running = false;
        frameBegun = false;
        pacedByLayer = false;
        nextPacedSlotNs = 0;
    }

    // ---------------------------------------------------------------- lifecycle

    void markLost(PollResult* r = nullptr) {
        if (lost) return;
        ++stats.losses;
        destroySession();
        destroyInstance();
        log.lost = false;
        log.lossPending = false;
        lost = true;
        state = SessionState::Lost;
        lostSince = Clock::now();
        retryDelayMs = std::max(1, options.recoveryInitialDelayMs);
        nextRetry = lostSince + std::chrono::milliseconds(retryDelayMs);
        lossReported = r != nullptr;
        if (r != nullptr) {
            r->lost = true;
            r->stateChanged = true;
            if (r->transitionCount < r->transitions.size()) r->transitions[r->transitionCount++] = SessionState::Lost;
        }
    }

    void tryRecover(PollResult& r) {
        r.lost = true;
        const Clock::time_point now = Clock::now();
        if (now < nextRetry) return;
        ++stats.recoveryAttempts;
        core::Status s = createInstance();
        if (s && sessionWanted) {
            s = createSession();
            if (!s) {
                destroySession();
                destroyInstance();
                // A session that cannot be made on a working instance will not get better by waiting.
                recoveryError = s.message();
                r.failed = true;
                r.exitRequested = true;
                return;
            }
        }
        if (s) {
            lost = false;
            r.lost = false;
            r.recovered = true;
            r.stateChanged = true;
            r.state = state;
            r.transitions[r.transitionCount++] = state;
            return;
        }
        recoveryError = s.message();
        if (options.recoveryGiveUpMs > 0 && now - lostSince > std::chrono::milliseconds(options.recoveryGiveUpMs)) {
            r.failed = true;
            r.exitRequested = true;
            return;
        }
        retryDelayMs = std::min(retryDelayMs * 2, std::max(retryDelayMs, options.recoveryMaxDelayMs));
        nextRetry = now + std::chrono::milliseconds(retryDelayMs);
    }

    void handleState(XrSessionState s, PollResult& r) {
        state = fromXr(s);
        r.stateChanged = true;
        if (r.transitionCount < r.transitions.size()) r.transitions[r.transitionCount++] = state;
        switch (s) {
            case XR_SESSION_STATE_READY: {
                XrSessionBeginInfo bi{XR_TYPE_SESSION_BEGIN_INFO};
                bi.primaryViewConfigurationType = kViewConfig;
                if (XR_SUCCEEDED(PS_XR(log, xrBeginSession(session, &bi)))) running = true;
                break;
            }
            case XR_SESSION_STATE_STOPPING:
                if (running) PS_XR(log, xrEndSession(session));
                running = false;
                frameBegun = false;
                break;
            case XR_SESSION_STATE_LOSS_PENDING:
                markLost(&r);
                break;
            case XR_SESSION_STATE_EXITING:
                destroySession();
                state = SessionState::Exiting;
                sessionWanted = false;
                r.exitRequested = true;
                break;
            default:
                break;
        }
    }

    void updateProfiles() {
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
                if (interactionProfileName(static_cast<InteractionProfile>(p)) == text) profiles[h] = static_cast<InteractionProfile>(p);
        }
        profileChangedSinceSync = true;
    }

    PollResult pollEvents() {
        PollResult r;
        if (lost) {
            if (!lossReported) {  // lost inside a frame call: report it with the next poll
                lossReported = true;
                r.stateChanged = true;
                r.transitions[r.transitionCount++] = SessionState::Lost;
            }
            tryRecover(r);
            r.state = state;
            return r;
        }
        if (instance == XR_NULL_HANDLE || (session == XR_NULL_HANDLE && state == SessionState::Exiting)) {
            r.state = state;
            r.exitRequested = state == SessionState::Exiting;  // sticky: the session is gone
            return r;
        }
        while (true) {
            XrEventDataBuffer ev{XR_TYPE_EVENT_DATA_BUFFER};
            const XrResult pr = PS_XR(log, xrPollEvent(instance, &ev));
            if (pr != XR_SUCCESS) break;  // XR_EVENT_UNAVAILABLE, or a failure (loss is checked below)
            switch (ev.type) {
                case XR_TYPE_EVENT_DATA_EVENTS_LOST:
                    r.eventsLost += reinterpret_cast<const XrEventDataEventsLost&>(ev).lostEventCount;
                    break;
                case XR_TYPE_EVENT_DATA_INSTANCE_LOSS_PENDING:
                    markLost(&r);
                    break;
                case XR_TYPE_EVENT_DATA_INTERACTION_PROFILE_CHANGED:
                    updateProfiles();
                    r.interactionProfileChanged = true;
                    break;
                case XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED: {
                    const auto& sc = reinterpret_cast<const XrEventDataSessionStateChanged&>(ev);
                    if (sc.session == session) handleState(sc.state, r);
                    break;
                }
                default:
                    break;  // reference space changes: the floor space is re-read by the runtime itself
            }
            if (lost || instance == XR_NULL_HANDLE) break;
        }
        if (!lost && (log.lost || log.lossPending)) markLost(&r);
        r.state = state;
        return r;
    }

    bool requestExit() {
        if (session == XR_NULL_HANDLE) return false;
        if (running) return XR_SUCCEEDED(PS_XR(log, xrRequestExitSession(session)));
        // Not begun: there is nothing to stop; leave at once.
        destroySession();
        state = SessionState::Exiting;
        sessionWanted = false;
        return true;
    }

    // ---------------------------------------------------------------- frame

    void checkLoss() {
        if (log.lost) markLost();
    }

    FrameTiming waitFrame() {
        FrameTiming t;
        if (!running || session == XR_NULL_HANDLE) return t;
        XrFrameWaitInfo wi{XR_TYPE_FRAME_WAIT_INFO};
        XrFrameState fs{XR_TYPE_FRAME_STATE};
        if (XR_FAILED(PS_XR(log, xrWaitFrame(session, &wi, &fs)))) {
            checkLoss();
            return t;
        }
        t.valid = true;
        t.shouldRender = fs.shouldRender == XR_TRUE;
        t.predictedDisplayPeriod = fs.predictedDisplayPeriod;
        runtimeDisplayTime = fs.predictedDisplayTime;
        XrTime time = fs.predictedDisplayTime;
        // A headless session whose runtime answers 0 has no frame loop at all (no compositor): such
        // a runtime returns at once and refuses xrBeginFrame, so the layer paces the frames itself.
        pacedByLayer = sessionHeadless && time == 0;
        if (time == 0) {
            // Some headless runtimes answer 0: predict "now + one period" on the runtime's clock.
            const int64_t period = fs.predictedDisplayPeriod > 0 ? fs.predictedDisplayPeriod : 11'111'111;
            if (pacedByLayer) {
                const int64_t now = hostNowNs();
                if (nextPacedSlotNs == 0 || nextPacedSlotNs < now - period) nextPacedSlotNs = now;  // first frame, or fell behind
                if (nextPacedSlotNs > now) std::this_thread::sleep_for(std::chrono::nanoseconds(nextPacedSlotNs - now));
                nextPacedSlotNs += period;
            }
            timespec ts{};
            clock_gettime(CLOCK_MONOTONIC, &ts);
            XrTime now = 0;
            if (convertTimespec != nullptr && XR_SUCCEEDED(PS_XR(log, convertTimespec(instance, &ts, &now))))
                time = now + period;
            else
                time = lastDisplayTime > 0 ? lastDisplayTime + period : static_cast<XrTime>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec + period;
            t.timeFromClock = true;
        }
        lastDisplayTime = time;
        t.predictedDisplayTime = time;
        t.predictedDisplayTimeSeconds = static_cast<double>(time) * 1e-9;
        if (t.timeFromClock) {
            t.hostTimeMissing = "the runtime predicts no display time (xrWaitFrame answered 0)";
        } else if (convertToTimespec == nullptr) {
            t.hostTimeMissing = hostClockMissing();
        } else if (xrTimeToHostNs(time, t.predictedDisplayHostNs)) {
            t.hostTimeValid = true;
            t.hostTimeMissing = nullptr;
        } else {
            t.hostTimeMissing = "xrConvertTimeToTimespecTimeKHR failed for the predicted display time";
        }
        return t;
    }

    static int64_t hostNowNs() {
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
    }

    const char* hostClockMissing() const {
        if (instance == XR_NULL_HANDLE) return "no OpenXR instance";
        if (!hasTimespec) return "the runtime does not offer XR_KHR_convert_timespec_time, so its XrTime cannot be related to the host clock";
        if (convertTimespec == nullptr || convertToTimespec == nullptr)
            return "the runtime lists XR_KHR_convert_timespec_time but does not give its functions";
        return nullptr;
    }

    bool xrTimeToHostNs(XrTime time, int64_t& hostNs) {
        if (convertToTimespec == nullptr || instance == XR_NULL_HANDLE) return false;
        timespec ts{};
        if (XR_FAILED(PS_XR(log, convertToTimespec(instance, time, &ts)))) return false;
        hostNs = static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
        return true;
    }

    bool hostNsToXrTime(int64_t hostNs, XrTime& time) {
        if (convertTimespec == nullptr || instance == XR_NULL_HANDLE || hostNs < 0) return false;
        timespec ts{};
        ts.tv_sec = static_cast<time_t>(hostNs / 1'000'000'000);
        ts.tv_nsec = static_cast<long>(hostNs % 1'000'000'000);
        return XR_SUCCEEDED(PS_XR(log, convertTimespec(instance, &ts, &time)));
    }

    const char* trackersMissing() const {
        const BindConfig& bc = options.binds;
        const bool wanted = bc.trackers && std::any_of(bc.trackerBinds.begin(), bc.trackerBinds.end(),
                                                        [](core::BindPoint b) { return b != core::BindPoint::Invalid; });
        if (!wanted || hasTrackers) return nullptr;
        return "the runtime does not offer XR_HTCX_vive_tracker_interaction";
    }

    const char* handTrackingMissing() const {
        if (!options.binds.handJoints) return nullptr;
        if (!hasHandTracking) return "the runtime does not offer XR_EXT_hand_tracking";
        if (!systemHandTracking) return "the runtime offers XR_EXT_hand_tracking but its system does not support hand tracking";
        return nullptr;
    }

    bool beginFrame() {
        if (!running || session == XR_NULL_HANDLE) return false;
        if (pacedByLayer) {  // the runtime has no frame loop to begin
            frameBegun = true;
            ++stats.framesBegun;
            return true;
        }
        XrFrameBeginInfo bi{XR_TYPE_FRAME_BEGIN_INFO};
        if (XR_FAILED(PS_XR(log, xrBeginFrame(session, &bi)))) {
            checkLoss();
            return false;
        }
        frameBegun = true;
        ++stats.framesBegun;
        return true;
    }

    core::TrackedPose locate(XrSpace space, XrTime time) {
        core::TrackedPose out;
        if (space == XR_NULL_HANDLE || floorSpace == XR_NULL_HANDLE) return out;
        XrSpaceLocation loc{XR_TYPE_SPACE_LOCATION};
        if (XR_FAILED(PS_XR(log, xrLocateSpace(space, floorSpace, time, &loc)))) return out;
        out.positionValid = (loc.locationFlags & XR_SPACE_LOCATION_POSITION_VALID_BIT) != 0;
        out.orientationValid = (loc.locationFlags & XR_SPACE_LOCATION_ORIENTATION_VALID_BIT) != 0;
        out.tracked = out.positionValid && out.orientationValid &&
                      (loc.locationFlags & XR_SPACE_LOCATION_POSITION_TRACKED_BIT) != 0 &&
                      (loc.locationFlags & XR_SPACE_LOCATION_ORIENTATION_TRACKED_BIT) != 0;
        if (out.positionValid || out.orientationValid) out.pose = toTransform(loc.pose);
        return out;
    }

    // LOCAL fallback: once the head is first seen, re-create LOCAL shifted so that the floor is
    // kLocalFloorEstimate below that head pose (y = 0 at the floor, like STAGE).
    void estimateFloor(XrTime time) {
        const core::TrackedPose head = locate(viewSpace, time);
        if (!head.positionValid) return;
        XrReferenceSpaceCreateInfo rs{XR_TYPE_REFERENCE_SPACE_CREATE_INFO};
        rs.referenceSpaceType = XR_REFERENCE_SPACE_TYPE_LOCAL;
        rs.poseInReferenceSpace = identityPose();
        rs.poseInReferenceSpace.position.y = head.pose.position.y - kLocalFloorEstimate;
        XrSpace shifted = XR_NULL_HANDLE;
        if (XR_FAILED(PS_XR(log, xrCreateReferenceSpace(session, &rs, &shifted)))) return;
        PS_XR(log, xrDestroySpace(floorSpace));
        floorSpace = shifted;
        floorEstimatePending = false;
    }

    float floatState(XrAction a, XrPath sub) {
        if (a == XR_NULL_HANDLE) return 0.0f;
        XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
        gi.action = a;
        gi.subactionPath = sub;
        XrActionStateFloat s{XR_TYPE_ACTION_STATE_FLOAT};
        if (XR_FAILED(PS_XR(log, xrGetActionStateFloat(session, &gi, &s))) || s.isActive != XR_TRUE) return 0.0f;
        return s.currentState;
    }

    bool boolState(XrAction a, XrPath sub) {
        if (a == XR_NULL_HANDLE) return false;
        XrActionStateGetInfo gi{XR_TYPE_ACTION_STATE_GET_INFO};
        gi.action = a;
        gi.subactionPath = sub;
        XrActionStateBoolean s{XR_TYPE_ACTION_STATE_BOOLEAN};
        if (XR_FAILED(PS_XR(log, xrGetActionStateBoolean(session, &gi, &s))) || s.isActive != XR_TRUE) return false;
        return s.currentState == XR_TRUE;
    }

    bool syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input) {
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
                if (XR_FAILED(PS_XR(log, locateHandJoints(handTrackers[h], &li, &locs))) || locs.isActive != XR_TRUE) continue;
                bool valid = true;
                constexpr XrSpaceLocationFlags need = XR_SPACE_LOCATION_POSITION_VALID_BIT | XR_SPACE_LOCATION_ORIENTATION_VALID_BIT;
                for (size_t j = 0; j < core::kHandJointCount; ++j) {
                    valid = valid && (joints[j].locationFlags & need) == need;
                    rig.hands[h].joints[j] = toTransform(joints[j].pose);
                }
                rig.hands[h].valid = valid;
            }
        }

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
            case CalibrateGesture::None: break;
            case CalibrateGesture::BothPrimary:
                input.calibrate = bothPrimary && !calibrateHeld;
                calibrateHeld = bothPrimary;
                break;
            case CalibrateGesture::BothTriggers:
                input.calibrate = bothTriggers && !calibrateHeld;
                calibrateHeld = bothTriggers;
                break;
            case CalibrateGesture::MenuClick: input.calibrate = anyMenuPressed; break;
        }
        return true;
    }

    const Views& locateViews(const FrameTiming& t) {
        views.valid = false;
        if (!running || session == XR_NULL_HANDLE || !t.valid) return views;
        XrViewLocateInfo li{XR_TYPE_VIEW_LOCATE_INFO};
        li.viewConfigurationType = kViewConfig;
        li.displayTime = t.predictedDisplayTime;
        li.space = floorSpace;
        XrViewState vs{XR_TYPE_VIEW_STATE};
        XrView xv[2]{{XR_TYPE_VIEW}, {XR_TYPE_VIEW}};
        uint32_t n = 0;
        if (XR_FAILED(PS_XR(log, xrLocateViews(session, &li, &vs, 2, &n, xv))) || n != 2) {
            checkLoss();
            return views;
        }
        constexpr XrViewStateFlags need = XR_VIEW_STATE_POSITION_VALID_BIT | XR_VIEW_STATE_ORIENTATION_VALID_BIT;
        views.valid = (vs.viewStateFlags & need) == need;
        views.positionTracked = (vs.viewStateFlags & XR_VIEW_STATE_POSITION_TRACKED_BIT) != 0;
        views.orientationTracked = (vs.viewStateFlags & XR_VIEW_STATE_ORIENTATION_TRACKED_BIT) != 0;
        for (int eye = 0; eye < 2; ++eye) {
            views.eyes[eye].pose = toTransform(xv[eye].pose);
            views.eyes[eye].fov = {xv[eye].fov.angleLeft, xv[eye].fov.angleRight, xv[eye].fov.angleUp, xv[eye].fov.angleDown};
        }
        return views;
    }

    int32_t acquireImage(int eye) {
        if (eye < 0 || eye > 1 || swapchainHandles[eye] == XR_NULL_HANDLE) return -1;
        XrSwapchainImageAcquireInfo ai{XR_TYPE_SWAPCHAIN_IMAGE_ACQUIRE_INFO};
        uint32_t index = 0;
        if (XR_FAILED(PS_XR(log, xrAcquireSwapchainImage(swapchainHandles[eye], &ai, &index)))) {
            checkLoss();
            return -1;
        }
        acquired[eye] = static_cast<int32_t>(index);
        return acquired[eye];
    }

    bool waitImage(int eye) {
        if (eye < 0 || eye > 1 || swapchainHandles[eye] == XR_NULL_HANDLE) return false;
        XrSwapchainImageWaitInfo wi{XR_TYPE_SWAPCHAIN_IMAGE_WAIT_INFO};
        wi.timeout = options.swapchainWaitTimeoutNs;
        const XrResult r = PS_XR(log, xrWaitSwapchainImage(swapchainHandles[eye], &wi));
        if (XR_FAILED(r)) checkLoss();
        return r == XR_SUCCESS;  // XR_TIMEOUT_EXPIRED is a success code but the image is not ready
    }

    bool releaseImage(int eye) {
        if (eye < 0 || eye > 1 || swapchainHandles[eye] == XR_NULL_HANDLE) return false;
        XrSwapchainImageReleaseInfo ri{XR_TYPE_SWAPCHAIN_IMAGE_RELEASE_INFO};
        if (XR_FAILED(PS_XR(log, xrReleaseSwapchainImage(swapchainHandles[eye], &ri)))) {
            checkLoss();
            return false;
        }
        return true;
    }

    bool endFrame(const Views* rendered) {
        if (!frameBegun || session == XR_NULL_HANDLE) return false;
        frameBegun = false;
        if (pacedByLayer) {
            ++stats.framesEnded;
            return true;
        }
        XrCompositionLayerProjectionView pv[2]{{XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW},
                                               {XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW}};
        XrCompositionLayerProjection layer{XR_TYPE_COMPOSITION_LAYER_PROJECTION};
        const XrCompositionLayerBaseHeader* layers[1] = {reinterpret_cast<const XrCompositionLayerBaseHeader*>(&layer)};
        XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
        ei.displayTime = runtimeDisplayTime;
        ei.environmentBlendMode = blendMode;
        ei.layerCount = 0;
        ei.layers = nullptr;
        if (rendered != nullptr && !sessionHeadless && swapchainHandles[0] != XR_NULL_HANDLE) {
            for (int eye = 0; eye < 2; ++eye) {
                pv[eye].pose = toPosef(rendered->eyes[eye].pose);
                const Fov& f = rendered->eyes[eye].fov;
                pv[eye].fov = {f.angleLeft, f.angleRight, f.angleUp, f.angleDown};
                pv[eye].subImage.swapchain = swapchainHandles[eye];
                pv[eye].subImage.imageRect.offset = {0, 0};
                pv[eye].subImage.imageRect.extent = {static_cast<int32_t>(swapchains[eye].width),
                                                     static_cast<int32_t>(swapchains[eye].height)};
                pv[eye].subImage.imageArrayIndex = 0;
            }
            layer.space = floorSpace;
            layer.viewCount = 2;
            layer.views = pv;
            ei.layerCount = 1;
            ei.layers = layers;
        }
        if (XR_FAILED(PS_XR(log, xrEndFrame(session, &ei)))) {
            checkLoss();
            return false;
        }
        ++stats.framesEnded;
        return true;
    }
};

// ------------------------------------------------------------------------- Context

Context::Context(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Context::~Context() = default;

core::Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    core::Status s = impl->createInstance();
    if (!s) return s;
    return std::unique_ptr<Context>(new Context(std::move(impl)));
}

const std::string& Context::runtimeName() const { return impl_->runtimeName; }
const std::string& Context::runtimeManifest() const { return impl_->manifest; }
const std::string& Context::systemName() const { return impl_->systemName; }
const std::vector<std::string>& Context::enabledExtensions() const { return impl_->extensions; }
bool Context::extensionEnabled(const char* name) const { return impl_->hasExtension(name); }
GraphicsApi Context::graphicsApi() const { return impl_->api; }
uint32_t Context::recommendedWidth() const { return impl_->recommendedWidth; }
uint32_t Context::recommendedHeight() const { return impl_->recommendedHeight; }
const char* Context::floorSpaceKind() const { return impl_->floorKind; }
const char* Context::hostClockMissing() const { return impl_->hostClockMissing(); }
bool Context::xrTimeToHostNs(int64_t xrTime, int64_t& hostNs) { return impl_->xrTimeToHostNs(xrTime, hostNs); }
bool Context::hostNsToXrTime(int64_t hostNs, int64_t& xrTime) { return impl_->hostNsToXrTime(hostNs, xrTime); }
const char* Context::trackersMissing() const { return impl_->trackersMissing(); }
const char* Context::handTrackingMissing() const { return impl_->handTrackingMissing(); }
bool Context::pacedByLayer() const { return impl_->pacedByLayer; }

core::Result<VulkanRequirements> Context::vulkanRequirements() { return impl_->vulkanRequirements(); }
core::Status Context::createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* instance) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Status::error("createVulkanInstance: no OpenXR instance with a Vulkan extension");
    return impl_->createVulkanInstance(info, instance);
}
core::Result<VkPhysicalDevice> Context::physicalDevice(VkInstance instance) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Result<VkPhysicalDevice>::failure("physicalDevice: no OpenXR instance with a Vulkan extension");
    return impl_->physicalDevice(instance);
}
core::Status Context::createVulkanDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo& info, VkDevice* device) {
    if (impl_->instance == XR_NULL_HANDLE || impl_->api == GraphicsApi::Headless)
        return core::Status::error("createVulkanDevice: no OpenXR instance with a Vulkan extension");
    return impl_->createVulkanDevice(pd, info, device);
}

core::Status Context::beginSession(const VulkanBinding& binding) {
    if (impl_->session != XR_NULL_HANDLE) return core::Status::error("beginSession: a session exists already");
    if (impl_->api != GraphicsApi::VulkanEnable2 && impl_->api != GraphicsApi::VulkanEnable)
        return core::Status::error("beginSession: the context was created headless; use beginHeadlessSession()");
    if (binding.instance == VK_NULL_HANDLE || binding.physicalDevice == VK_NULL_HANDLE || binding.device == VK_NULL_HANDLE)
        return core::Status::error("beginSession: the Vulkan binding has a null instance, physical device or device");
    impl_->binding = binding;
    impl_->sessionHeadless = false;
    impl_->sessionWanted = true;
    core::Status s = impl_->createSession();
    if (!s) {
        impl_->destroySession();
        impl_->sessionWanted = false;
    }
    return s;
}

core::Status Context::beginHeadlessSession() {
    if (impl_->session != XR_NULL_HANDLE) return core::Status::error("beginHeadlessSession: a session exists already");
    if (impl_->api != GraphicsApi::Headless)
        return core::Status::error("beginHeadlessSession: create the context with ContextOptions::headless = true");
    impl_->sessionHeadless = true;
    impl_->sessionWanted = true;
    core::Status s = impl_->createSession();
    if (!s) {
        impl_->destroySession();
        impl_->sessionWanted = false;
    }
    return s;
}

PollResult Context::pollEvents() {
    PollResult r = impl_->pollEvents();
    impl_->stats.failedCalls = impl_->log.failures;
    return r;
}
SessionState Context::state() const { return impl_->state; }
bool Context::isRunning() const { return impl_->running && impl_->session != XR_NULL_HANDLE && !impl_->lost; }
bool Context::requestExit() { return impl_->requestExit(); }

FrameTiming Context::waitFrame() { return impl_->waitFrame(); }
bool Context::beginFrame() { return impl_->beginFrame(); }
bool Context::syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input) { return impl_->syncInput(t, rig, input); }
const Views& Context::locateViews(const FrameTiming& t) { return impl_->locateViews(t); }
const std::array<SwapchainImages, 2>& Context::swapchains() const { return impl_->swapchains; }
uint32_t Context::swapchainGeneration() const { return impl_->swapchainGeneration; }
int32_t Context::acquireImage(int eye) { return impl_->acquireImage(eye); }
bool Context::waitImage(int eye) { return impl_->waitImage(eye); }
bool Context::releaseImage(int eye) { return impl_->releaseImage(eye); }
bool Context::endFrame(const Views* rendered) { return impl_->endFrame(rendered); }

const CallRecord& Context::lastError() const { return impl_->log.lastFailure; }
std::string Context::lastErrorMessage() const {
    if (!impl_->recoveryError.empty() && impl_->lost) return impl_->recoveryError;
    if (impl_->log.lastFailure.call == nullptr) return {};
    return describe(impl_->log.lastFailure);
}
const ContextStats& Context::stats() const {
    impl_->stats.failedCalls = impl_->log.failures;
    return impl_->stats;
}

}  // namespace posesynth::xr
