#include "posesynth/render/context.hpp"

#include "vk_check.hpp"

#include <GLFW/glfw3.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace posesynth::render {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

// Contexts with windowSupport alive: GLFW is terminated with the last one, so that a Context made
// to replace another (Renderer::moveToContext) keeps the windows open.
int gGlfwUsers = 0;

bool hasExtension(const std::vector<VkExtensionProperties>& available, const std::string& name) {
    return std::any_of(available.begin(), available.end(),
                       [&](const VkExtensionProperties& e) { return name == e.extensionName; });
}

void addUnique(std::vector<std::string>& list, const std::string& name) {
    if (std::find(list.begin(), list.end(), name) == list.end()) list.push_back(name);
}

std::string versionString(uint32_t v) {
    return std::to_string(VK_API_VERSION_MAJOR(v)) + "." + std::to_string(VK_API_VERSION_MINOR(v)) + "." +
           std::to_string(VK_API_VERSION_PATCH(v));
}

// Everything the renderer needs from a device. Empty string: suitable; else why not.
std::string unsuitableBecause(VkInstance instance, VkPhysicalDevice device, const std::vector<std::string>& extensions, bool window,
                              uint32_t* outQueueFamily) {
    VkPhysicalDeviceProperties props{};
    vkGetPhysicalDeviceProperties(device, &props);
    if (props.apiVersion < VK_API_VERSION_1_3)
        return "supports Vulkan " + versionString(props.apiVersion) + ", the renderer needs 1.3";

    uint32_t count = 0;
    if (vkEnumerateDeviceExtensionProperties(device, nullptr, &count, nullptr) != VK_SUCCESS)
        return "vkEnumerateDeviceExtensionProperties failed";
    std::vector<VkExtensionProperties> available(count);
    vkEnumerateDeviceExtensionProperties(device, nullptr, &count, available.data());
    for (const std::string& e : extensions)
        if (!hasExtension(available, e)) return "lacks device extension " + e;

    VkPhysicalDeviceVulkan13Features f13{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES};
    VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, &f13, {}};
    vkGetPhysicalDeviceFeatures2(device, &f2);
    if (!f13.dynamicRendering) return "lacks the dynamicRendering feature";
    if (!f13.synchronization2) return "lacks the synchronization2 feature";
    if (!f2.features.shaderClipDistance) return "lacks the shaderClipDistance feature";

    uint32_t familyCount = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &familyCount, nullptr);
    std::vector<VkQueueFamilyProperties> families(familyCount);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &familyCount, families.data());
    for (uint32_t i = 0; i < familyCount; ++i) {
        if (!(families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT)) continue;
        if (window && !glfwGetPhysicalDevicePresentationSupport(instance, device, i)) continue;
        *outQueueFamily = i;
        return {};
    }
    return window ? "has no graphics queue family that can present to a window" : "has no graphics queue family";
}

int typeScore(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
        default: return 0;
    }
}

}  // namespace

std::vector<std::string> splitExtensionList(std::string_view list) {
    std::vector<std::string> out;
    size_t pos = 0;
    while (pos < list.size()) {
        const size_t end = list.find_first_of(" \t\n", pos);
        const size_t stop = end == std::string_view::npos ? list.size() : end;
        if (stop > pos) out.emplace_back(list.substr(pos, stop - pos));
        pos = stop + 1;
    }
    return out;
}

core::Result<std::unique_ptr<Context>> Context::create(const ContextOptions& options) {
    std::unique_ptr<Context> context(new Context());
    core::Status status = context->doCreate(options);
    if (!status) return core::Result<std::unique_ptr<Context>>::failure("render::Context: " + status.message());
    return context;
}

void Context::log(MessageSeverity severity, std::string_view message) const {
    if (log_) {
        log_(severity, message);
        return;
    }
    if (severity == MessageSeverity::Warning || severity == MessageSeverity::Error)
        std::fprintf(stderr, "[render] %s: %.*s\n", severity == MessageSeverity::Error ? "error" : "warning",
                     static_cast<int>(message.size()), message.data());
}

std::string Context::firstValidationError() const { return haveFirstError_.load() ? firstError_ : std::string(); }

VKAPI_ATTR VkBool32 VKAPI_CALL Context::debugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                      VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                                      const VkDebugUtilsMessengerCallbackDataEXT* data,
                                                      void* user) {
    auto* self = static_cast<Context*>(user);
    const char* text = data && data->pMessage ? data->pMessage : "(no message)";
    if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) {
        if (self->errors_.fetch_add(1) == 0) {
            self->firstError_ = text;
            self->haveFirstError_.store(true);
        }
        self->log(MessageSeverity::Error, text);
    } else if (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT) {
        self->warnings_.fetch_add(1);
        self->log(MessageSeverity::Warning, text);
    } else {
        self->log(MessageSeverity::Info, text);
    }
    return VK_FALSE;  // never abort the call
}

core::Status Context::doCreate(const ContextOptions& options) {
    log_ = options.log;

    uint32_t loaderVersion = VK_API_VERSION_1_0;
    PS_VK_CHECK(vkEnumerateInstanceVersion(&loaderVersion));
    if (loaderVersion < VK_API_VERSION_1_3)
        return core::Status::error("the Vulkan loader supports " + versionString(loaderVersion) + ", 1.3 is needed");

    std::vector<std::string> instanceExtensions = options.instanceExtensions;
    std::vector<std::string> deviceExtensions = options.deviceExtensions;
    if (options.windowSupport) {
        if (!glfwInit()) {
            const char* why = nullptr;
            glfwGetError(&why);
            return core::Status::error(std::string("windowSupport: glfwInit failed (") + (why ? why : "no reason") +
                                       "); a window needs a display: set DISPLAY or run under `xvfb-run -a`");
        }
        glfwInitialised_ = true;
        ++gGlfwUsers;
        if (!glfwVulkanSupported()) return core::Status::error("windowSupport: GLFW finds no Vulkan loader");
        uint32_t count = 0;
        const char** names = glfwGetRequiredInstanceExtensions(&count);
        if (!names) return core::Status::error("windowSupport: GLFW knows no Vulkan surface extension for this display");
        for (uint32_t i = 0; i < count; ++i) addUnique(instanceExtensions, names[i]);
        addUnique(deviceExtensions, VK_KHR_SWAPCHAIN_EXTENSION_NAME);
        windowSupport_ = true;
    }
    if (options.validation) addUnique(instanceExtensions, VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    if (options.validation && options.synchronizationValidation)
        addUnique(instanceExtensions, VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME);

    PS_TRY(createInstance(options, instanceExtensions));
    PS_TRY(pickPhysicalDevice(options, deviceExtensions));
    PS_TRY(createDevice(options, deviceExtensions));
    return core::Status::ok();
}

// The validation layer, when asked for, and every instance extension must exist (a clear message
// instead of VK_ERROR_*_NOT_PRESENT).
core::Status Context::checkInstanceSupport(const ContextOptions& options, const std::vector<std::string>& instanceExtensions,
                                           std::vector<const char*>& layers) {
    if (options.validation) {
        uint32_t count = 0;
        PS_VK_CHECK(vkEnumerateInstanceLayerProperties(&count, nullptr));
        std::vector<VkLayerProperties> available(count);
        PS_VK_CHECK(vkEnumerateInstanceLayerProperties(&count, available.data()));
        const bool found = std::any_of(available.begin(), available.end(),
                                       [](const VkLayerProperties& l) { return std::strcmp(l.layerName, kValidationLayer) == 0; });
        if (!found)
            return core::Status::error(std::string("validation requested but ") + kValidationLayer +
                                       " is not installed (Debian: vulkan-validationlayers)");
        layers.push_back(kValidationLayer);
    }
    {
        uint32_t count = 0;
        PS_VK_CHECK(vkEnumerateInstanceExtensionProperties(nullptr, &count, nullptr));
        std::vector<VkExtensionProperties> available(count);
        PS_VK_CHECK(vkEnumerateInstanceExtensionProperties(nullptr, &count, available.data()));
        for (const std::string& e : instanceExtensions) {
            // The validation layer provides debug utils itself.
            if ((e == VK_EXT_DEBUG_UTILS_EXTENSION_NAME || e == VK_EXT_VALIDATION_FEATURES_EXTENSION_NAME) &&
                options.validation)
                continue;
            if (!hasExtension(available, e)) return core::Status::error("instance extension " + e + " is not available");
        }
    }
    return core::Status::ok();
}

core::Status Context::createInstance(const ContextOptions& options, const std::vector<std::string>& instanceExtensions) {
    std::vector<const char*> layers;
    PS_TRY(checkInstanceSupport(options, instanceExtensions, layers));
    std::vector<const char*> instanceExtensionPtrs;
    for (const std::string& e : instanceExtensions) instanceExtensionPtrs.push_back(e.c_str());

    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = options.applicationName.c_str();
    app.applicationVersion = 1;
    app.pEngineName = "PoseSynth";
    app.engineVersion = 1;
    app.apiVersion = VK_API_VERSION_1_3;

    VkDebugUtilsMessengerCreateInfoEXT messengerInfo{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
    messengerInfo.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    messengerInfo.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                                VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    messengerInfo.pfnUserCallback = &Context::debugCallback;
    messengerInfo.pUserData = this;

    const VkValidationFeatureEnableEXT syncValidation = VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT;
    VkValidationFeaturesEXT validationFeatures{VK_STRUCTURE_TYPE_VALIDATION_FEATURES_EXT};
    validationFeatures.enabledValidationFeatureCount = 1;
    validationFeatures.pEnabledValidationFeatures = &syncValidation;
    if (options.synchronizationValidation) messengerInfo.pNext = &validationFeatures;

    VkInstanceCreateInfo instanceInfo{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    instanceInfo.pNext = options.validation ? &messengerInfo : nullptr;  // also covers create/destroy
    instanceInfo.pApplicationInfo = &app;
    instanceInfo.enabledLayerCount = static_cast<uint32_t>(layers.size());
    instanceInfo.ppEnabledLayerNames = layers.data();
    instanceInfo.enabledExtensionCount = static_cast<uint32_t>(instanceExtensionPtrs.size());
    instanceInfo.ppEnabledExtensionNames = instanceExtensionPtrs.data();
    if (options.hooks.createInstance) {
        PS_VK_CHECK(options.hooks.createInstance(instanceInfo, &instance_));
        if (instance_ == VK_NULL_HANDLE) return core::Status::error("the createInstance hook returned no instance");
    } else {
        PS_VK_CHECK(vkCreateInstance(&instanceInfo, nullptr, &instance_));
    }

    if (options.validation) {
        auto createMessenger = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
        if (!createMessenger) return core::Status::error("vkCreateDebugUtilsMessengerEXT is not available");
        messengerInfo.pNext = nullptr;
        PS_VK_CHECK(createMessenger(instance_, &messengerInfo, nullptr, &messenger_));
    }

    return core::Status::ok();
}

core::Status Context::pickPhysicalDevice(const ContextOptions& options, const std::vector<std::string>& deviceExtensions) {
    if (options.hooks.pickPhysicalDevice) {
        physicalDevice_ = options.hooks.pickPhysicalDevice(instance_);
        if (physicalDevice_ == VK_NULL_HANDLE) return core::Status::error("the pickPhysicalDevice hook returned no device");
        const std::string why = unsuitableBecause(instance_, physicalDevice_, deviceExtensions, windowSupport_, &queueFamily_);
        if (!why.empty()) {
            vkGetPhysicalDeviceProperties(physicalDevice_, &properties_);
            return core::Status::error(std::string("device '") + properties_.deviceName + "' (from the hook) " + why);
        }
    } else {
        uint32_t count = 0;
        PS_VK_CHECK(vkEnumeratePhysicalDevices(instance_, &count, nullptr));
        std::vector<VkPhysicalDevice> devices(count);
        PS_VK_CHECK(vkEnumeratePhysicalDevices(instance_, &count, devices.data()));
        std::string preferred = options.preferredDevice;
        if (const char* env = std::getenv("POSESYNTH_VK_DEVICE"); env && *env) preferred = env;
        std::string reasons;
        int bestScore = -1;
        for (VkPhysicalDevice device : devices) {
            VkPhysicalDeviceProperties props{};
            vkGetPhysicalDeviceProperties(device, &props);
            uint32_t family = 0;
            const std::string why = unsuitableBecause(instance_, device, deviceExtensions, windowSupport_, &family);
            if (!why.empty()) {
                reasons += std::string("; '") + props.deviceName + "' " + why;
                continue;
            }
            int score = typeScore(props.deviceType);
            if (!preferred.empty() && std::strstr(props.deviceName, preferred.c_str())) score += 100;
            if (score > bestScore) {
                bestScore = score;
                physicalDevice_ = device;
                queueFamily_ = family;
            }
        }
        if (physicalDevice_ == VK_NULL_HANDLE)
            return core::Status::error("no suitable Vulkan device (" + std::to_string(count) + " found" + reasons + ")");
    }
    vkGetPhysicalDeviceProperties(physicalDevice_, &properties_);
    vkGetPhysicalDeviceMemoryProperties(physicalDevice_, &memory_);

    return core::Status::ok();
}

core::Status Context::createDevice(const ContextOptions& options, const std::vector<std::string>& deviceExtensions) {
    std::vector<const char*> deviceExtensionPtrs;
    for (const std::string& e : deviceExtensions) deviceExtensionPtrs.push_back(e.c_str());
    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queueInfo{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    queueInfo.queueFamilyIndex = queueFamily_;
    queueInfo.queueCount = 1;
    queueInfo.pQueuePriorities = &priority;
    VkPhysicalDeviceVulkan13Features f13{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES};
    f13.dynamicRendering = VK_TRUE;
    f13.synchronization2 = VK_TRUE;
    VkPhysicalDeviceFeatures2 features{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, &f13, {}};
    features.features.shaderClipDistance = VK_TRUE;
    VkDeviceCreateInfo deviceInfo{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    deviceInfo.pNext = &features;
    deviceInfo.queueCreateInfoCount = 1;
    deviceInfo.pQueueCreateInfos = &queueInfo;
    deviceInfo.enabledExtensionCount = static_cast<uint32_t>(deviceExtensionPtrs.size());
    deviceInfo.ppEnabledExtensionNames = deviceExtensionPtrs.data();
    if (options.hooks.createDevice) {
        PS_VK_CHECK(options.hooks.createDevice(physicalDevice_, deviceInfo, &device_));
        if (device_ == VK_NULL_HANDLE) return core::Status::error("the createDevice hook returned no device");
    } else {
        PS_VK_CHECK(vkCreateDevice(physicalDevice_, &deviceInfo, nullptr, &device_));
    }
    vkGetDeviceQueue(device_, queueFamily_, 0, &queue_);
    log(MessageSeverity::Info, std::string("device: ") + properties_.deviceName + ", Vulkan " +
                                   versionString(properties_.apiVersion));
    return core::Status::ok();
}

Context::~Context() {
    if (device_ != VK_NULL_HANDLE) {
        vkDeviceWaitIdle(device_);
        vkDestroyDevice(device_, nullptr);
    }
    if (messenger_ != VK_NULL_HANDLE) {
        auto destroyMessenger = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
        if (destroyMessenger) destroyMessenger(instance_, messenger_, nullptr);
    }
    if (instance_ != VK_NULL_HANDLE) vkDestroyInstance(instance_, nullptr);
    if (glfwInitialised_ && --gGlfwUsers == 0) glfwTerminate();
}

uint32_t Context::findMemoryType(uint32_t typeBits, VkMemoryPropertyFlags required) const {
    for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i)
        if ((typeBits & (1u << i)) && (memory_.memoryTypes[i].propertyFlags & required) == required) return i;
    return UINT32_MAX;
}

}  // namespace posesynth::render
