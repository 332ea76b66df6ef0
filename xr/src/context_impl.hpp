#pragma once
// Internal to xr/src: Context::Impl, the state behind xr::Context, and the helpers its parts share.
// The implementation is split by concern, one file each:
//   context_instance.cpp  instance, extensions, system, host-clock conversion, what the runtime lacks
//   context_actions.cpp   action set, actions, the suggested bindings (one table), syncInput
//   context_graphics.cpp  the Vulkan seam, swapchains and their images
//   context_session.cpp   session creation, the state machine, loss and recovery
//   context_frame.cpp     waitFrame / beginFrame / endFrame, locating spaces and views
//   context.cpp           the public xr::Context, forwarding to Impl

#include "check.hpp"
#include "posesynth/xr/context.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

// OpenXR structs are written `XrFoo foo{XR_TYPE_FOO}`: the type tag, every other member zero
// (the spec's own idiom), which -Wextra's missing-field-initializers would flag on every struct.
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

namespace posesynth::xr {

using Clock = std::chrono::steady_clock;

inline constexpr XrViewConfigurationType kViewConfig = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO;

inline core::Transform toTransform(const XrPosef& p) {
    // OpenXR and our world frame share axes (right-handed, +Y up, metres).
    return {core::Vec3(p.position.x, p.position.y, p.position.z),
            core::Quat(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)};
}

inline XrPosef toPosef(const core::Transform& t) {
    XrPosef p{};
    p.orientation = {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w};
    p.position = {t.position.x, t.position.y, t.position.z};
    return p;
}

inline XrPosef identityPose() {
    XrPosef p{};
    p.orientation.w = 1.0f;
    return p;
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
    GraphicsRebuild rebuildGraphics;  // setGraphicsRebuild: the app's Vulkan rebuild for a recovery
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
    bool pacedByLayer = false;    // headless session on a runtime without a frame loop (see context.hpp)
    int64_t nextPacedSlotNs = 0;  // CLOCK_MONOTONIC time of the next layer-paced frame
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

    std::string unavailableMessage(const char* call, XrResult r) const;

    core::Status createInstance();
    core::Status chooseExtensions();       // createInstance's steps
    void loadExtensionFunctions();
    core::Status readSystem();

    XrPath path(const char* text);

    XrAction createAction(const char* name, const char* localized, XrActionType type, uint32_t subactionCount,
                          const XrPath* subactions);

    core::Status createActions();

    void suggestBindings();

    void destroyInstance();

    // ---------------------------------------------------------------- graphics seam

    core::Result<VulkanRequirements> vulkanRequirements();

    core::Status ensureRequirements();

    core::Status createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* out);

    core::Result<VkPhysicalDevice> physicalDevice(VkInstance vk);

    core::Status createVulkanDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo& info, VkDevice* out);

    // ---------------------------------------------------------------- session

    core::Status createSession();

    core::Status createSwapchains();

    void destroySession();

    // ---------------------------------------------------------------- lifecycle

    void markLost(PollResult* r = nullptr);

    core::Status rebuildBinding();
    void tryRecover(PollResult& r);

    void handleState(XrSessionState s, PollResult& r);

    void updateProfiles();

    PollResult pollEvents();

    bool requestExit();

    // ---------------------------------------------------------------- frame

    void checkLoss();

    FrameTiming waitFrame();

    static int64_t hostNowNs();

    const char* hostClockMissing() const;

    bool xrTimeToHostNs(XrTime time, int64_t& hostNs);

    bool hostNsToXrTime(int64_t hostNs, XrTime& time);

    const char* trackersMissing() const;

    const char* handTrackingMissing() const;

    bool beginFrame();

    core::TrackedPose locate(XrSpace space, XrTime time);

    void estimateFloor(XrTime time);

    float floatState(XrAction a, XrPath sub);

    bool boolState(XrAction a, XrPath sub);

    bool syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input);
    void locateBinds(core::Rig& rig, XrTime time);  // syncInput's steps
    void locateHands(core::Rig& rig, XrTime time);
    void readControllers(core::Rig& rig, FrameInput& input);

    const Views& locateViews(const FrameTiming& t);

    int32_t acquireImage(int eye);

    bool waitImage(int eye);

    bool releaseImage(int eye);

    bool endFrame(const Views* rendered);
};

}  // namespace posesynth::xr
