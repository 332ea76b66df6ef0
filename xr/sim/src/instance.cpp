// Loader negotiation, xrGetInstanceProcAddr, instance, system, paths, strings, events, time.
#include "functions.hpp"
#include "posesynth/core/clock.hpp"
#include "recorded_motion.hpp"

#include <algorithm>

#include <openxr/openxr_reflection.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <sstream>
#include <string_view>

// ---- loader negotiation (loader_interfaces.h is not in Debian's 1.0.20 headers) ----
extern "C" {
typedef enum XrLoaderInterfaceStructs {
    XR_LOADER_INTERFACE_STRUCT_UNINTIALIZED = 0,
    XR_LOADER_INTERFACE_STRUCT_LOADER_INFO,
    XR_LOADER_INTERFACE_STRUCT_API_LAYER_REQUEST,
    XR_LOADER_INTERFACE_STRUCT_RUNTIME_REQUEST,
    XR_LOADER_INTERFACE_STRUCT_API_LAYER_CREATE_INFO,
    XR_LOADER_INTERFACE_STRUCT_API_LAYER_NEXT_INFO,
} XrLoaderInterfaceStructs;

#define XR_LOADER_INFO_STRUCT_VERSION 1
#define XR_RUNTIME_INFO_STRUCT_VERSION 1
#define XR_CURRENT_LOADER_RUNTIME_VERSION 1

typedef struct XrNegotiateLoaderInfo {
    XrLoaderInterfaceStructs structType;
    uint32_t structVersion;
    size_t structSize;
    uint32_t minInterfaceVersion;
    uint32_t maxInterfaceVersion;
    XrVersion minApiVersion;
    XrVersion maxApiVersion;
} XrNegotiateLoaderInfo;

typedef struct XrNegotiateRuntimeRequest {
    XrLoaderInterfaceStructs structType;
    uint32_t structVersion;
    size_t structSize;
    uint32_t runtimeInterfaceVersion;
    XrVersion runtimeApiVersion;
    PFN_xrGetInstanceProcAddr getInstanceProcAddr;
} XrNegotiateRuntimeRequest;

__attribute__((visibility("default"))) XrResult xrNegotiateLoaderRuntimeInterface(
    const XrNegotiateLoaderInfo* loaderInfo, XrNegotiateRuntimeRequest* runtimeRequest);
}

XrResult xrNegotiateLoaderRuntimeInterface(const XrNegotiateLoaderInfo* loaderInfo,
                                           XrNegotiateRuntimeRequest* runtimeRequest) {
    if (!loaderInfo || !runtimeRequest || loaderInfo->structType != XR_LOADER_INTERFACE_STRUCT_LOADER_INFO ||
        loaderInfo->structVersion != XR_LOADER_INFO_STRUCT_VERSION ||
        loaderInfo->structSize != sizeof(XrNegotiateLoaderInfo) ||
        runtimeRequest->structType != XR_LOADER_INTERFACE_STRUCT_RUNTIME_REQUEST ||
        runtimeRequest->structVersion != XR_RUNTIME_INFO_STRUCT_VERSION ||
        runtimeRequest->structSize != sizeof(XrNegotiateRuntimeRequest))
        return XR_ERROR_INITIALIZATION_FAILED;
    if (loaderInfo->minInterfaceVersion > XR_CURRENT_LOADER_RUNTIME_VERSION ||
        loaderInfo->maxInterfaceVersion < XR_CURRENT_LOADER_RUNTIME_VERSION)
        return XR_ERROR_INITIALIZATION_FAILED;
    const XrVersion ours = XR_MAKE_VERSION(1, 0, 0);
    if (XR_VERSION_MAJOR(loaderInfo->maxApiVersion) < 1 || XR_VERSION_MAJOR(loaderInfo->minApiVersion) > 1)
        return XR_ERROR_INITIALIZATION_FAILED;
    runtimeRequest->runtimeInterfaceVersion = XR_CURRENT_LOADER_RUNTIME_VERSION;
    runtimeRequest->runtimeApiVersion = ours;
    runtimeRequest->getInstanceProcAddr = posesynth::xrsim::xrGetInstanceProcAddr;
    return XR_SUCCESS;
}

namespace posesynth::xrsim {

Runtime& runtime() {
    static Runtime r;
    return r;
}

XrTime monotonicNow() {
    return static_cast<XrTime>(core::monotonicNs());
}

namespace {

struct ExtensionInfo {
    const char* name;
    uint32_t version;
};
constexpr std::array<ExtensionInfo, static_cast<size_t>(Ext::Count)> kExtensions = {{
    {XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME, 2},
    {XR_KHR_VULKAN_ENABLE_EXTENSION_NAME, 8},
    {XR_MND_HEADLESS_EXTENSION_NAME, 2},
    {XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME, 1},
    {XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME, 1},
    {XR_EXT_HAND_TRACKING_EXTENSION_NAME, 4},
    {kLocalFloorExtension, 1},
    {XR_KHR_COMPOSITION_LAYER_DEPTH_EXTENSION_NAME, 6},
}};

struct FunctionEntry {
    const char* name;
    PFN_xrVoidFunction fn;
    Ext ext;
};

#define POSESYNTH_SIM_ENTRY(name, ext) {#name, reinterpret_cast<PFN_xrVoidFunction>(&name), Ext::ext},
const FunctionEntry kFunctions[] = {POSESYNTH_SIM_FUNCTIONS(POSESYNTH_SIM_ENTRY)};
#undef POSESYNTH_SIM_ENTRY

void logError(const std::string& message) {
    std::fprintf(stderr, "[posesynth_xr_sim] %s\n", message.c_str());
}

}  // namespace

XrResult copyString(const std::string& s, uint32_t capacity, uint32_t* countOut, char* buffer) {
    if (!countOut) return XR_ERROR_VALIDATION_FAILURE;
    const uint32_t needed = static_cast<uint32_t>(s.size() + 1);
    *countOut = needed;
    if (capacity == 0) return XR_SUCCESS;
    if (capacity < needed) return XR_ERROR_SIZE_INSUFFICIENT;
    if (!buffer) return XR_ERROR_VALIDATION_FAILURE;
    std::memcpy(buffer, s.c_str(), needed);
    return XR_SUCCESS;
}

void destroyObject(Object* o) {
    runtime().objects.erase(o->id);
}

XrResult checkInstance(XrInstance handle, Instance*& out) {
    out = lookupHandle<Instance>(handle, Kind::Instance);
    if (!out) return XR_ERROR_HANDLE_INVALID;
    if (out->lost) return XR_ERROR_INSTANCE_LOST;
    return XR_SUCCESS;
}

XrResult checkSession(XrSession handle, Session*& out) {
    out = lookupHandle<Session>(handle, Kind::Session);
    if (!out) return XR_ERROR_HANDLE_INVALID;
    if (out->instance->lost) return XR_ERROR_INSTANCE_LOST;
    return XR_SUCCESS;
}

bool validPose(const XrPosef& p) {
    const auto& q = p.orientation;
    const float n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    return std::isfinite(n) && std::abs(n - 1.0f) < 1e-2f && std::isfinite(p.position.x) &&
           std::isfinite(p.position.y) && std::isfinite(p.position.z);
}

void pushEvent(Instance& inst, const void* event, size_t size) {
    if (inst.eventCount == kEventCapacity) {
        // Drop the oldest; a real runtime would report XrEventDataEventsLost.
        inst.eventHead = (inst.eventHead + 1) % kEventCapacity;
        --inst.eventCount;
    }
    Event& e = inst.events[(inst.eventHead + inst.eventCount) % kEventCapacity];
    std::memset(&e.data, 0, sizeof(e.data));
    std::memcpy(&e.data, event, std::min(size, sizeof(e.data)));
    ++inst.eventCount;
}

void setSessionState(Session& s, XrSessionState state) {
    s.state = state;
    XrEventDataSessionStateChanged e{XR_TYPE_EVENT_DATA_SESSION_STATE_CHANGED};
    e.session = toHandle<XrSession>(&s);
    e.state = state;
    e.time = s.lastPredicted ? s.lastPredicted : runtimeNow(*s.instance);
    pushEvent(*s.instance, &e, sizeof(e));
}

bool validPathString(const std::string& p) {
    if (p.size() < 2 || p.size() >= XR_MAX_PATH_LENGTH || p[0] != '/' || p.back() == '/') return false;
    size_t segStart = 1;
    for (size_t i = 1; i <= p.size(); ++i) {
        if (i == p.size() || p[i] == '/') {
            const std::string seg = p.substr(segStart, i - segStart);
            if (seg.empty() || seg == "." || seg == "..") return false;
            segStart = i + 1;
            continue;
        }
        const char c = p[i];
        if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.')) return false;
    }
    return true;
}

XrPath internPath(Instance& inst, const std::string& path) {
    auto it = inst.pathIds.find(path);
    if (it != inst.pathIds.end()) return it->second;
    inst.paths.push_back(path);
    const XrPath id = inst.paths.size();
    inst.pathIds.emplace(path, id);
    return id;
}

const std::string* pathString(const Instance& inst, XrPath path) {
    if (path == XR_NULL_PATH || path > inst.paths.size()) return nullptr;
    return &inst.paths[path - 1];
}

double motionTime(const Instance& inst, XrTime t) {
    return static_cast<double>(t - inst.t0) * 1e-9 - inst.motionShift;
}

// ---------------------------------------------------------------------------------------------

XrResult xrGetInstanceProcAddr(XrInstance instance, const char* name, PFN_xrVoidFunction* function) {
    if (!function) return XR_ERROR_VALIDATION_FAILURE;
    *function = nullptr;
    if (!name) return XR_ERROR_VALIDATION_FAILURE;
    std::lock_guard lock(runtime().mutex);
    const Instance* inst = nullptr;
    if (instance != XR_NULL_HANDLE) {
        inst = lookupHandle<Instance>(instance, Kind::Instance);
        if (!inst) return XR_ERROR_HANDLE_INVALID;
    }
    for (const FunctionEntry& f : kFunctions) {
        if (std::strcmp(f.name, name) != 0) continue;
        if (!inst) {
            const bool preInstance = !std::strcmp(name, "xrEnumerateInstanceExtensionProperties") ||
                                     !std::strcmp(name, "xrEnumerateApiLayerProperties") ||
                                     !std::strcmp(name, "xrCreateInstance") ||
                                     !std::strcmp(name, "xrGetInstanceProcAddr");
            if (!preInstance) return XR_ERROR_HANDLE_INVALID;
        } else if (f.ext != Ext::Count && !inst->ext[static_cast<size_t>(f.ext)]) {
            return XR_ERROR_FUNCTION_UNSUPPORTED;
        }
        *function = f.fn;
        return XR_SUCCESS;
    }
    return XR_ERROR_FUNCTION_UNSUPPORTED;
}

XrResult xrEnumerateApiLayerProperties(uint32_t capacity, uint32_t* count, XrApiLayerProperties*) {
    if (!count) return XR_ERROR_VALIDATION_FAILURE;
    (void)capacity;
    *count = 0;
    return XR_SUCCESS;
}

namespace {

bool hidden(const Settings& settings, const char* name) {
    return std::find(settings.hideExtensions.begin(), settings.hideExtensions.end(), name) !=
           settings.hideExtensions.end();
}

}  // namespace

XrResult xrEnumerateInstanceExtensionProperties(const char* layerName, uint32_t capacity, uint32_t* count,
                                                XrExtensionProperties* props) {
    if (layerName && *layerName) return XR_ERROR_API_LAYER_NOT_PRESENT;
    // Settings are read again here (no instance yet) so that hide_extensions applies to what is offered.
    const auto settings = loadSettings();
    std::array<uint32_t, kExtensions.size()> offered{};
    uint32_t n = 0;
    for (uint32_t e = 0; e < kExtensions.size(); ++e)
        if (!settings || !hidden(settings.value(), kExtensions[e].name)) offered[n++] = e;
    return twoCall(capacity, count, props, n, [&](XrExtensionProperties& p, uint32_t i) {
        if (p.type != XR_TYPE_EXTENSION_PROPERTIES) return;
        std::snprintf(p.extensionName, sizeof(p.extensionName), "%s", kExtensions[offered[i]].name);
        p.extensionVersion = kExtensions[offered[i]].version;
    });
}

XrResult xrCreateInstance(const XrInstanceCreateInfo* info, XrInstance* out) {
    if (!info || !out || info->type != XR_TYPE_INSTANCE_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    std::lock_guard lock(runtime().mutex);
    if (monotonicNow() < runtime().unavailableUntil) return XR_ERROR_RUNTIME_UNAVAILABLE;
    const XrVersion api = info->applicationInfo.apiVersion;
    if (XR_VERSION_MAJOR(api) != 1 || XR_VERSION_MINOR(api) != 0) return XR_ERROR_API_VERSION_UNSUPPORTED;
    if (info->applicationInfo.applicationName[0] == '\0') return XR_ERROR_NAME_INVALID;
    if (info->enabledApiLayerCount > 0) return XR_ERROR_API_LAYER_NOT_PRESENT;
    std::array<bool, static_cast<size_t>(Ext::Count)> enabled{};
    for (uint32_t i = 0; i < info->enabledExtensionCount; ++i) {
        const char* name = info->enabledExtensionNames ? info->enabledExtensionNames[i] : nullptr;
        if (!name) return XR_ERROR_VALIDATION_FAILURE;
        bool found = false;
        for (size_t e = 0; e < kExtensions.size(); ++e)
            if (!std::strcmp(kExtensions[e].name, name)) enabled[e] = found = true;
        if (!found) return XR_ERROR_EXTENSION_NOT_PRESENT;
    }
    auto settings = loadSettings(registeredAppSettings(std::string_view(
        info->applicationInfo.engineName, strnlen(info->applicationInfo.engineName, XR_MAX_ENGINE_NAME_SIZE))));
    if (!settings) {
        logError(settings.message());
        return XR_ERROR_INITIALIZATION_FAILED;
    }
    for (const std::string& name : settings->hideExtensions) {
        if (std::none_of(kExtensions.begin(), kExtensions.end(),
                         [&](const ExtensionInfo& e) { return name == e.name; })) {
            std::string known;
            for (const ExtensionInfo& e : kExtensions) known += std::string(known.empty() ? "" : ", ") + e.name;
            logError("POSESYNTH_SIM_HIDE_EXTENSIONS: unknown extension \"" + name + "\" (offered: " + known + ")");
            return XR_ERROR_INITIALIZATION_FAILED;
        }
    }
    for (size_t e = 0; e < kExtensions.size(); ++e)
        if (enabled[e] && hidden(settings.value(), kExtensions[e].name)) return XR_ERROR_EXTENSION_NOT_PRESENT;
    if (settings->unavailable) return XR_ERROR_RUNTIME_UNAVAILABLE;
    MotionSource motion;
    const bool recorded = isRecordedMotion(settings->motion);
    if (!settings->motion.empty()) {
        auto loaded = recorded ? MotionSource::loadRecording(settings->motion) : MotionSource::load(settings->motion);
        if (!loaded) {
            // A motion file reports every error, one a line (and hint lines): each gets the prefix.
            std::istringstream lines(loaded.message());
            for (std::string line; std::getline(lines, line);) logError(line);
            return XR_ERROR_INITIALIZATION_FAILED;
        }
        motion = std::move(loaded.value());
    }
    Instance* inst = create<Instance>(Kind::Instance);
    inst->settings = std::move(settings.value());
    inst->motion = std::move(motion);
    inst->ext = enabled;
    const XrTime startMonotonic = monotonicNow();
    if (inst->settings.clock == ClockMode::Offset) {
        // Like monado-service: XrTime counts from instance start, plus an offset (random unless configured).
        XrTime offset = static_cast<XrTime>(inst->settings.clockOffsetMs) * 1000000LL;
        if (offset == 0) {
            std::random_device rd;
            offset = static_cast<XrTime>(1000 + rd() % 99000) * 1000000000LL;  // 1000 .. 100000 s
        }
        inst->clockShift = offset - startMonotonic;
    }
    inst->t0 = startMonotonic + inst->clockShift;
    inst->period = static_cast<XrTime>(std::llround(1e9 / inst->settings.refreshHz));
    // Until the first xrWaitFrame says when the first frame is, it is expected one period in.
    inst->motionFromFirstFrame = recorded;
    inst->motionShift = recorded ? static_cast<double>(inst->period) * 1e-9 : 0.0;
    inst->appName = info->applicationInfo.applicationName;
    inst->paths.reserve(256);
    internTopLevelPaths(*inst);
    // Tracker paths for the roles the motion source has (XR_HTCX_vive_tracker_interaction).
    for (size_t i = 0; i < core::kTrackerSites.size(); ++i) {
        const core::BindPoint site = core::kTrackerSites[i];
        if (!inst->motion.present(site)) continue;
        XrViveTrackerPathsHTCX p{XR_TYPE_VIVE_TRACKER_PATHS_HTCX};
        char serial[96];
        std::snprintf(serial, sizeof(serial), "/devices/htc/vive_tracker_htcx/serial/lhr-sim%04zu", i);
        p.persistentPath = internPath(*inst, serial);
        p.rolePath = internPath(*inst, "/user/vive_tracker_htcx/role/" + std::string(core::snakeName(site)));
        inst->trackerPaths.push_back(p);
    }
    *out = toHandle<XrInstance>(inst);
    return XR_SUCCESS;
}

XrResult xrDestroyInstance(XrInstance instance) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = lookupHandle<Instance>(instance, Kind::Instance);
    if (!inst) return XR_ERROR_HANDLE_INVALID;
    if (inst->session) posesynth::xrsim::xrDestroySession(toHandle<XrSession>(inst->session));
    for (ActionSet* set : std::vector<ActionSet*>(inst->actionSets))
        posesynth::xrsim::xrDestroyActionSet(toHandle<XrActionSet>(set));
    destroyObject(inst);
    return XR_SUCCESS;
}

XrResult xrGetInstanceProperties(XrInstance instance, XrInstanceProperties* props) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!props || props->type != XR_TYPE_INSTANCE_PROPERTIES) return XR_ERROR_VALIDATION_FAILURE;
    props->runtimeVersion = XR_MAKE_VERSION(0, 1, 0);
    std::snprintf(props->runtimeName, sizeof(props->runtimeName), "PoseSynth simulated runtime");
    return XR_SUCCESS;
}

XrResult xrPollEvent(XrInstance instance, XrEventDataBuffer* buffer) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = lookupHandle<Instance>(instance, Kind::Instance);
    if (!inst) return XR_ERROR_HANDLE_INVALID;
    if (!buffer) return XR_ERROR_VALIDATION_FAILURE;
    if (inst->eventCount == 0) return inst->lost ? XR_ERROR_INSTANCE_LOST : XR_EVENT_UNAVAILABLE;
    const Event& e = inst->events[inst->eventHead];
    std::memcpy(buffer, &e.data, sizeof(*buffer));
    inst->eventHead = (inst->eventHead + 1) % kEventCapacity;
    --inst->eventCount;
    if (buffer->type == XR_TYPE_EVENT_DATA_INSTANCE_LOSS_PENDING) inst->lost = true;
    return XR_SUCCESS;
}

XrResult xrResultToString(XrInstance instance, XrResult value, char buffer[XR_MAX_RESULT_STRING_SIZE]) {
    std::lock_guard lock(runtime().mutex);
    if (!lookupHandle<Instance>(instance, Kind::Instance)) return XR_ERROR_HANDLE_INVALID;
    if (!buffer) return XR_ERROR_VALIDATION_FAILURE;
    const char* name = nullptr;
#define POSESYNTH_SIM_RESULT(n, v) \
    case v:                        \
        name = #n;                 \
        break;
    switch (value) { XR_LIST_ENUM_XrResult(POSESYNTH_SIM_RESULT) default : break; }
#undef POSESYNTH_SIM_RESULT
    if (name)
        std::snprintf(buffer, XR_MAX_RESULT_STRING_SIZE, "%s", name);
    else if (value >= 0)
        std::snprintf(buffer, XR_MAX_RESULT_STRING_SIZE, "XR_UNKNOWN_SUCCESS_%d", static_cast<int>(value));
    else
        std::snprintf(buffer, XR_MAX_RESULT_STRING_SIZE, "XR_UNKNOWN_FAILURE_%d", static_cast<int>(value));
    return XR_SUCCESS;
}

XrResult xrStructureTypeToString(XrInstance instance, XrStructureType value, char buffer[XR_MAX_STRUCTURE_NAME_SIZE]) {
    std::lock_guard lock(runtime().mutex);
    if (!lookupHandle<Instance>(instance, Kind::Instance)) return XR_ERROR_HANDLE_INVALID;
    if (!buffer) return XR_ERROR_VALIDATION_FAILURE;
    const char* name = nullptr;
#define POSESYNTH_SIM_STYPE(n, v) \
    case v:                       \
        name = #n;                \
        break;
    switch (value) { XR_LIST_ENUM_XrStructureType(POSESYNTH_SIM_STYPE) default : break; }
#undef POSESYNTH_SIM_STYPE
    if (name)
        std::snprintf(buffer, XR_MAX_STRUCTURE_NAME_SIZE, "%s", name);
    else
        std::snprintf(buffer, XR_MAX_STRUCTURE_NAME_SIZE, "XR_UNKNOWN_STRUCTURE_TYPE_%d", static_cast<int>(value));
    return XR_SUCCESS;
}

XrResult xrStringToPath(XrInstance instance, const char* pathString, XrPath* path) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!pathString || !path) return XR_ERROR_VALIDATION_FAILURE;
    const std::string s(pathString);
    if (!validPathString(s)) return XR_ERROR_PATH_FORMAT_INVALID;
    if (inst->paths.size() >= 100000 && !inst->pathIds.count(s)) return XR_ERROR_PATH_COUNT_EXCEEDED;
    *path = internPath(*inst, s);
    return XR_SUCCESS;
}

XrResult xrPathToString(XrInstance instance, XrPath path, uint32_t capacity, uint32_t* count, char* buffer) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    const std::string* s = pathString(*inst, path);
    if (!s) return XR_ERROR_PATH_INVALID;
    return copyString(*s, capacity, count, buffer);
}

XrResult xrGetSystem(XrInstance instance, const XrSystemGetInfo* info, XrSystemId* systemId) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!info || !systemId || info->type != XR_TYPE_SYSTEM_GET_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (info->formFactor == XR_FORM_FACTOR_HANDHELD_DISPLAY) return XR_ERROR_FORM_FACTOR_UNSUPPORTED;
    if (info->formFactor != XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY) return XR_ERROR_VALIDATION_FAILURE;
    *systemId = kSystemId;
    return XR_SUCCESS;
}

XrResult xrGetSystemProperties(XrInstance instance, XrSystemId systemId, XrSystemProperties* props) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    if (!props || props->type != XR_TYPE_SYSTEM_PROPERTIES) return XR_ERROR_VALIDATION_FAILURE;
    props->systemId = kSystemId;
    props->vendorId = 0x5053;  // "PS"
    std::snprintf(props->systemName, sizeof(props->systemName), "PoseSynth simulated HMD");
    props->graphicsProperties.maxLayerCount = kMaxLayers;
    props->graphicsProperties.maxSwapchainImageWidth = inst->settings.width * 2;
    props->graphicsProperties.maxSwapchainImageHeight = inst->settings.height * 2;
    props->trackingProperties.orientationTracking = XR_TRUE;
    props->trackingProperties.positionTracking = XR_TRUE;
    for (auto* next = static_cast<XrBaseOutStructure*>(props->next); next; next = next->next) {
        if (next->type == XR_TYPE_SYSTEM_HAND_TRACKING_PROPERTIES_EXT)
            reinterpret_cast<XrSystemHandTrackingPropertiesEXT*>(next)->supportsHandTracking =
                inst->ext[static_cast<size_t>(Ext::HandTracking)] ? XR_TRUE : XR_FALSE;
    }
    return XR_SUCCESS;
}

XrResult xrEnumerateEnvironmentBlendModes(XrInstance instance, XrSystemId systemId, XrViewConfigurationType viewType,
                                          uint32_t capacity, uint32_t* count, XrEnvironmentBlendMode* modes) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    if (viewType != XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO) return XR_ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED;
    return twoCall(capacity, count, modes, 1,
                   [](XrEnvironmentBlendMode& m, uint32_t) { m = XR_ENVIRONMENT_BLEND_MODE_OPAQUE; });
}

XrResult xrEnumerateViewConfigurations(XrInstance instance, XrSystemId systemId, uint32_t capacity, uint32_t* count,
                                       XrViewConfigurationType* types) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    return twoCall(capacity, count, types, 1,
                   [](XrViewConfigurationType& t, uint32_t) { t = XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO; });
}

XrResult xrGetViewConfigurationProperties(XrInstance instance, XrSystemId systemId, XrViewConfigurationType viewType,
                                          XrViewConfigurationProperties* props) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    if (viewType != XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO) return XR_ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED;
    if (!props || props->type != XR_TYPE_VIEW_CONFIGURATION_PROPERTIES) return XR_ERROR_VALIDATION_FAILURE;
    props->viewConfigurationType = viewType;
    props->fovMutable = XR_FALSE;
    return XR_SUCCESS;
}

XrResult xrEnumerateViewConfigurationViews(XrInstance instance, XrSystemId systemId, XrViewConfigurationType viewType,
                                           uint32_t capacity, uint32_t* count, XrViewConfigurationView* views) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    if (viewType != XR_VIEW_CONFIGURATION_TYPE_PRIMARY_STEREO) return XR_ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED;
    if (capacity > 0 && views)
        for (uint32_t i = 0; i < std::min(capacity, 2u); ++i)
            if (views[i].type != XR_TYPE_VIEW_CONFIGURATION_VIEW) return XR_ERROR_VALIDATION_FAILURE;
    const Settings& s = inst->settings;
    return twoCall(capacity, count, views, 2, [&](XrViewConfigurationView& v, uint32_t) {
        v.recommendedImageRectWidth = s.width;
        v.recommendedImageRectHeight = s.height;
        v.maxImageRectWidth = s.width * 2;
        v.maxImageRectHeight = s.height * 2;
        v.recommendedSwapchainSampleCount = 1;
        v.maxSwapchainSampleCount = 1;
    });
}

XrResult xrConvertTimespecTimeToTimeKHR(XrInstance instance, const struct timespec* timespecTime, XrTime* time) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!timespecTime || !time) return XR_ERROR_VALIDATION_FAILURE;
    if (timespecTime->tv_sec < 0 || timespecTime->tv_nsec < 0 || timespecTime->tv_nsec >= 1000000000L)
        return XR_ERROR_TIME_INVALID;
    // The timespec is CLOCK_MONOTONIC (the spec's clock for this extension on Linux).
    const XrTime converted = static_cast<XrTime>(core::fromTimespec(*timespecTime)) + inst->clockShift;
    if (converted <= 0) return XR_ERROR_TIME_INVALID;
    *time = converted;
    return XR_SUCCESS;
}

XrResult xrConvertTimeToTimespecTimeKHR(XrInstance instance, XrTime time, struct timespec* timespecTime) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (!timespecTime) return XR_ERROR_VALIDATION_FAILURE;
    const XrTime monotonic = time - inst->clockShift;
    if (time <= 0 || monotonic <= 0) return XR_ERROR_TIME_INVALID;
    *timespecTime = core::toTimespec(monotonic);
    return XR_SUCCESS;
}

}  // namespace posesynth::xrsim
