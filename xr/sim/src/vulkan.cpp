// XR_KHR_vulkan_enable2 (and a minimal XR_KHR_vulkan_enable), swapchains on the app's VkDevice,
// and PNG capture of submitted images. The runtime does not link libvulkan: it calls Vulkan through
// the vkGetInstanceProcAddr the app handed to xrCreateVulkanInstanceKHR (or, for vulkan_enable v1
// apps that never pass one, the loader's symbol found with dlopen).
#include "functions.hpp"

#include <algorithm>

#include <png.h>

#include <dlfcn.h>

#include <cstdio>
#include <cstring>

namespace posesynth::xrsim {
namespace {

constexpr int64_t kColorFormats[] = {VK_FORMAT_R8G8B8A8_SRGB, VK_FORMAT_B8G8R8A8_SRGB, VK_FORMAT_R8G8B8A8_UNORM,
                                     VK_FORMAT_B8G8R8A8_UNORM};
constexpr int64_t kDepthFormats[] = {VK_FORMAT_D32_SFLOAT, VK_FORMAT_D16_UNORM};

bool isDepth(int64_t f) {
    for (int64_t d : kDepthFormats)
        if (d == f) return true;
    return false;
}

PFN_vkGetInstanceProcAddr systemGetInstanceProcAddr() {
    static PFN_vkGetInstanceProcAddr fn = []() -> PFN_vkGetInstanceProcAddr {
        void* lib = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
        if (!lib) return nullptr;
        return reinterpret_cast<PFN_vkGetInstanceProcAddr>(dlsym(lib, "vkGetInstanceProcAddr"));
    }();
    return fn;
}

PFN_vkGetInstanceProcAddr appLoader(const Instance& inst) {
    return inst.appVkGetInstanceProcAddr ? inst.appVkGetInstanceProcAddr : systemGetInstanceProcAddr();
}

XrResult checkSystem(XrInstance instance, XrSystemId systemId, Instance*& inst) {
    if (XrResult r = checkInstance(instance, inst); r != XR_SUCCESS) return r;
    if (systemId != kSystemId) return XR_ERROR_SYSTEM_INVALID;
    return XR_SUCCESS;
}

uint32_t findMemoryType(const VulkanBinding& vk, uint32_t bits, VkMemoryPropertyFlags flags) {
    VkPhysicalDeviceMemoryProperties props{};
    vk.fn.getMemoryProperties(vk.physicalDevice, &props);
    for (uint32_t i = 0; i < props.memoryTypeCount; ++i)
        if ((bits & (1u << i)) && (props.memoryTypes[i].propertyFlags & flags) == flags) return i;
    return UINT32_MAX;
}

bool submitAndWait(VulkanBinding& vk) {
    VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &vk.cmd;
    if (vk.fn.resetFences(vk.device, 1, &vk.fence) != VK_SUCCESS) return false;
    if (vk.fn.queueSubmit(vk.queue, 1, &submit, vk.fence) != VK_SUCCESS) return false;
    return vk.fn.waitForFences(vk.device, 1, &vk.fence, VK_TRUE, 10'000'000'000ULL) == VK_SUCCESS;
}

bool beginCommands(VulkanBinding& vk) {
    if (vk.fn.resetCommandBuffer(vk.cmd, 0) != VK_SUCCESS) return false;
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    return vk.fn.beginCommandBuffer(vk.cmd, &begin) == VK_SUCCESS;
}

void barrier(VulkanBinding& vk, VkImage image, VkImageAspectFlags aspect, uint32_t layers, VkImageLayout from, VkImageLayout to,
             VkAccessFlags srcAccess, VkAccessFlags dstAccess) {
    VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
    b.srcAccessMask = srcAccess;
    b.dstAccessMask = dstAccess;
    b.oldLayout = from;
    b.newLayout = to;
    b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.image = image;
    b.subresourceRange = {aspect, 0, VK_REMAINING_MIP_LEVELS, 0, layers};
    vk.fn.cmdPipelineBarrier(vk.cmd, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0,
                             nullptr, 1, &b);
}

bool writePng(const std::string& file, uint32_t width, uint32_t height, const uint8_t* rgba, std::string& error) {
    FILE* f = std::fopen(file.c_str(), "wb");
    if (!f) {
        error = "cannot open for writing";
        return false;
    }
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        std::fclose(f);
        error = "libpng failed";
        return false;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, width, height, 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    // Captures are for checking, not archiving: fast settings (a 720x800 eye in a few ms).
    png_set_compression_level(png, 1);
    png_set_filter(png, 0, PNG_FILTER_NONE);
    png_write_info(png, info);
    for (uint32_t y = 0; y < height; ++y) png_write_row(png, const_cast<png_bytep>(rgba + static_cast<size_t>(y) * width * 4));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return std::fclose(f) == 0;
}

}  // namespace

// ---- XR_KHR_vulkan_enable2 ----

XrResult xrGetVulkanGraphicsRequirements2KHR(XrInstance instance, XrSystemId systemId, XrGraphicsRequirementsVulkanKHR* req) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkSystem(instance, systemId, inst); r != XR_SUCCESS) return r;
    if (!req || req->type != XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN2_KHR) return XR_ERROR_VALIDATION_FAILURE;
    req->minApiVersionSupported = XR_MAKE_VERSION(1, 0, 0);
    req->maxApiVersionSupported = XR_MAKE_VERSION(1, 3, 0);
    inst->requirementsQueried = true;
    return XR_SUCCESS;
}

XrResult xrGetVulkanGraphicsRequirementsKHR(XrInstance instance, XrSystemId systemId, XrGraphicsRequirementsVulkanKHR* req) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkSystem(instance, systemId, inst); r != XR_SUCCESS) return r;
    if (!req || req->type != XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN_KHR) return XR_ERROR_VALIDATION_FAILURE;
    req->minApiVersionSupported = XR_MAKE_VERSION(1, 0, 0);
    req->maxApiVersionSupported = XR_MAKE_VERSION(1, 3, 0);
    inst->requirementsQueried = true;
    return XR_SUCCESS;
}

XrResult xrCreateVulkanInstanceKHR(XrInstance instance, const XrVulkanInstanceCreateInfoKHR* info, VkInstance* vkInstance,
                                   VkResult* vkResult) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (!info) return XR_ERROR_VALIDATION_FAILURE;
    if (XrResult r = checkSystem(instance, info->systemId, inst); r != XR_SUCCESS) return r;
    if (info->type != XR_TYPE_VULKAN_INSTANCE_CREATE_INFO_KHR || !vkInstance || !vkResult || !info->pfnGetInstanceProcAddr ||
        !info->vulkanCreateInfo || info->createFlags != 0)
        return XR_ERROR_VALIDATION_FAILURE;
    auto create = reinterpret_cast<PFN_vkCreateInstance>(info->pfnGetInstanceProcAddr(VK_NULL_HANDLE, "vkCreateInstance"));
    if (!create) return XR_ERROR_RUNTIME_FAILURE;
    *vkResult = create(info->vulkanCreateInfo, info->vulkanAllocator, vkInstance);
    if (*vkResult != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    inst->appVkGetInstanceProcAddr = info->pfnGetInstanceProcAddr;
    inst->appVkInstance = *vkInstance;
    inst->enable2Instance = *vkInstance;
    inst->chosenPhysicalDevice = VK_NULL_HANDLE;
    inst->enable2Device = VK_NULL_HANDLE;
    return XR_SUCCESS;
}

namespace {
XrResult pickPhysicalDevice(Instance& inst, VkInstance vkInstance, VkPhysicalDevice* out) {
    if (!vkInstance || !out) return XR_ERROR_VALIDATION_FAILURE;
    inst.appVkInstance = vkInstance;
    PFN_vkGetInstanceProcAddr gipa = appLoader(inst);
    if (!gipa) return XR_ERROR_RUNTIME_FAILURE;
    auto enumerate = reinterpret_cast<PFN_vkEnumeratePhysicalDevices>(gipa(vkInstance, "vkEnumeratePhysicalDevices"));
    if (!enumerate) return XR_ERROR_RUNTIME_FAILURE;
    uint32_t count = 1;
    VkPhysicalDevice device = VK_NULL_HANDLE;
    const VkResult r = enumerate(vkInstance, &count, &device);
    if ((r != VK_SUCCESS && r != VK_INCOMPLETE) || count == 0) return XR_ERROR_RUNTIME_FAILURE;
    *out = device;
    inst.chosenPhysicalDevice = device;
    return XR_SUCCESS;
}
}  // namespace

XrResult xrGetVulkanGraphicsDevice2KHR(XrInstance instance, const XrVulkanGraphicsDeviceGetInfoKHR* info,
                                       VkPhysicalDevice* physicalDevice) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (!info) return XR_ERROR_VALIDATION_FAILURE;
    if (XrResult r = checkSystem(instance, info->systemId, inst); r != XR_SUCCESS) return r;
    if (info->type != XR_TYPE_VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR) return XR_ERROR_VALIDATION_FAILURE;
    // As Monado: only for the VkInstance that xrCreateVulkanInstanceKHR made on this XrInstance.
    if (!inst->enable2Instance || info->vulkanInstance != inst->enable2Instance) return XR_ERROR_VALIDATION_FAILURE;
    return pickPhysicalDevice(*inst, info->vulkanInstance, physicalDevice);
}

XrResult xrGetVulkanGraphicsDeviceKHR(XrInstance instance, XrSystemId systemId, VkInstance vkInstance, VkPhysicalDevice* out) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkSystem(instance, systemId, inst); r != XR_SUCCESS) return r;
    return pickPhysicalDevice(*inst, vkInstance, out);
}

XrResult xrCreateVulkanDeviceKHR(XrInstance instance, const XrVulkanDeviceCreateInfoKHR* info, VkDevice* vkDevice,
                                 VkResult* vkResult) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (!info) return XR_ERROR_VALIDATION_FAILURE;
    if (XrResult r = checkSystem(instance, info->systemId, inst); r != XR_SUCCESS) return r;
    if (info->type != XR_TYPE_VULKAN_DEVICE_CREATE_INFO_KHR || !vkDevice || !vkResult || !info->pfnGetInstanceProcAddr ||
        !info->vulkanCreateInfo || !info->vulkanPhysicalDevice || info->createFlags != 0)
        return XR_ERROR_VALIDATION_FAILURE;
    // As Monado: only on the instance xrCreateVulkanInstanceKHR made here, for the physical device
    // xrGetVulkanGraphicsDevice2KHR chose for it.
    if (!inst->enable2Instance || !inst->chosenPhysicalDevice || info->vulkanPhysicalDevice != inst->chosenPhysicalDevice)
        return XR_ERROR_VALIDATION_FAILURE;
    auto create = reinterpret_cast<PFN_vkCreateDevice>(info->pfnGetInstanceProcAddr(inst->enable2Instance, "vkCreateDevice"));
    if (!create) return XR_ERROR_RUNTIME_FAILURE;
    *vkResult = create(info->vulkanPhysicalDevice, info->vulkanCreateInfo, info->vulkanAllocator, vkDevice);
    if (*vkResult != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    inst->enable2Device = *vkDevice;
    return XR_SUCCESS;
}

XrResult xrGetVulkanInstanceExtensionsKHR(XrInstance instance, XrSystemId systemId, uint32_t capacity, uint32_t* count,
                                          char* buffer) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkSystem(instance, systemId, inst); r != XR_SUCCESS) return r;
    return copyString("", capacity, count, buffer);
}

XrResult xrGetVulkanDeviceExtensionsKHR(XrInstance instance, XrSystemId systemId, uint32_t capacity, uint32_t* count,
                                        char* buffer) {
    std::lock_guard lock(runtime().mutex);
    Instance* inst = nullptr;
    if (XrResult r = checkSystem(instance, systemId, inst); r != XR_SUCCESS) return r;
    return copyString("", capacity, count, buffer);
}

// ---- session binding ----

XrResult initVulkanBinding(Session& s, const XrGraphicsBindingVulkanKHR& binding) {
    VulkanBinding& vk = s.vk;
    if (!binding.instance || !binding.physicalDevice || !binding.device) return XR_ERROR_GRAPHICS_DEVICE_INVALID;
    // The binding must name what this XrInstance chose and made (Monado checks the same): the
    // physical device of xrGetVulkanGraphicsDevice(2)KHR and, through vulkan_enable2, the instance
    // and device of xrCreateVulkanInstanceKHR / xrCreateVulkanDeviceKHR.
    const Instance& inst = *s.instance;
    if (binding.physicalDevice != inst.chosenPhysicalDevice) return XR_ERROR_VALIDATION_FAILURE;
    const bool enable2Only =
        inst.ext[static_cast<size_t>(Ext::VulkanEnable2)] && !inst.ext[static_cast<size_t>(Ext::VulkanEnable)];
    if ((enable2Only || inst.enable2Instance) &&
        (binding.instance != inst.enable2Instance || binding.device != inst.enable2Device))
        return XR_ERROR_VALIDATION_FAILURE;
    vk.instance = binding.instance;
    vk.physicalDevice = binding.physicalDevice;
    vk.device = binding.device;
    vk.queueFamily = binding.queueFamilyIndex;
    vk.queueIndex = binding.queueIndex;
    VulkanFns& f = vk.fn;
    f.getInstanceProcAddr = appLoader(*s.instance);
    if (!f.getInstanceProcAddr) return XR_ERROR_RUNTIME_FAILURE;
    f.getDeviceProcAddr = reinterpret_cast<PFN_vkGetDeviceProcAddr>(f.getInstanceProcAddr(vk.instance, "vkGetDeviceProcAddr"));
    f.getMemoryProperties = reinterpret_cast<PFN_vkGetPhysicalDeviceMemoryProperties>(
        f.getInstanceProcAddr(vk.instance, "vkGetPhysicalDeviceMemoryProperties"));
    if (!f.getDeviceProcAddr || !f.getMemoryProperties) return XR_ERROR_RUNTIME_FAILURE;
    bool missing = false;
    auto load = [&](auto& fn, const char* name) {
        fn = reinterpret_cast<std::remove_reference_t<decltype(fn)>>(f.getDeviceProcAddr(vk.device, name));
        missing = missing || !fn;
    };
    load(f.getDeviceQueue, "vkGetDeviceQueue");
    load(f.createImage, "vkCreateImage");
    load(f.destroyImage, "vkDestroyImage");
    load(f.imageRequirements, "vkGetImageMemoryRequirements");
    load(f.allocateMemory, "vkAllocateMemory");
    load(f.freeMemory, "vkFreeMemory");
    load(f.bindImageMemory, "vkBindImageMemory");
    load(f.createBuffer, "vkCreateBuffer");
    load(f.destroyBuffer, "vkDestroyBuffer");
    load(f.bufferRequirements, "vkGetBufferMemoryRequirements");
    load(f.bindBufferMemory, "vkBindBufferMemory");
    load(f.mapMemory, "vkMapMemory");
    load(f.unmapMemory, "vkUnmapMemory");
    load(f.createCommandPool, "vkCreateCommandPool");
    load(f.destroyCommandPool, "vkDestroyCommandPool");
    load(f.allocateCommandBuffers, "vkAllocateCommandBuffers");
    load(f.beginCommandBuffer, "vkBeginCommandBuffer");
    load(f.endCommandBuffer, "vkEndCommandBuffer");
    load(f.resetCommandBuffer, "vkResetCommandBuffer");
    load(f.cmdPipelineBarrier, "vkCmdPipelineBarrier");
    load(f.cmdCopyImageToBuffer, "vkCmdCopyImageToBuffer");
    load(f.queueSubmit, "vkQueueSubmit");
    load(f.createFence, "vkCreateFence");
    load(f.destroyFence, "vkDestroyFence");
    load(f.waitForFences, "vkWaitForFences");
    load(f.resetFences, "vkResetFences");
    load(f.deviceWaitIdle, "vkDeviceWaitIdle");
    if (missing) return XR_ERROR_RUNTIME_FAILURE;
    f.getDeviceQueue(vk.device, vk.queueFamily, vk.queueIndex, &vk.queue);
    if (!vk.queue) return XR_ERROR_GRAPHICS_DEVICE_INVALID;
    VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pool.queueFamilyIndex = vk.queueFamily;
    if (f.createCommandPool(vk.device, &pool, nullptr, &vk.pool) != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = vk.pool;
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    if (f.allocateCommandBuffers(vk.device, &alloc, &vk.cmd) != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    VkFenceCreateInfo fence{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    if (f.createFence(vk.device, &fence, nullptr, &vk.fence) != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    if (f.createFence(vk.device, &fence, nullptr, &vk.paceFence) != VK_SUCCESS) return XR_ERROR_RUNTIME_FAILURE;
    vk.valid = true;
    return XR_SUCCESS;
}

void destroyVulkanBinding(Session& s) {
    VulkanBinding& vk = s.vk;
    if (!vk.device || !vk.fn.destroyFence) return;
    if (vk.queue && vk.fn.deviceWaitIdle) vk.fn.deviceWaitIdle(vk.device);
    if (vk.fence) vk.fn.destroyFence(vk.device, vk.fence, nullptr);
    if (vk.paceFence) vk.fn.destroyFence(vk.device, vk.paceFence, nullptr);
    if (vk.pool) vk.fn.destroyCommandPool(vk.device, vk.pool, nullptr);
    vk = VulkanBinding{};
}

void destroySwapchainResources(Swapchain& sc) {
    VulkanBinding& vk = sc.session->vk;
    if (!vk.valid) return;
    vk.fn.deviceWaitIdle(vk.device);
    for (uint32_t i = 0; i < kSwapchainImageCount; ++i) {
        if (sc.images[i]) vk.fn.destroyImage(vk.device, sc.images[i], nullptr);
        if (sc.memory[i]) vk.fn.freeMemory(vk.device, sc.memory[i], nullptr);
    }
    if (sc.staging) vk.fn.destroyBuffer(vk.device, sc.staging, nullptr);
    if (sc.stagingMemory) vk.fn.freeMemory(vk.device, sc.stagingMemory, nullptr);
    sc.images = {};
    sc.memory = {};
    sc.staging = VK_NULL_HANDLE;
    sc.stagingMemory = VK_NULL_HANDLE;
}

// ---- swapchains ----

XrResult xrEnumerateSwapchainFormats(XrSession session, uint32_t capacity, uint32_t* count, int64_t* formats) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!s->vk.valid) return twoCall(capacity, count, formats, 0u, [](int64_t&, uint32_t) {});
    constexpr uint32_t n = std::size(kColorFormats) + std::size(kDepthFormats);
    return twoCall(capacity, count, formats, n, [](int64_t& f, uint32_t i) {
        f = i < std::size(kColorFormats) ? kColorFormats[i] : kDepthFormats[i - std::size(kColorFormats)];
    });
}

XrResult xrCreateSwapchain(XrSession session, const XrSwapchainCreateInfo* info, XrSwapchain* out) {
    std::lock_guard lock(runtime().mutex);
    Session* s = nullptr;
    if (XrResult r = checkSession(session, s); r != XR_SUCCESS) return r;
    if (!info || !out || info->type != XR_TYPE_SWAPCHAIN_CREATE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (!s->vk.valid) return XR_ERROR_FEATURE_UNSUPPORTED;  // headless session: no images
    bool known = isDepth(info->format);
    for (int64_t f : kColorFormats) known = known || f == info->format;
    if (!known) return XR_ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED;
    if (info->createFlags & ~(XR_SWAPCHAIN_CREATE_PROTECTED_CONTENT_BIT | XR_SWAPCHAIN_CREATE_STATIC_IMAGE_BIT))
        return XR_ERROR_VALIDATION_FAILURE;
    if (info->createFlags & XR_SWAPCHAIN_CREATE_PROTECTED_CONTENT_BIT) return XR_ERROR_FEATURE_UNSUPPORTED;
    const Settings& st = s->instance->settings;
    if (info->sampleCount != 1 || info->faceCount != 1 || info->arraySize == 0 || info->mipCount == 0 || info->width == 0 ||
        info->height == 0 || info->width > st.width * 2 || info->height > st.height * 2 || info->arraySize > 16)
        return XR_ERROR_VALIDATION_FAILURE;
    const bool depth = isDepth(info->format);
    VkImageUsageFlags usage = VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_COLOR_ATTACHMENT_BIT) usage |= VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT) usage |= VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_UNORDERED_ACCESS_BIT) usage |= VK_IMAGE_USAGE_STORAGE_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_TRANSFER_DST_BIT) usage |= VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_SAMPLED_BIT) usage |= VK_IMAGE_USAGE_SAMPLED_BIT;
    if (info->usageFlags & XR_SWAPCHAIN_USAGE_INPUT_ATTACHMENT_BIT_MND) usage |= VK_IMAGE_USAGE_INPUT_ATTACHMENT_BIT;
    if (depth && (usage & VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT)) return XR_ERROR_VALIDATION_FAILURE;
    if (!depth && (usage & VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT)) return XR_ERROR_VALIDATION_FAILURE;
    if (!depth) usage |= VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT;  // handed out in COLOR_ATTACHMENT_OPTIMAL
    else usage |= VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT;

    Swapchain* sc = create<Swapchain>(Kind::Swapchain);
    sc->session = s;
    sc->info = *info;
    sc->info.next = nullptr;
    sc->depth = depth;
    VulkanBinding& vk = s->vk;
    auto fail = [&](XrResult r) {
        destroySwapchainResources(*sc);
        destroyObject(sc);
        return r;
    };
    const VkImageAspectFlags aspect = depth ? VK_IMAGE_ASPECT_DEPTH_BIT : VK_IMAGE_ASPECT_COLOR_BIT;
    const VkImageLayout layout = depth ? VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL : VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    for (uint32_t i = 0; i < kSwapchainImageCount; ++i) {
        VkImageCreateInfo ci{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
        ci.imageType = VK_IMAGE_TYPE_2D;
        ci.format = static_cast<VkFormat>(info->format);
        ci.extent = {info->width, info->height, 1};
        ci.mipLevels = info->mipCount;
        ci.arrayLayers = info->arraySize;
        ci.samples = VK_SAMPLE_COUNT_1_BIT;
        ci.tiling = VK_IMAGE_TILING_OPTIMAL;
        ci.usage = usage;
        ci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
        ci.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        if (info->usageFlags & XR_SWAPCHAIN_USAGE_MUTABLE_FORMAT_BIT) ci.flags |= VK_IMAGE_CREATE_MUTABLE_FORMAT_BIT;
        if (vk.fn.createImage(vk.device, &ci, nullptr, &sc->images[i]) != VK_SUCCESS) return fail(XR_ERROR_RUNTIME_FAILURE);
        VkMemoryRequirements req{};
        vk.fn.imageRequirements(vk.device, sc->images[i], &req);
        VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        ai.allocationSize = req.size;
        ai.memoryTypeIndex = findMemoryType(vk, req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
        if (ai.memoryTypeIndex == UINT32_MAX) ai.memoryTypeIndex = findMemoryType(vk, req.memoryTypeBits, 0);
        if (ai.memoryTypeIndex == UINT32_MAX || vk.fn.allocateMemory(vk.device, &ai, nullptr, &sc->memory[i]) != VK_SUCCESS ||
            vk.fn.bindImageMemory(vk.device, sc->images[i], sc->memory[i], 0) != VK_SUCCESS)
            return fail(XR_ERROR_RUNTIME_FAILURE);
    }
    // Hand the images out in the attachment layout: one transition now, apps return them so.
    if (!beginCommands(vk)) return fail(XR_ERROR_RUNTIME_FAILURE);
    for (uint32_t i = 0; i < kSwapchainImageCount; ++i)
        barrier(vk, sc->images[i], aspect, info->arraySize, VK_IMAGE_LAYOUT_UNDEFINED, layout, 0,
                depth ? VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT : VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT);
    if (vk.fn.endCommandBuffer(vk.cmd) != VK_SUCCESS || !submitAndWait(vk)) return fail(XR_ERROR_RUNTIME_FAILURE);
    s->swapchains.push_back(sc);
    *out = toHandle<XrSwapchain>(sc);
    return XR_SUCCESS;
}

XrResult xrDestroySwapchain(XrSwapchain swapchain) {
    std::lock_guard lock(runtime().mutex);
    Swapchain* sc = lookupHandle<Swapchain>(swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    destroySwapchainResources(*sc);
    auto& list = sc->session->swapchains;
    list.erase(std::remove(list.begin(), list.end(), sc), list.end());
    destroyObject(sc);
    return XR_SUCCESS;
}

XrResult xrEnumerateSwapchainImages(XrSwapchain swapchain, uint32_t capacity, uint32_t* count, XrSwapchainImageBaseHeader* images) {
    std::lock_guard lock(runtime().mutex);
    Swapchain* sc = lookupHandle<Swapchain>(swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    if (sc->session->instance->lost) return XR_ERROR_INSTANCE_LOST;
    if (!count) return XR_ERROR_VALIDATION_FAILURE;
    *count = kSwapchainImageCount;
    if (capacity == 0) return XR_SUCCESS;
    if (capacity < kSwapchainImageCount) return XR_ERROR_SIZE_INSUFFICIENT;
    if (!images) return XR_ERROR_VALIDATION_FAILURE;
    auto* vkImages = reinterpret_cast<XrSwapchainImageVulkanKHR*>(images);
    for (uint32_t i = 0; i < kSwapchainImageCount; ++i) {
        if (vkImages[i].type != XR_TYPE_SWAPCHAIN_IMAGE_VULKAN_KHR) return XR_ERROR_VALIDATION_FAILURE;
        vkImages[i].image = sc->images[i];
    }
    return XR_SUCCESS;
}

XrResult xrAcquireSwapchainImage(XrSwapchain swapchain, const XrSwapchainImageAcquireInfo* info, uint32_t* index) {
    std::lock_guard lock(runtime().mutex);
    Swapchain* sc = lookupHandle<Swapchain>(swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    if (sc->session->instance->lost) return XR_ERROR_INSTANCE_LOST;
    if ((info && info->type != XR_TYPE_SWAPCHAIN_IMAGE_ACQUIRE_INFO) || !index) return XR_ERROR_VALIDATION_FAILURE;
    if (sc->acquiredCount == kSwapchainImageCount) return XR_ERROR_CALL_ORDER_INVALID;
    if ((sc->info.createFlags & XR_SWAPCHAIN_CREATE_STATIC_IMAGE_BIT) && sc->lastReleased >= 0) return XR_ERROR_CALL_ORDER_INVALID;
    // Round robin after the most recently acquired one.
    uint32_t next = 0;
    if (sc->acquiredCount > 0) next = (sc->acquired[sc->acquiredCount - 1] + 1) % kSwapchainImageCount;
    else if (sc->lastReleased >= 0) next = (static_cast<uint32_t>(sc->lastReleased) + 1) % kSwapchainImageCount;
    sc->acquired[sc->acquiredCount++] = next;
    *index = next;
    return XR_SUCCESS;
}

XrResult xrWaitSwapchainImage(XrSwapchain swapchain, const XrSwapchainImageWaitInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Swapchain* sc = lookupHandle<Swapchain>(swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    if (sc->session->instance->lost) return XR_ERROR_INSTANCE_LOST;
    if (!info || info->type != XR_TYPE_SWAPCHAIN_IMAGE_WAIT_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (sc->waited >= 0 || sc->acquiredCount == 0) return XR_ERROR_CALL_ORDER_INVALID;
    sc->waited = static_cast<int>(sc->acquired[0]);
    return XR_SUCCESS;
}

XrResult xrReleaseSwapchainImage(XrSwapchain swapchain, const XrSwapchainImageReleaseInfo* info) {
    std::lock_guard lock(runtime().mutex);
    Swapchain* sc = lookupHandle<Swapchain>(swapchain, Kind::Swapchain);
    if (!sc) return XR_ERROR_HANDLE_INVALID;
    if (sc->session->instance->lost) return XR_ERROR_INSTANCE_LOST;
    if (info && info->type != XR_TYPE_SWAPCHAIN_IMAGE_RELEASE_INFO) return XR_ERROR_VALIDATION_FAILURE;
    if (sc->waited < 0) return XR_ERROR_CALL_ORDER_INVALID;
    sc->lastReleased = sc->waited;
    sc->waited = -1;
    for (uint32_t i = 1; i < sc->acquiredCount; ++i) sc->acquired[i - 1] = sc->acquired[i];
    --sc->acquiredCount;
    return XR_SUCCESS;
}

// ---- capture ----

bool captureImage(Session& s, Swapchain& sc, uint32_t image, const XrRect2Di& rect, uint32_t arrayIndex, const std::string& file,
                  std::string& error) {
    VulkanBinding& vk = s.vk;
    if (sc.depth) {
        error = "depth swapchains are not captured";
        return false;
    }
    const VkDeviceSize size = static_cast<VkDeviceSize>(sc.info.width) * sc.info.height * 4;
    if (!sc.staging) {
        VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
        bi.size = size;
        bi.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
        bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
        if (vk.fn.createBuffer(vk.device, &bi, nullptr, &sc.staging) != VK_SUCCESS) return error = "vkCreateBuffer failed", false;
        VkMemoryRequirements req{};
        vk.fn.bufferRequirements(vk.device, sc.staging, &req);
        VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        ai.allocationSize = req.size;
        ai.memoryTypeIndex =
            findMemoryType(vk, req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
        if (ai.memoryTypeIndex == UINT32_MAX || vk.fn.allocateMemory(vk.device, &ai, nullptr, &sc.stagingMemory) != VK_SUCCESS ||
            vk.fn.bindBufferMemory(vk.device, sc.staging, sc.stagingMemory, 0) != VK_SUCCESS)
            return error = "staging memory allocation failed", false;
        sc.stagingSize = size;
    }
    if (!beginCommands(vk)) return error = "vkBeginCommandBuffer failed", false;
    const VkImage img = sc.images[image];
    barrier(vk, img, VK_IMAGE_ASPECT_COLOR_BIT, sc.info.arraySize, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
            VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT, VK_ACCESS_TRANSFER_READ_BIT);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, arrayIndex, 1};
    region.imageExtent = {sc.info.width, sc.info.height, 1};
    vk.fn.cmdCopyImageToBuffer(vk.cmd, img, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, sc.staging, 1, &region);
    barrier(vk, img, VK_IMAGE_ASPECT_COLOR_BIT, sc.info.arraySize, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
            VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_ACCESS_TRANSFER_READ_BIT,
            VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_READ_BIT);
    if (vk.fn.endCommandBuffer(vk.cmd) != VK_SUCCESS || !submitAndWait(vk)) return error = "copy submission failed", false;
    void* mapped = nullptr;
    if (vk.fn.mapMemory(vk.device, sc.stagingMemory, 0, size, 0, &mapped) != VK_SUCCESS) return error = "vkMapMemory failed", false;
    const bool bgra = sc.info.format == VK_FORMAT_B8G8R8A8_SRGB || sc.info.format == VK_FORMAT_B8G8R8A8_UNORM;
    const auto* src = static_cast<const uint8_t*>(mapped);
    std::vector<uint8_t> rgba(static_cast<size_t>(rect.extent.width) * rect.extent.height * 4);
    for (int32_t y = 0; y < rect.extent.height; ++y) {
        const uint8_t* row = src + (static_cast<size_t>(y + rect.offset.y) * sc.info.width + rect.offset.x) * 4;
        uint8_t* dst = rgba.data() + static_cast<size_t>(y) * rect.extent.width * 4;
        for (int32_t x = 0; x < rect.extent.width; ++x) {
            dst[x * 4 + 0] = row[x * 4 + (bgra ? 2 : 0)];
            dst[x * 4 + 1] = row[x * 4 + 1];
            dst[x * 4 + 2] = row[x * 4 + (bgra ? 0 : 2)];
            dst[x * 4 + 3] = row[x * 4 + 3];
        }
    }
    vk.fn.unmapMemory(vk.device, sc.stagingMemory);
    return writePng(file, static_cast<uint32_t>(rect.extent.width), static_cast<uint32_t>(rect.extent.height), rgba.data(), error);
}

}  // namespace posesynth::xrsim
