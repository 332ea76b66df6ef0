// xr/sim with XR_KHR_vulkan_enable2 on lavapipe: instance and device through the runtime,
// swapchain order rules, a cleared image submitted in a projection layer, captured as PNG and
// read back.
#include <vulkan/vulkan.h>
#define XR_USE_GRAPHICS_API_VULKAN
#include "sim_test_support.hpp"

#include <openxr/openxr_platform.h>
#include <png.h>

#include <array>
#include <cstring>

using simtest::SimTest;

namespace {

struct Png {
    uint32_t width = 0, height = 0;
    std::vector<uint8_t> rgba;
};

bool readPng(const std::filesystem::path& file, Png& out) {
    png_image image{};
    image.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&image, file.c_str())) return false;
    image.format = PNG_FORMAT_RGBA;
    out.width = image.width;
    out.height = image.height;
    out.rgba.resize(PNG_IMAGE_SIZE(image));
    const bool ok = png_image_finish_read(&image, nullptr, out.rgba.data(), 0, nullptr) != 0;
    png_image_free(&image);
    return ok;
}

class SimVulkanTest : public SimTest {
protected:
    void TearDown() override {
        for (XrSwapchain sc : swapchains_) xrDestroySwapchain(sc);
        if (session_) xrDestroySession(session_);
        session_ = XR_NULL_HANDLE;
        if (device_) {
            vkDeviceWaitIdle(device_);
            if (pool_) vkDestroyCommandPool(device_, pool_, nullptr);
            if (fence_) vkDestroyFence(device_, fence_, nullptr);
            vkDestroyDevice(device_, nullptr);
        }
        if (vkInstance_) vkDestroyInstance(vkInstance_, nullptr);
        SimTest::TearDown();
    }

    void createVulkanSession() {
        ASSERT_EQ(createInstance({XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME}), XR_SUCCESS);
        const XrSystemId sys = system();
        auto requirements = proc<PFN_xrGetVulkanGraphicsRequirements2KHR>("xrGetVulkanGraphicsRequirements2KHR");
        auto createVkInstance = proc<PFN_xrCreateVulkanInstanceKHR>("xrCreateVulkanInstanceKHR");
        auto graphicsDevice = proc<PFN_xrGetVulkanGraphicsDevice2KHR>("xrGetVulkanGraphicsDevice2KHR");
        auto createVkDevice = proc<PFN_xrCreateVulkanDeviceKHR>("xrCreateVulkanDeviceKHR");

        // Without the requirements call first, a Vulkan session is refused.
        XrGraphicsBindingVulkan2KHR early{XR_TYPE_GRAPHICS_BINDING_VULKAN2_KHR};
        XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO, &early};
        si.systemId = sys;
        XrSession s = XR_NULL_HANDLE;
        EXPECT_EQ(xrCreateSession(instance_, &si, &s), XR_ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);

        XrGraphicsRequirementsVulkan2KHR req{XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN2_KHR};
        ASSERT_EQ(requirements(instance_, sys, &req), XR_SUCCESS);
        EXPECT_LE(req.minApiVersionSupported, XR_MAKE_VERSION(1, 1, 0));

        VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
        app.pApplicationName = "xr_sim_vulkan_test";
        app.apiVersion = VK_API_VERSION_1_1;
        VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
        ici.pApplicationInfo = &app;
        XrVulkanInstanceCreateInfoKHR xci{XR_TYPE_VULKAN_INSTANCE_CREATE_INFO_KHR};
        xci.systemId = sys;
        xci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
        xci.vulkanCreateInfo = &ici;
        VkResult vr = VK_ERROR_UNKNOWN;
        ASSERT_EQ(createVkInstance(instance_, &xci, &vkInstance_, &vr), XR_SUCCESS);
        ASSERT_EQ(vr, VK_SUCCESS);
        XrVulkanGraphicsDeviceGetInfoKHR gdi{XR_TYPE_VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR};
        gdi.systemId = sys;
        gdi.vulkanInstance = vkInstance_;
        ASSERT_EQ(graphicsDevice(instance_, &gdi, &physical_), XR_SUCCESS);
        ASSERT_NE(physical_, VK_NULL_HANDLE);

        uint32_t familyCount = 0;
        vkGetPhysicalDeviceQueueFamilyProperties(physical_, &familyCount, nullptr);
        std::vector<VkQueueFamilyProperties> families(familyCount);
        vkGetPhysicalDeviceQueueFamilyProperties(physical_, &familyCount, families.data());
        for (uint32_t i = 0; i < familyCount; ++i)
            if (families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) {
                family_ = i;
                break;
            }
        const float priority = 1.0f;
        VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
        qci.queueFamilyIndex = family_;
        qci.queueCount = 1;
        qci.pQueuePriorities = &priority;
        VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
        dci.queueCreateInfoCount = 1;
        dci.pQueueCreateInfos = &qci;
        XrVulkanDeviceCreateInfoKHR xdci{XR_TYPE_VULKAN_DEVICE_CREATE_INFO_KHR};
        xdci.systemId = sys;
        xdci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
        xdci.vulkanPhysicalDevice = physical_;
        xdci.vulkanCreateInfo = &dci;
        ASSERT_EQ(createVkDevice(instance_, &xdci, &device_, &vr), XR_SUCCESS);
        ASSERT_EQ(vr, VK_SUCCESS);
        vkGetDeviceQueue(device_, family_, 0, &queue_);

        XrGraphicsBindingVulkan2KHR binding{XR_TYPE_GRAPHICS_BINDING_VULKAN2_KHR};
        binding.instance = vkInstance_;
        binding.physicalDevice = physical_;
        binding.device = device_;
        binding.queueFamilyIndex = family_;
        binding.queueIndex = 0;
        si.next = &binding;
        ASSERT_EQ(xrCreateSession(instance_, &si, &session_), XR_SUCCESS);

        VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
        pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
        pci.queueFamilyIndex = family_;
        ASSERT_EQ(vkCreateCommandPool(device_, &pci, nullptr, &pool_), VK_SUCCESS);
        VkCommandBufferAllocateInfo cai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
        cai.commandPool = pool_;
        cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        cai.commandBufferCount = 1;
        ASSERT_EQ(vkAllocateCommandBuffers(device_, &cai, &cmd_), VK_SUCCESS);
        VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
        ASSERT_EQ(vkCreateFence(device_, &fci, nullptr, &fence_), VK_SUCCESS);
    }

    XrSwapchain swapchain(int64_t format, uint32_t w, uint32_t h) {
        XrSwapchainCreateInfo ci{XR_TYPE_SWAPCHAIN_CREATE_INFO};
        ci.usageFlags = XR_SWAPCHAIN_USAGE_COLOR_ATTACHMENT_BIT | XR_SWAPCHAIN_USAGE_TRANSFER_DST_BIT;
        ci.format = format;
        ci.sampleCount = 1;
        ci.width = w;
        ci.height = h;
        ci.faceCount = 1;
        ci.arraySize = 1;
        ci.mipCount = 1;
        XrSwapchain sc = XR_NULL_HANDLE;
        EXPECT_EQ(xrCreateSwapchain(session_, &ci, &sc), XR_SUCCESS);
        swapchains_.push_back(sc);
        return sc;
    }

    std::vector<VkImage> images(XrSwapchain sc) {
        uint32_t n = 0;
        EXPECT_EQ(xrEnumerateSwapchainImages(sc, 0, &n, nullptr), XR_SUCCESS);
        std::vector<XrSwapchainImageVulkan2KHR> imgs(n, {XR_TYPE_SWAPCHAIN_IMAGE_VULKAN2_KHR});
        EXPECT_EQ(xrEnumerateSwapchainImages(sc, n, &n, reinterpret_cast<XrSwapchainImageBaseHeader*>(imgs.data())), XR_SUCCESS);
        std::vector<VkImage> out;
        for (auto& i : imgs) out.push_back(i.image);
        return out;
    }

    // Clears the image (handed out in COLOR_ATTACHMENT_OPTIMAL, returned so) and waits.
    void clear(VkImage image, std::array<float, 4> colour) {
        vkResetCommandBuffer(cmd_, 0);
        VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        vkBeginCommandBuffer(cmd_, &bi);
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        b.newLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr, 1, &b);
        VkClearColorValue value{};
        std::memcpy(value.float32, colour.data(), sizeof(value.float32));
        vkCmdClearColorImage(cmd_, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &value, 1, &b.subresourceRange);
        b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
        b.newLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
        vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0, nullptr, 1, &b);
        vkEndCommandBuffer(cmd_);
        VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cmd_;
        vkResetFences(device_, 1, &fence_);
        ASSERT_EQ(vkQueueSubmit(queue_, 1, &si, fence_), VK_SUCCESS);
        ASSERT_EQ(vkWaitForFences(device_, 1, &fence_, VK_TRUE, 10'000'000'000ULL), VK_SUCCESS);
    }

    VkInstance vkInstance_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    uint32_t family_ = 0;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    std::vector<XrSwapchain> swapchains_;
};

}  // namespace

TEST_F(SimVulkanTest, ClearedImagesAreCapturedAsPng) {
    setenv("POSESYNTH_SIM_CAPTURE_DIR", (dir_ / "captures").c_str(), 1);
    setenv("POSESYNTH_SIM_RESOLUTION", "64x48", 1);
    createVulkanSession();
    ASSERT_FALSE(HasFatalFailure());
    uint32_t n = 0;
    ASSERT_EQ(xrEnumerateSwapchainFormats(session_, 0, &n, nullptr), XR_SUCCESS);
    std::vector<int64_t> formats(n);
    ASSERT_EQ(xrEnumerateSwapchainFormats(session_, n, &n, formats.data()), XR_SUCCESS);
    for (int64_t f : {VK_FORMAT_R8G8B8A8_SRGB, VK_FORMAT_B8G8R8A8_SRGB, VK_FORMAT_R8G8B8A8_UNORM, VK_FORMAT_D32_SFLOAT})
        EXPECT_NE(std::find(formats.begin(), formats.end(), f), formats.end()) << f;
    XrSwapchainCreateInfo bad{XR_TYPE_SWAPCHAIN_CREATE_INFO};
    bad.format = VK_FORMAT_R5G6B5_UNORM_PACK16;
    bad.sampleCount = bad.faceCount = bad.arraySize = bad.mipCount = 1;
    bad.width = bad.height = 16;
    XrSwapchain none = XR_NULL_HANDLE;
    EXPECT_EQ(xrCreateSwapchain(session_, &bad, &none), XR_ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED);

    // Eye 0 RGBA, eye 1 BGRA: the capture must swizzle the second one.
    const XrSwapchain eyes[2] = {swapchain(VK_FORMAT_R8G8B8A8_UNORM, 64, 48), swapchain(VK_FORMAT_B8G8R8A8_UNORM, 64, 48)};
    const std::vector<VkImage> eyeImages[2] = {images(eyes[0]), images(eyes[1])};
    ASSERT_EQ(eyeImages[0].size(), 3u);
    const std::array<float, 4> colours[2] = {{1.0f, 0.5f, 0.25f, 1.0f}, {0.2f, 0.4f, 0.6f, 1.0f}};
    const uint8_t expected[2][4] = {{255, 128, 64, 255}, {51, 102, 153, 255}};

    // Order rules.
    XrSwapchainImageWaitInfo wi{XR_TYPE_SWAPCHAIN_IMAGE_WAIT_INFO};
    wi.timeout = XR_INFINITE_DURATION;
    EXPECT_EQ(xrWaitSwapchainImage(eyes[0], &wi), XR_ERROR_CALL_ORDER_INVALID);
    EXPECT_EQ(xrReleaseSwapchainImage(eyes[0], nullptr), XR_ERROR_CALL_ORDER_INVALID);

    ASSERT_EQ(beginSession(), XR_SUCCESS);
    const XrSpace view = referenceSpace(XR_REFERENCE_SPACE_TYPE_VIEW);
    for (int frame = 0; frame < 2; ++frame) {
        XrFrameState fs{XR_TYPE_FRAME_STATE};
        ASSERT_EQ(xrWaitFrame(session_, nullptr, &fs), XR_SUCCESS);
        ASSERT_EQ(xrBeginFrame(session_, nullptr), XR_SUCCESS);
        XrCompositionLayerProjectionView pv[2] = {{XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW},
                                                  {XR_TYPE_COMPOSITION_LAYER_PROJECTION_VIEW}};
        XrCompositionLayerProjection proj{XR_TYPE_COMPOSITION_LAYER_PROJECTION};
        proj.space = view;
        proj.viewCount = 2;
        proj.views = pv;
        const auto* layer = reinterpret_cast<const XrCompositionLayerBaseHeader*>(&proj);
        XrFrameEndInfo ei{XR_TYPE_FRAME_END_INFO};
        ei.displayTime = fs.predictedDisplayTime;
        ei.environmentBlendMode = XR_ENVIRONMENT_BLEND_MODE_OPAQUE;
        ei.layerCount = 1;
        ei.layers = &layer;
        for (int e = 0; e < 2; ++e) {
            pv[e].pose = {{0, 0, 0, 1}, {e == 0 ? -0.03f : 0.03f, 0, 0}};
            pv[e].fov = {-0.7f, 0.7f, 0.7f, -0.7f};
            pv[e].subImage.swapchain = eyes[e];
            pv[e].subImage.imageRect = {{0, 0}, {64, 48}};
        }
        if (frame == 0) { EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_LAYER_INVALID); }  // nothing released yet
        for (int e = 0; e < 2; ++e) {
            uint32_t index = 99;
            ASSERT_EQ(xrAcquireSwapchainImage(eyes[e], nullptr, &index), XR_SUCCESS);
            ASSERT_LT(index, 3u);
            ASSERT_EQ(xrWaitSwapchainImage(eyes[e], &wi), XR_SUCCESS);
            EXPECT_EQ(xrWaitSwapchainImage(eyes[e], &wi), XR_ERROR_CALL_ORDER_INVALID);  // one waited image at a time
            clear(eyeImages[e][index], colours[e]);
            ASSERT_EQ(xrReleaseSwapchainImage(eyes[e], nullptr), XR_SUCCESS);
        }
        pv[1].subImage.imageRect = {{8, 0}, {64, 48}};
        EXPECT_EQ(xrEndFrame(session_, &ei), XR_ERROR_SWAPCHAIN_RECT_INVALID);
        pv[1].subImage.imageRect = {{0, 0}, {64, 48}};
        ASSERT_EQ(xrEndFrame(session_, &ei), XR_SUCCESS);
    }
    // Acquiring more than the three images without releasing is a call-order error.
    uint32_t idx = 0;
    for (int i = 0; i < 3; ++i) ASSERT_EQ(xrAcquireSwapchainImage(eyes[0], nullptr, &idx), XR_SUCCESS);
    EXPECT_EQ(xrAcquireSwapchainImage(eyes[0], nullptr, &idx), XR_ERROR_CALL_ORDER_INVALID);

    for (int frame = 0; frame < 2; ++frame) {
        for (int e = 0; e < 2; ++e) {
            char name[64];
            std::snprintf(name, sizeof(name), "frame_%06d_eye%d.png", frame, e);
            Png png;
            ASSERT_TRUE(readPng(dir_ / "captures" / name, png)) << name;
            EXPECT_EQ(png.width, 64u);
            EXPECT_EQ(png.height, 48u);
            for (size_t p : {size_t{0}, png.rgba.size() / 8, png.rgba.size() / 4 - 1})
                for (int c = 0; c < 4; ++c)
                    EXPECT_NEAR(png.rgba[p * 4 + static_cast<size_t>(c)], expected[e][c], 1) << name << " pixel " << p << " channel " << c;
        }
    }
}

// Issue 20: as Monado, a new XrInstance (after a runtime loss) accepts only the Vulkan instance
// and device it made itself; the old ones are refused with XR_ERROR_VALIDATION_FAILURE.
TEST_F(SimVulkanTest, VulkanHandlesOfAnotherInstanceAreRefused) {
    createVulkanSession();
    ASSERT_FALSE(HasFatalFailure());
    ASSERT_EQ(xrDestroySession(session_), XR_SUCCESS);
    session_ = XR_NULL_HANDLE;
    ASSERT_EQ(xrDestroyInstance(instance_), XR_SUCCESS);
    instance_ = XR_NULL_HANDLE;

    ASSERT_EQ(createInstance({XR_KHR_VULKAN_ENABLE2_EXTENSION_NAME}), XR_SUCCESS);
    const XrSystemId sys = system();
    auto requirements = proc<PFN_xrGetVulkanGraphicsRequirements2KHR>("xrGetVulkanGraphicsRequirements2KHR");
    auto graphicsDevice = proc<PFN_xrGetVulkanGraphicsDevice2KHR>("xrGetVulkanGraphicsDevice2KHR");
    auto createVkDevice = proc<PFN_xrCreateVulkanDeviceKHR>("xrCreateVulkanDeviceKHR");
    XrGraphicsRequirementsVulkan2KHR req{XR_TYPE_GRAPHICS_REQUIREMENTS_VULKAN2_KHR};
    ASSERT_EQ(requirements(instance_, sys, &req), XR_SUCCESS);

    // The device query for a VkInstance this XrInstance did not create.
    XrVulkanGraphicsDeviceGetInfoKHR gdi{XR_TYPE_VULKAN_GRAPHICS_DEVICE_GET_INFO_KHR};
    gdi.systemId = sys;
    gdi.vulkanInstance = vkInstance_;
    VkPhysicalDevice pd = VK_NULL_HANDLE;
    EXPECT_EQ(graphicsDevice(instance_, &gdi, &pd), XR_ERROR_VALIDATION_FAILURE);
    // A device before any device query.
    const float priority = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = family_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    XrVulkanDeviceCreateInfoKHR xdci{XR_TYPE_VULKAN_DEVICE_CREATE_INFO_KHR};
    xdci.systemId = sys;
    xdci.pfnGetInstanceProcAddr = &vkGetInstanceProcAddr;
    xdci.vulkanPhysicalDevice = physical_;
    xdci.vulkanCreateInfo = &dci;
    VkDevice device = VK_NULL_HANDLE;
    VkResult vr = VK_SUCCESS;
    EXPECT_EQ(createVkDevice(instance_, &xdci, &device, &vr), XR_ERROR_VALIDATION_FAILURE);
    EXPECT_EQ(device, VK_NULL_HANDLE);
    // A session on the old instance and device.
    XrGraphicsBindingVulkan2KHR binding{XR_TYPE_GRAPHICS_BINDING_VULKAN2_KHR};
    binding.instance = vkInstance_;
    binding.physicalDevice = physical_;
    binding.device = device_;
    binding.queueFamilyIndex = family_;
    XrSessionCreateInfo si{XR_TYPE_SESSION_CREATE_INFO, &binding};
    si.systemId = sys;
    EXPECT_EQ(xrCreateSession(instance_, &si, &session_), XR_ERROR_VALIDATION_FAILURE);
    EXPECT_EQ(session_, XR_NULL_HANDLE);
}
