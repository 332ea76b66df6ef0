// xr::Context, instance level: extensions, instance and system, the host clock, missing features.
#include "context_impl.hpp"

#include <cstdlib>
#include <cstring>
#include <ctime>
#include <thread>
#include "posesynth/core/clock.hpp"
#include "posesynth/xr/runtimes.hpp"

namespace posesynth::xr {

namespace {

bool coreValidationLayerEnabled() {
    const char* layers = std::getenv("XR_ENABLE_API_LAYERS");
    return layers && std::strstr(layers, "core_validation");
}

}  // namespace

// The message for "no runtime could be started": which one was tried and how to pick another.
std::string Context::Impl::unavailableMessage(const char* call, XrResult r) const {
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
    msg +=
        ". Choose another runtime with `--runtime NAME|PATH` (`posesynth runtimes` lists them) or set XR_RUNTIME_JSON.";
    return msg;
}

core::Status Context::Impl::createInstance() {
    const std::optional<std::filesystem::path> tried = activeRuntimeManifest();
    manifest = tried ? tried->string() : std::string();

    if (core::Status s = chooseExtensions(); !s) return s;
    std::vector<const char*> names;
    for (const std::string& e : extensions) names.push_back(e.c_str());
    XrInstanceCreateInfo ci{XR_TYPE_INSTANCE_CREATE_INFO};
    std::strncpy(ci.applicationInfo.applicationName, options.applicationName.c_str(), XR_MAX_APPLICATION_NAME_SIZE - 1);
    std::strncpy(ci.applicationInfo.engineName, options.engineName.c_str(), XR_MAX_ENGINE_NAME_SIZE - 1);
    ci.applicationInfo.applicationVersion = 1;
    ci.applicationInfo.engineVersion = 1;
    ci.applicationInfo.apiVersion = XR_MAKE_VERSION(1, 0, 0);  // the 1.0.20 loader refuses 1.1
    ci.enabledExtensionCount = static_cast<uint32_t>(names.size());
    ci.enabledExtensionNames = names.data();
    const XrResult r = PS_XR(log, xrCreateInstance(&ci, &instance));
    if (XR_FAILED(r)) {
        instance = XR_NULL_HANDLE;
        return core::Status::error(unavailableMessage("xrCreateInstance", r));
    }
    ++stats.instancesCreated;

    XrInstanceProperties ip{XR_TYPE_INSTANCE_PROPERTIES};
    if (XR_SUCCEEDED(PS_XR(log, xrGetInstanceProperties(instance, &ip)))) runtimeName = ip.runtimeName;

    loadExtensionFunctions();
    requirementsCalled = false;
    if (core::Status s = readSystem(); !s) {
        destroyInstance();
        return s;
    }
    core::Status actions = createActions();
    if (!actions) {
        destroyInstance();
        return actions;
    }
    return core::Status::ok();
}

// The extensions to enable: the graphics one (or XR_MND_headless) and the optional ones offered.
core::Status Context::Impl::chooseExtensions() {
    uint32_t count = 0;
    XrResult r = PS_XR(log, xrEnumerateInstanceExtensionProperties(nullptr, 0, &count, nullptr));
    if (XR_FAILED(r)) return core::Status::error(unavailableMessage("xrEnumerateInstanceExtensionProperties", r));
    std::vector<XrExtensionProperties> props(count,
                                             XrExtensionProperties{XR_TYPE_EXTENSION_PROPERTIES, nullptr, {}, 0});
    r = PS_XR(log, xrEnumerateInstanceExtensionProperties(nullptr, count, &count, props.data()));
    if (XR_FAILED(r)) return core::Status::error(unavailableMessage("xrEnumerateInstanceExtensionProperties", r));
    auto offered = [&](const char* name) {
        return std::any_of(props.begin(), props.end(),
                           [&](const XrExtensionProperties& p) { return std::strcmp(p.extensionName, name) == 0; });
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
    for (const char* optional :
         {XR_KHR_CONVERT_TIMESPEC_TIME_EXTENSION_NAME, XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME,
          XR_EXT_HAND_TRACKING_EXTENSION_NAME, XR_EXT_LOCAL_FLOOR_EXTENSION_NAME}) {
        if (optional == std::string_view(XR_HTCX_VIVE_TRACKER_INTERACTION_EXTENSION_NAME) && !options.binds.trackers)
            continue;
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

    return core::Status::ok();
}

void Context::Impl::loadExtensionFunctions() {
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

}

// The head-mounted display: its system id, name, hand tracking, view size and blend mode.
core::Status Context::Impl::readSystem() {
    XrSystemGetInfo si{XR_TYPE_SYSTEM_GET_INFO};
    si.formFactor = XR_FORM_FACTOR_HEAD_MOUNTED_DISPLAY;
    if (XR_FAILED(PS_XR(log, xrGetSystem(instance, &si, &systemId)))) {
        const std::string msg =
            "no head-mounted display: " + describe(log.lastFailure) + " (runtime '" + runtimeName + "')";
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
    if (XR_SUCCEEDED(
            PS_XR(log, xrEnumerateViewConfigurationViews(instance, systemId, kViewConfig, 0, &viewCount, nullptr))) &&
        viewCount > 0) {
        std::vector<XrViewConfigurationView> vcv(viewCount, XrViewConfigurationView{XR_TYPE_VIEW_CONFIGURATION_VIEW});
        if (XR_SUCCEEDED(PS_XR(log, xrEnumerateViewConfigurationViews(instance, systemId, kViewConfig, viewCount,
                                                                      &viewCount, vcv.data())))) {
            recommendedWidth = vcv[0].recommendedImageRectWidth;
            recommendedHeight = vcv[0].recommendedImageRectHeight;
        }
    }
    uint32_t blendCount = 0;
    XrEnvironmentBlendMode modes[8];
    if (XR_SUCCEEDED(
            PS_XR(log, xrEnumerateEnvironmentBlendModes(instance, systemId, kViewConfig, 8, &blendCount, modes))) &&
        blendCount > 0)
        blendMode = modes[0];

    return core::Status::ok();
}

void Context::Impl::destroyInstance() {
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

int64_t Context::Impl::hostNowNs() { return core::monotonicNs(); }

const char* Context::Impl::hostClockMissing() const {
    if (instance == XR_NULL_HANDLE) return "no OpenXR instance";
    if (!hasTimespec)
        return "the runtime does not offer XR_KHR_convert_timespec_time, so its XrTime cannot be related to the host "
               "clock";
    if (convertTimespec == nullptr || convertToTimespec == nullptr)
        return "the runtime lists XR_KHR_convert_timespec_time but does not give its functions";
    return nullptr;
}

bool Context::Impl::xrTimeToHostNs(XrTime time, int64_t& hostNs) {
    if (convertToTimespec == nullptr || instance == XR_NULL_HANDLE) return false;
    timespec ts{};
    if (XR_FAILED(PS_XR(log, convertToTimespec(instance, time, &ts)))) return false;
    hostNs = core::fromTimespec(ts);
    return true;
}

bool Context::Impl::hostNsToXrTime(int64_t hostNs, XrTime& time) {
    if (convertTimespec == nullptr || instance == XR_NULL_HANDLE || hostNs < 0) return false;
    timespec ts = core::toTimespec(hostNs);
    return XR_SUCCEEDED(PS_XR(log, convertTimespec(instance, &ts, &time)));
}

const char* Context::Impl::trackersMissing() const {
    const BindConfig& bc = options.binds;
    const bool wanted = bc.trackers && std::any_of(bc.trackerBinds.begin(), bc.trackerBinds.end(),
                                                   [](core::BindPoint b) { return b != core::BindPoint::Invalid; });
    if (!wanted || hasTrackers) return nullptr;
    return "the runtime does not offer XR_HTCX_vive_tracker_interaction";
}

const char* Context::Impl::handTrackingMissing() const {
    if (!options.binds.handJoints) return nullptr;
    if (!hasHandTracking) return "the runtime does not offer XR_EXT_hand_tracking";
    if (!systemHandTracking)
        return "the runtime offers XR_EXT_hand_tracking but its system does not support hand tracking";
    return nullptr;
}

}  // namespace posesynth::xr
