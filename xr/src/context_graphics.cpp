// xr::Context, graphics: the Vulkan seam (XR_KHR_vulkan_enable2, v1 fallback) and the swapchains.
#include "context_impl.hpp"

#include <cstring>
#include <sstream>

namespace posesynth::xr {

namespace {

uint32_t toVkVersion(XrVersion v) {
    return VK_MAKE_API_VERSION(0, XR_VERSION_MAJOR(v), XR_VERSION_MINOR(v), XR_VERSION_PATCH(v));
}

std::vector<std::string> splitSpaces(const std::string& s) {
    std::vector<std::string> out;
    std::istringstream in(s);
    std::string item;
    while (in >> item) out.push_back(item);
    return out;
}

}  // namespace

core::Result<VulkanRequirements> Context::Impl::vulkanRequirements() {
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

core::Status Context::Impl::ensureRequirements() {
    if (requirementsCalled) return core::Status::ok();
    core::Result<VulkanRequirements> r = vulkanRequirements();
    return r ? core::Status::ok() : r.status();
}

core::Status Context::Impl::createVulkanInstance(const VkInstanceCreateInfo& info, VkInstance* out) {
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
    std::vector<const char*> names(info.ppEnabledExtensionNames,
                                   info.ppEnabledExtensionNames + info.enabledExtensionCount);
    for (const std::string& e : req->instanceExtensions)
        if (std::none_of(names.begin(), names.end(), [&](const char* n) { return e == n; })) names.push_back(e.c_str());
    VkInstanceCreateInfo copy = info;
    copy.enabledExtensionCount = static_cast<uint32_t>(names.size());
    copy.ppEnabledExtensionNames = names.data();
    const VkResult vr = vkCreateInstance(&copy, nullptr, out);
    return vr == VK_SUCCESS ? core::Status::ok()
                            : core::Status::error("vkCreateInstance returned " + std::to_string(vr));
}

core::Result<VkPhysicalDevice> Context::Impl::physicalDevice(VkInstance vk) {
    if (core::Status s = ensureRequirements(); !s) return s;
    VkPhysicalDevice pd = VK_NULL_HANDLE;
    if (api == GraphicsApi::VulkanEnable2) {
        XrVulkanGraphicsDeviceGetInfoKHR gi{XR_TYPE_VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR};
        gi.systemId = systemId;
        gi.vulkanInstance = vk;
        if (XR_FAILED(PS_XR(log, getDevice2(instance, &gi, &pd))))
            return core::Status::error(describe(log.lastFailure));
    } else if (XR_FAILED(PS_XR(log, getDevice1(instance, systemId, vk, &pd)))) {
        return core::Status::error(describe(log.lastFailure));
    }
    return pd;
}

core::Status Context::Impl::createVulkanDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo& info, VkDevice* out) {
    if (core::Status s = ensureRequirements(); !s) return s;
    if (api == GraphicsApi::VulkanEnable2) {
        XrVulkanDeviceCreateInfoKHR ci{XR_TYPE_VULKAN_DEVICE_CREATE_INFO_KHR};
        ci.systemId = systemId;
        ci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
        ci.vulkanPhysicalDevice = pd;
        ci.vulkanCreateInfo = &info;
        VkResult vr = VK_SUCCESS;
        if (XR_FAILED(PS_XR(log, createVkDevice2(instance, &ci, out, &vr))))
            return core::Status::error(describe(log.lastFailure));
        if (vr != VK_SUCCESS)
            return core::Status::error("xrCreateVulkanDeviceKHR: vkCreateDevice returned " + std::to_string(vr));
        return core::Status::ok();
    }
    core::Result<VulkanRequirements> req = vulkanRequirements();
    if (!req) return req.status();
    std::vector<const char*> names(info.ppEnabledExtensionNames,
                                   info.ppEnabledExtensionNames + info.enabledExtensionCount);
    for (const std::string& e : req->deviceExtensions)
        if (std::none_of(names.begin(), names.end(), [&](const char* n) { return e == n; })) names.push_back(e.c_str());
    VkDeviceCreateInfo copy = info;
    copy.enabledExtensionCount = static_cast<uint32_t>(names.size());
    copy.ppEnabledExtensionNames = names.data();
    const VkResult vr = vkCreateDevice(pd, &copy, nullptr, out);
    return vr == VK_SUCCESS ? core::Status::ok() : core::Status::error("vkCreateDevice returned " + std::to_string(vr));
}

core::Status Context::Impl::createSwapchains() {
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
        std::vector<XrSwapchainImageVulkan2KHR> imgs(count,
                                                     XrSwapchainImageVulkan2KHR{XR_TYPE_SWAPCHAIN_IMAGE_VULKAN2_KHR});
        if (XR_FAILED(
                PS_XR(log, xrEnumerateSwapchainImages(swapchainHandles[eye], count, &count,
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

int32_t Context::Impl::acquireImage(int eye) {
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

bool Context::Impl::waitImage(int eye) {
    if (eye < 0 || eye > 1 || swapchainHandles[eye] == XR_NULL_HANDLE) return false;
    XrSwapchainImageWaitInfo wi{XR_TYPE_SWAPCHAIN_IMAGE_WAIT_INFO};
    wi.timeout = options.swapchainWaitTimeoutNs;
    const XrResult r = PS_XR(log, xrWaitSwapchainImage(swapchainHandles[eye], &wi));
    if (XR_FAILED(r)) checkLoss();
    return r == XR_SUCCESS;  // XR_TIMEOUT_EXPIRED is a success code but the image is not ready
}

bool Context::Impl::releaseImage(int eye) {
    if (eye < 0 || eye > 1 || swapchainHandles[eye] == XR_NULL_HANDLE) return false;
    XrSwapchainImageReleaseInfo ri{XR_TYPE_SWAPCHAIN_IMAGE_RELEASE_INFO};
    if (XR_FAILED(PS_XR(log, xrReleaseSwapchainImage(swapchainHandles[eye], &ri)))) {
        checkLoss();
        return false;
    }
    return true;
}

}  // namespace posesynth::xr
