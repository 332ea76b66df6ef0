#pragma once
// xr::Context: one OpenXR instance + system + session, its binds and its swapchains, with the
// whole session lifecycle (state changes, exit requests, instance loss and recovery) handled
// inside. OpenXR types never appear here; the graphics seam uses plain Vulkan types.
//
// Frame loop (see xr/README.md for the full sketch):
//   auto ctx = xr::Context::create(options);            // instance, system, actions
//   ctx->beginSession(vulkanBinding) / beginHeadlessSession();
//   while (true) {
//       const xr::PollResult ev = ctx->pollEvents();    // state machine, recovery
//       if (ev.exitRequested) break;
//       if (!ctx->isRunning()) { sleep a little; continue; }
//       const xr::FrameTiming t = ctx->waitFrame();
//       ctx->beginFrame();
//       ctx->syncInput(t, rig, input);                  // binds at t.predictedDisplayTime
//       if (t.shouldRender) { views = ctx->locateViews(t); render each eye into
//           acquireImage/waitImage/releaseImage; ctx->endFrame(&views); } else ctx->endFrame(nullptr);
//   }
//
// Every method is single-threaded. Per-frame methods (pollEvents without a state change,
// waitFrame, beginFrame, syncInput, locateViews, acquire/wait/releaseImage, endFrame) neither
// allocate nor throw; failures are reported by return value and lastError().

#include "posesynth/core/result.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/xr/binds.hpp"
#include "posesynth/xr/views.hpp"

#include <vulkan/vulkan.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace posesynth::xr {

// The session's lifecycle state (XrSessionState), plus Lost while the layer is recreating the
// instance after a loss.
enum class SessionState : uint8_t {
    Unknown = 0,
    Idle,
    Ready,
    Synchronized,
    Visible,
    Focused,
    Stopping,
    LossPending,
    Exiting,
    Lost,  // instance lost: torn down, retrying xrCreateInstance with backoff
};
const char* stateName(SessionState state);

// One failed OpenXR call, as the check macro recorded it (string literals: no allocation).
struct CallRecord {
    const char* call = nullptr;  // the call's source text
    int32_t result = 0;          // the XrResult value
    const char* resultName = "";
    const char* file = "";
    int line = 0;
};
std::string describe(const CallRecord& record);

enum class GraphicsApi : uint8_t { None = 0, VulkanEnable2, VulkanEnable, Headless };

// The floor-level space every bind and view is located in.
enum class FloorSpace : uint8_t {
    Auto = 0,       // LOCAL_FLOOR if offered, else STAGE, else LocalEstimate
    LocalFloor,     // XR_EXT_local_floor (falls back like Auto when absent)
    Stage,          // STAGE (falls back to LocalEstimate when absent)
    LocalEstimate,  // LOCAL, shifted so the floor is 1.6 m below the first located head pose
};

struct ContextOptions {
    std::string applicationName = "PoseSynth";
    bool headless = false;            // no graphics: needs XR_MND_headless, no swapchains, frames end with no layers
    bool preferVulkanEnable2 = true;  // false: XR_KHR_vulkan_enable (v1) when the runtime offers it
    FloorSpace floorSpace = FloorSpace::Auto;
    BindConfig binds;
    // Swapchain formats in order of preference; the first the runtime offers wins, else the
    // runtime's first. SRGB first: the renderer writes linear colour.
    std::vector<VkFormat> swapchainFormats{VK_FORMAT_R8G8B8A8_SRGB, VK_FORMAT_B8G8R8A8_SRGB, VK_FORMAT_R8G8B8A8_UNORM,
                                           VK_FORMAT_B8G8R8A8_UNORM};
    // After an instance loss: first retry after this delay, doubling up to the maximum; give up
    // (PollResult::failed) after recoveryGiveUpMs (0 = never).
    int recoveryInitialDelayMs = 20;
    int recoveryMaxDelayMs = 1000;
    int recoveryGiveUpMs = 0;
    int64_t swapchainWaitTimeoutNs = 1'000'000'000;  // xrWaitSwapchainImage never blocks for longer
    // XrApplicationInfo::engineName of every instance this context creates (recoveries too; at
    // most 127 bytes). The simulated runtime finds the settings an app registered with it by the
    // token the name carries (posesynth/xrsim/instance_settings.hpp, InstanceSettings::engineName).
    std::string engineName = "PoseSynth";
};

// Vulkan requirements of the runtime (xrGetVulkanGraphicsRequirements[2]KHR).
struct VulkanRequirements {
    GraphicsApi api = GraphicsApi::None;
    uint32_t minApiVersion = 0;  // VK_MAKE_API_VERSION encoding
    uint32_t maxApiVersion = 0;
    // XR_KHR_vulkan_enable (v1) only: extensions the app must enable itself.
    std::vector<std::string> instanceExtensions;
    std::vector<std::string> deviceExtensions;
};

// What beginSession needs from the renderer's Vulkan setup.
struct VulkanBinding {
    VkInstance instance = VK_NULL_HANDLE;
    VkPhysicalDevice physicalDevice = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    uint32_t queueFamilyIndex = 0;
    uint32_t queueIndex = 0;
};

struct FrameTiming {
    bool shouldRender = false;
    int64_t predictedDisplayTime = 0;  // ns, the runtime's clock (XrTime); the time every pose is located at
    double predictedDisplayTimeSeconds = 0.0;
    int64_t predictedDisplayPeriod = 0;  // ns
    bool timeFromClock =
        false;           // the runtime answered 0: time = CLOCK_MONOTONIC now + period (XR_KHR_convert_timespec_time)
    bool valid = false;  // xrWaitFrame succeeded
    // The predicted display time on the host's CLOCK_MONOTONIC (ns), converted with
    // XR_KHR_convert_timespec_time: XrTime has its own epoch on some runtimes (Monado counts from
    // instance start; monado-service adds an offset), so only this value can be compared with
    // clock_gettime(CLOCK_MONOTONIC). Valid only when the runtime offers the extension and predicted
    // a display time itself; otherwise hostTimeMissing says why (a string literal).
    int64_t predictedDisplayHostNs = 0;
    bool hostTimeValid = false;
    const char* hostTimeMissing = "no frame";
};

// One eye's swapchain. Images are in VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL when acquired and
// must be handed back in that layout.
struct SwapchainImages {
    VkFormat format = VK_FORMAT_UNDEFINED;
    uint32_t width = 0;
    uint32_t height = 0;
    uint32_t sampleCount = 1;
    std::vector<VkImage> images;
};

struct PollResult {
    SessionState state = SessionState::Unknown;
    bool stateChanged = false;
    // Every state entered during this call, in order (several events can arrive in one poll).
    std::array<SessionState, 12> transitions{};
    uint8_t transitionCount = 0;
    bool exitRequested = false;  // EXITING reached (or recovery gave up): leave the frame loop
    bool lost = false;           // the instance is lost and being recreated
    bool recovered = false;      // the instance and session were recreated in this call: swapchains changed
    bool failed = false;         // recovery gave up, or a session could not be created; see lastErrorMessage()
    bool interactionProfileChanged = false;
    uint32_t eventsLost = 0;  // XrEventDataEventsLost counts
};

// Counters for tests and diagnostics.
struct ContextStats {
    uint64_t framesBegun = 0;
    uint64_t framesEnded = 0;
    uint64_t instancesCreated = 0;
    uint64_t losses = 0;
    uint64_t failedCalls = 0;
    uint64_t recoveryAttempts = 0;
    uint64_t graphicsRebuilds = 0;  // Vulkan bindings rebuilt through a new instance (setGraphicsRebuild)
};

class Context {
public:
    // Creates the instance (API 1.0.0) with the available extensions, gets the HMD system and
    // creates the action set. XR_ERROR_RUNTIME_UNAVAILABLE / RUNTIME_FAILURE / no runtime: the
    // error names the runtime manifest tried and how to choose another.
    static core::Result<std::unique_ptr<Context>> create(const ContextOptions& options);
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    // --- what was found
    const std::string& runtimeName() const;      // XrInstanceProperties::runtimeName
    const std::string& runtimeManifest() const;  // the manifest the loader was pointed at, if known
    const std::string& systemName() const;
    const std::vector<std::string>& enabledExtensions() const;
    bool extensionEnabled(const char* name) const;
    GraphicsApi graphicsApi() const;
    // Recommended per-eye image size (XrViewConfigurationView), 0 before the system is known.
    uint32_t recommendedWidth() const;
    uint32_t recommendedHeight() const;
    // "LOCAL_FLOOR", "STAGE" or "LOCAL-1.6m" once a session exists ("none" before beginSession).
    const char* floorSpaceKind() const;
    // Whether XrTime can be converted to and from the host's CLOCK_MONOTONIC
    // (XR_KHR_convert_timespec_time enabled); nullptr when it can, else the reason (a string literal).
    const char* hostClockMissing() const;
    // XrTime <-> CLOCK_MONOTONIC ns; false when the extension is missing or the runtime refuses the time.
    // No allocation: usable per frame.
    bool xrTimeToHostNs(int64_t xrTime, int64_t& hostNs);
    bool hostNsToXrTime(int64_t hostNs, int64_t& xrTime);
    // Why the Vive tracker roles or the hand joints of the BindConfig cannot be bound on this
    // runtime (string literals), nullptr when they can or were not asked for.
    const char* trackersMissing() const;
    const char* handTrackingMissing() const;
    // True while a headless session runs on a runtime without a frame loop (its xrWaitFrame answers
    // predictedDisplayTime = 0, as Monado without a compositor does): the layer then paces frames on
    // the host clock at the display period (90 Hz when the runtime gives none), predicts the display
    // time as now + one period through XR_KHR_convert_timespec_time, and beginFrame/endFrame no
    // longer call xrBeginFrame/xrEndFrame (that runtime answers them XR_ERROR_CALL_ORDER_INVALID).
    bool pacedByLayer() const;

    // --- graphics seam (XR_KHR_vulkan_enable2; v1 fallback merges the required extensions)
    core::Result<VulkanRequirements> vulkanRequirements();
    core::Status createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* instance);
    core::Result<VkPhysicalDevice> physicalDevice(VkInstance instance);
    core::Status createVulkanDevice(VkPhysicalDevice physicalDevice, const VkDeviceCreateInfo& info, VkDevice* device);

    // --- session
    core::Status beginSession(const VulkanBinding& binding);  // creates the session, spaces, swapchains
    core::Status beginHeadlessSession();                      // needs XR_MND_headless (ContextOptions::headless)
    // Recovery from a runtime loss makes a new XrInstance, and a real runtime (Monado) accepts from
    // it only the Vulkan instance and device that it made itself: xrGetVulkanGraphicsDevice2KHR
    // for the old VkInstance fails XR_ERROR_VALIDATION_FAILURE. So, with a Vulkan session,
    // pollEvents calls this hook on the new instance, before the new session: the app rebuilds its
    // Vulkan instance and device through createVulkanInstance / physicalDevice /
    // createVulkanDevice (the hooks render::Context takes) with every device-level object, and
    // returns the new binding. Without a hook the old binding is offered again (only a lenient
    // runtime accepts it). A failure ends the recovery (PollResult::failed) with the hook's message.
    using GraphicsRebuild = std::function<core::Result<VulkanBinding>()>;
    void setGraphicsRebuild(GraphicsRebuild rebuild);

    // Handles every pending event (state changes: READY -> xrBeginSession, STOPPING -> xrEndSession,
    // LOSS_PENDING / instance loss -> tear down and recreate; EXITING), and drives recovery.
    PollResult pollEvents();
    SessionState state() const;
    bool isRunning() const;  // xrBeginSession done and not yet ended: call waitFrame/beginFrame/endFrame
    bool requestExit();      // xrRequestExitSession; the session then goes STOPPING .. EXITING

    // --- frame
    FrameTiming waitFrame();
    bool beginFrame();
    // xrSyncActions (active set) then every bind at t.predictedDisplayTime into the rig, in the
    // floor-level space; inputs into rig.controllers and `input`. Unlocated binds are left with
    // their validity flags false.
    bool syncInput(const FrameTiming& t, core::Rig& rig, FrameInput& input);
    const Views& locateViews(const FrameTiming& t);
    const std::array<SwapchainImages, 2>& swapchains() const;
    uint32_t swapchainGeneration() const;  // changes when swapchains are recreated (after recovery)
    int32_t acquireImage(int eye);         // the image index, -1 on failure
    bool waitImage(int eye);
    bool releaseImage(int eye);
    // Submits the projection layer made of `rendered` (both eyes' current images), or no layers when
    // rendered == nullptr (always for headless sessions or when !shouldRender).
    bool endFrame(const Views* rendered);

    // --- errors
    const CallRecord& lastError() const;
    std::string lastErrorMessage() const;  // empty if nothing failed; allocates: for the error path
    const ContextStats& stats() const;

    struct Impl;

private:
    explicit Context(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace posesynth::xr
