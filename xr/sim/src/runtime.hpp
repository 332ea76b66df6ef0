#pragma once
// Internal state of the simulated OpenXR runtime. Every handle the runtime hands out is an id in one
// registry (type-tagged), so an unknown or stale handle is answered with XR_ERROR_HANDLE_INVALID and
// never dereferenced. One mutex guards all state; xrWaitFrame sleeps outside it.

#include "motion.hpp"
#include "settings.hpp"

#include <time.h>
#include <vulkan/vulkan.h>
#define XR_USE_GRAPHICS_API_VULKAN
#define XR_USE_TIMESPEC
#include <openxr/openxr.h>
#include <openxr/openxr_platform.h>

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace posesynth::xrsim {

inline constexpr XrReferenceSpaceType kReferenceSpaceLocalFloor = static_cast<XrReferenceSpaceType>(1000426000);
inline constexpr const char* kLocalFloorExtension = "XR_EXT_local_floor";
inline constexpr XrSystemId kSystemId = 1;
inline constexpr uint32_t kMaxLayers = 16;
inline constexpr uint32_t kSwapchainImageCount = 3;
inline constexpr size_t kEventCapacity = 64;

enum class Ext : uint8_t {
    VulkanEnable2,
    VulkanEnable,
    Headless,
    ConvertTimespec,
    ViveTracker,
    HandTracking,
    LocalFloor,
    CompositionLayerDepth,
    Count
};

enum class Kind : uint8_t { Instance = 1, Session, Space, Swapchain, ActionSet, Action, HandTracker };

struct Object {
    Kind kind;
    uint64_t id = 0;
    explicit Object(Kind k) : kind(k) {}
    virtual ~Object() = default;
};

struct Instance;
struct Session;
struct Action;

struct ActionState {
    float value = 0.0f;  // bool: 0/1, float: value
    float x = 0.0f, y = 0.0f;
    bool active = false;
    bool changed = false;
    XrTime lastChange = 0;
};

struct Binding {
    XrPath profile = XR_NULL_PATH;
    XrPath path = XR_NULL_PATH;
    int topLevel = -1;  // index into Instance::topLevelPaths
    int source = -1;    // InputSource id (see actions.cpp)
};

struct ActionSet final : Object {
    ActionSet() : Object(Kind::ActionSet) {}
    Instance* instance = nullptr;
    std::string name, localizedName;
    uint32_t priority = 0;
    bool attached = false;
    std::vector<Action*> actions;
};

struct Action final : Object {
    Action() : Object(Kind::Action) {}
    ActionSet* set = nullptr;
    std::string name, localizedName;
    XrActionType type = XR_ACTION_TYPE_BOOLEAN_INPUT;
    std::vector<XrPath> subactions;
    std::vector<Binding> bindings;    // suggested, all profiles
    std::vector<ActionState> states;  // [0]: any subaction, [1 + i]: subactions[i]
};

struct Space final : Object {
    Space() : Object(Kind::Space) {}
    Session* session = nullptr;
    bool isAction = false;
    XrReferenceSpaceType reference = XR_REFERENCE_SPACE_TYPE_STAGE;
    Action* action = nullptr;
    XrPath subaction = XR_NULL_PATH;
    core::Transform offset;
};

struct Swapchain final : Object {
    Swapchain() : Object(Kind::Swapchain) {}
    Session* session = nullptr;
    XrSwapchainCreateInfo info{};
    bool depth = false;
    std::array<VkImage, kSwapchainImageCount> images{};
    std::array<VkDeviceMemory, kSwapchainImageCount> memory{};
    // Acquire order FIFO
    std::array<uint32_t, kSwapchainImageCount> acquired{};
    uint32_t acquiredCount = 0;
    int waited = -1;        // acquired and waited, not yet released
    int lastReleased = -1;  // what a layer shows
    // capture staging
    VkBuffer staging = VK_NULL_HANDLE;
    VkDeviceMemory stagingMemory = VK_NULL_HANDLE;
    VkDeviceSize stagingSize = 0;
};

struct HandTracker final : Object {
    HandTracker() : Object(Kind::HandTracker) {}
    Session* session = nullptr;
    int hand = 0;
};

// The Vulkan functions the runtime uses, loaded through the app's vkGetInstanceProcAddr.
struct VulkanFns {
    PFN_vkGetInstanceProcAddr getInstanceProcAddr = nullptr;
    PFN_vkGetDeviceProcAddr getDeviceProcAddr = nullptr;
    PFN_vkGetPhysicalDeviceMemoryProperties getMemoryProperties = nullptr;
    PFN_vkGetDeviceQueue getDeviceQueue = nullptr;
    PFN_vkCreateImage createImage = nullptr;
    PFN_vkDestroyImage destroyImage = nullptr;
    PFN_vkGetImageMemoryRequirements imageRequirements = nullptr;
    PFN_vkAllocateMemory allocateMemory = nullptr;
    PFN_vkFreeMemory freeMemory = nullptr;
    PFN_vkBindImageMemory bindImageMemory = nullptr;
    PFN_vkCreateBuffer createBuffer = nullptr;
    PFN_vkDestroyBuffer destroyBuffer = nullptr;
    PFN_vkGetBufferMemoryRequirements bufferRequirements = nullptr;
    PFN_vkBindBufferMemory bindBufferMemory = nullptr;
    PFN_vkMapMemory mapMemory = nullptr;
    PFN_vkUnmapMemory unmapMemory = nullptr;
    PFN_vkCreateCommandPool createCommandPool = nullptr;
    PFN_vkDestroyCommandPool destroyCommandPool = nullptr;
    PFN_vkAllocateCommandBuffers allocateCommandBuffers = nullptr;
    PFN_vkBeginCommandBuffer beginCommandBuffer = nullptr;
    PFN_vkEndCommandBuffer endCommandBuffer = nullptr;
    PFN_vkResetCommandBuffer resetCommandBuffer = nullptr;
    PFN_vkCmdPipelineBarrier cmdPipelineBarrier = nullptr;
    PFN_vkCmdCopyImageToBuffer cmdCopyImageToBuffer = nullptr;
    PFN_vkQueueSubmit queueSubmit = nullptr;
    PFN_vkCreateFence createFence = nullptr;
    PFN_vkDestroyFence destroyFence = nullptr;
    PFN_vkWaitForFences waitForFences = nullptr;
    PFN_vkResetFences resetFences = nullptr;
    PFN_vkDeviceWaitIdle deviceWaitIdle = nullptr;
};

struct VulkanBinding {
    bool valid = false;
    VkInstance instance = VK_NULL_HANDLE;
    VkPhysicalDevice physicalDevice = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    uint32_t queueFamily = 0, queueIndex = 0;
    VkQueue queue = VK_NULL_HANDLE;
    VkCommandPool pool = VK_NULL_HANDLE;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VkFence fence = VK_NULL_HANDLE;
    VkFence paceFence = VK_NULL_HANDLE;  // signalled when the GPU has done an ended frame (pacing.cpp)
    VulkanFns fn;
};

// Just-in-time frame pacing in real time (pacing.cpp, README "Frame pacing"): the app's measured
// frame times (xrWaitFrame's return to its GPU work done, or to xrEndFrame without Vulkan).
inline constexpr size_t kPaceHistory = 16;
inline constexpr XrTime kPaceMarginNs = 1'000'000;
struct Pacing {
    std::array<XrTime, kPaceHistory> frameNs{};
    size_t count = 0, next = 0;
    // Times on the monotonicNow() clock.
    XrTime lastWake = 0;      // when the latest xrWaitFrame returned
    XrTime beganWake = 0;     // the wake of the frame begun (xrBeginFrame)
    bool gpuPending = false;  // paceFence submitted at xrEndFrame, not yet seen signalled
    XrTime gpuWake = 0;       // the wake of the frame it marks
};

struct Session final : Object {
    Session() : Object(Kind::Session) {}
    Instance* instance = nullptr;
    bool headless = false;
    bool noFrameLoop = false;  // headless with Settings::headlessFrames == None
    XrSessionState state = XR_SESSION_STATE_UNKNOWN;
    bool running = false;
    bool exitRequested = false;
    uint64_t waitCount = 0;     // xrWaitFrame calls
    uint64_t waitsPending = 0;  // waited frames not yet begun
    bool frameBegun = false;
    uint64_t endCount = 0;  // frames ended
    XrTime lastPredicted = 0;
    XrTime pacedSlot = 0;
    Pacing pacing;
    bool actionSetsAttached = false;
    bool profilesChosen = false;
    // Per top-level path: hands, tracker roles, head, gamepad (Instance::topLevelPaths).
    XrPath currentProfile[4 + core::kTrackerSiteCount] = {};
    std::vector<ActionSet*> attachedSets;
    VulkanBinding vk;
    std::vector<Space*> spaces;
    std::vector<Swapchain*> swapchains;
    std::vector<HandTracker*> handTrackers;
};

struct Event {
    XrEventDataBuffer data;
};

struct Instance final : Object {
    Instance() : Object(Kind::Instance) {}
    Settings settings;
    MotionSource motion;
    std::array<bool, static_cast<size_t>(Ext::Count)> ext{};
    XrTime t0 = 0;          // XrTime at xrCreateInstance
    XrTime clockShift = 0;  // XrTime = CLOCK_MONOTONIC + clockShift (0 unless Settings::clock is Offset)
    XrTime period = 11111111;
    // Seconds taken off every motion time: a recorded motion (recorded_motion.hpp) starts at the
    // first xrWaitFrame's predicted display time, as the recording started at its first frame.
    double motionShift = 0.0;
    bool motionFromFirstFrame = false;
    uint64_t waitCount = 0;  // xrWaitFrame calls over all sessions: fixed-step times, injections
    std::string appName;
    bool lost = false;
    bool lossPending = false;  // lost once the app has polled XrEventDataInstanceLossPending
    bool requirementsQueried = false;
    std::array<Event, kEventCapacity> events{};
    size_t eventHead = 0, eventCount = 0;
    std::vector<std::string> paths;  // XrPath p -> paths[p - 1]
    std::unordered_map<std::string, XrPath> pathIds;
    Session* session = nullptr;
    std::vector<ActionSet*> actionSets;
    // Suggested bindings per profile (profile path -> bindings), kept in Action::bindings too.
    std::vector<XrPath> suggestedProfiles;
    std::vector<XrViveTrackerPathsHTCX> trackerPaths;
    std::array<XrPath, 4 + core::kTrackerSiteCount>
        topLevelPaths{};  // interned at creation: hands, tracker roles, head, gamepad
    PFN_vkGetInstanceProcAddr appVkGetInstanceProcAddr = nullptr;  // from xrCreateVulkanInstanceKHR
    VkInstance appVkInstance = VK_NULL_HANDLE;  // from xrCreateVulkanInstanceKHR / xrGetVulkanGraphicsDevice2KHR
    // The call order a real runtime enforces (Monado does), per XrInstance: the VkInstance made by
    // xrCreateVulkanInstanceKHR on this instance, the physical device xrGetVulkanGraphicsDevice(2)KHR
    // chose for it, the VkDevice made by xrCreateVulkanDeviceKHR. Handles of another XrInstance (one
    // lost and recreated) are refused with XR_ERROR_VALIDATION_FAILURE.
    VkInstance enable2Instance = VK_NULL_HANDLE;
    VkPhysicalDevice chosenPhysicalDevice = VK_NULL_HANDLE;
    VkDevice enable2Device = VK_NULL_HANDLE;
};

// ---- global state ----
struct Runtime {
    std::recursive_mutex mutex;
    std::unordered_map<uint64_t, std::unique_ptr<Object>> objects;
    uint64_t nextId = 0x5100;
    XrTime unavailableUntil = 0;  // monotonic ns
    // Settings blocks applications registered (posesynth/xrsim/instance_settings.hpp), by token.
    std::unordered_map<uint64_t, std::vector<SettingText>> appSettings;
};
Runtime& runtime();

// The settings an engine name names by its registered token (app_settings.cpp); none when it names
// none, and none with one log line when its token is not registered (a foreign or stale name).
std::vector<SettingText> registeredAppSettings(std::string_view engineName);

XrTime monotonicNow();
inline XrTime runtimeNow(const Instance& inst) {
    return monotonicNow() + inst.clockShift;
}  // the instance's XrTime now

template <class T>
T* lookup(uint64_t id, Kind kind) {
    auto& objs = runtime().objects;
    auto it = objs.find(id);
    if (it == objs.end() || it->second->kind != kind) return nullptr;
    return static_cast<T*>(it->second.get());
}
template <class T, class H>
T* lookupHandle(H handle, Kind kind) {
    return lookup<T>(reinterpret_cast<uint64_t>(handle), kind);
}
template <class T>
T* create(Kind kind) {
    auto obj = std::make_unique<T>();
    (void)kind;
    obj->id = runtime().nextId++;
    T* raw = obj.get();
    runtime().objects.emplace(raw->id, std::move(obj));
    return raw;
}
template <class H>
H toHandle(const Object* o) {
    return reinterpret_cast<H>(o->id);
}
void destroyObject(Object* o);

// ---- helpers ----
void pushEvent(Instance& inst, const void* event, size_t size);
void setSessionState(Session& s, XrSessionState state);
XrPath internPath(Instance& inst, const std::string& path);
const std::string* pathString(const Instance& inst, XrPath path);
double motionTime(const Instance& inst, XrTime t);
// Pose of a space in STAGE at time t; false if not locatable.
bool spacePose(const Space& space, XrTime t, core::Transform& out, bool& tracked);
core::Transform devicePose(const Instance& inst, core::BindPoint d, double t, bool& tracked, bool& present);

inline XrPosef toXr(const core::Transform& t) {
    return {{t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w}, {t.position.x, t.position.y, t.position.z}};
}
inline core::Transform fromXr(const XrPosef& p) {
    return {{p.position.x, p.position.y, p.position.z},
            core::Quat{p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z}};
}
bool validPose(const XrPosef& p);

// Instance state check for instance-level functions: handle, loss.
XrResult checkInstance(XrInstance handle, Instance*& out);
XrResult checkSession(XrSession handle, Session*& out);

// ---- entry points implemented across files ----
PFN_xrVoidFunction lookupFunction(const Instance* inst, const char* name, bool& needsExtension, Ext& ext);

// actions.cpp
void syncInputProfiles(Session& s);
int topLevelIndex(const Instance& inst, XrPath path);  // -1 unknown; does not allocate
void internTopLevelPaths(Instance& inst);
void destroySessionObjects(Session& s);

// vulkan.cpp
void destroySwapchainResources(Swapchain& sc);
void destroyVulkanBinding(Session& s);
// Pacing (pacing.cpp): how long before a display time xrWaitFrame wakes the app; the frame-time
// samples taken at xrEndFrame and while the next xrWaitFrame sleeps.
XrTime paceLead(const Session& s, XrTime period);
void paceFrameEnded(Session& s, XrTime now);
// Waits (the caller has released the runtime lock) for the GPU mark of the last ended frame, at
// most until `until` (monotonicNow clock); returns when it signalled, or 0 if it has not.
XrTime paceWaitGpu(const VulkanBinding& vk, XrTime until);
void paceRecord(Session& s, XrTime frameNs);
XrResult initVulkanBinding(Session& s, const XrGraphicsBindingVulkanKHR& binding);
bool captureImage(Session& s, Swapchain& sc, uint32_t image, const XrRect2Di& rect, uint32_t arrayIndex,
                  const std::string& file, std::string& error);

}  // namespace posesynth::xrsim
