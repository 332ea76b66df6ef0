#pragma once
// render::Context: the Vulkan instance, physical device, device and graphics queue the renderer
// draws with. It creates them itself, or through caller-supplied hooks: with
// XR_KHR_vulkan_enable2 the OpenXR runtime must create the instance and device
// (xrCreateVulkanInstanceKHR / xrGetVulkanGraphicsDevice2KHR / xrCreateVulkanDeviceKHR), so the
// app wires these hooks to its xr layer. The renderer never sees OpenXR types.

#include "posesynth/core/result.hpp"

#include <vulkan/vulkan.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::render {

// Each hook receives exactly the create info the Context would have used itself (with the
// layers, extensions and features it needs); a hook may add to it (e.g. the OpenXR runtime's
// own extensions) and must return the Vulkan result of the creation.
struct ContextHooks {
    std::function<VkResult(const VkInstanceCreateInfo& info, VkInstance* outInstance)> createInstance;
    // Returns VK_NULL_HANDLE when no device is acceptable.
    std::function<VkPhysicalDevice(VkInstance instance)> pickPhysicalDevice;
    std::function<VkResult(VkPhysicalDevice physicalDevice, const VkDeviceCreateInfo& info, VkDevice* outDevice)>
        createDevice;
};

enum class MessageSeverity { Invalid = 0, Info, Warning, Error };

struct ContextOptions {
    std::string applicationName = "PoseSynth";
    ContextHooks hooks;  // empty members: the Context does that step itself
    // Extra extensions, e.g. the lists XR_KHR_vulkan_enable (v1) returns.
    std::vector<std::string> instanceExtensions;
    std::vector<std::string> deviceExtensions;
    // VK_LAYER_KHRONOS_validation + a VK_EXT_debug_utils messenger; counted in validationErrors()
    // and validationWarnings(). Creation fails if the layer is not installed.
    bool validation = false;
    // With validation: also the layer's synchronization validation (hazards between commands,
    // missing barriers). Slower; the tests turn it on.
    bool synchronizationValidation = false;
    // Instance/device extensions for a desktop window (GLFW surface + swapchain). Initialises GLFW;
    // fails when no display is available.
    bool windowSupport = false;
    // Substring of the device name to prefer when the Context picks the device itself
    // (default: discrete > integrated > virtual > CPU). The environment variable
    // POSESYNTH_VK_DEVICE overrides it.
    std::string preferredDevice;
    // Receives every validation / Context message; default: stderr for warnings and errors.
    std::function<void(MessageSeverity, std::string_view)> log;
};

// Splits a space-separated extension list (what XR_KHR_vulkan_enable v1's
// xrGetVulkanInstanceExtensionsKHR / xrGetVulkanDeviceExtensionsKHR return) into names; empty
// entries are dropped.
std::vector<std::string> splitExtensionList(std::string_view spaceSeparated);

class Context {
public:
    static core::Result<std::unique_ptr<Context>> create(const ContextOptions& options);
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    VkInstance instance() const { return instance_; }
    VkPhysicalDevice physicalDevice() const { return physicalDevice_; }
    VkDevice device() const { return device_; }
    VkQueue queue() const { return queue_; }
    uint32_t queueFamily() const { return queueFamily_; }
    const VkPhysicalDeviceProperties& deviceProperties() const { return properties_; }
    bool windowSupport() const { return windowSupport_; }
    bool validationEnabled() const { return messenger_ != VK_NULL_HANDLE; }

    // Validation messages counted since creation (all zero when validation is off).
    uint32_t validationErrors() const { return errors_.load(); }
    uint32_t validationWarnings() const { return warnings_.load(); }
    // The first validation error's text (empty if none), for test failure messages.
    std::string firstValidationError() const;

    void log(MessageSeverity severity, std::string_view message) const;
    // Memory type index with all `required` flags among `typeBits`, or UINT32_MAX.
    uint32_t findMemoryType(uint32_t typeBits, VkMemoryPropertyFlags required) const;

private:
    Context() = default;
    core::Status doCreate(const ContextOptions& options);
    // doCreate's steps.
    core::Status checkInstanceSupport(const ContextOptions& options, const std::vector<std::string>& instanceExtensions,
                                      std::vector<const char*>& layers);
    core::Status createInstance(const ContextOptions& options, const std::vector<std::string>& instanceExtensions);
    core::Status pickPhysicalDevice(const ContextOptions& options, const std::vector<std::string>& deviceExtensions);
    core::Status createDevice(const ContextOptions& options, const std::vector<std::string>& deviceExtensions);
    static VKAPI_ATTR VkBool32 VKAPI_CALL debugCallback(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                        VkDebugUtilsMessageTypeFlagsEXT types,
                                                        const VkDebugUtilsMessengerCallbackDataEXT* data,
                                                        void* user);

    VkInstance instance_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    VkPhysicalDevice physicalDevice_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t queueFamily_ = 0;
    VkPhysicalDeviceProperties properties_{};
    VkPhysicalDeviceMemoryProperties memory_{};
    bool windowSupport_ = false;
    bool glfwInitialised_ = false;
    std::function<void(MessageSeverity, std::string_view)> log_;
    std::atomic<uint32_t> errors_{0};
    std::atomic<uint32_t> warnings_{0};
    std::string firstError_;  // written once, under the first error
    std::atomic<bool> haveFirstError_{false};
};

}  // namespace posesynth::render
