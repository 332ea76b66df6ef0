// A Vulkan session on lavapipe through the loader and xr/sim: the renderer-side setup goes through
// the layer's graphics seam (XR_KHR_vulkan_enable2), swapchain images are acquired, cleared,
// released and submitted in a projection layer, and the sim's PNG capture shows what was drawn.
#include "posesynth/xr/context.hpp"
#include "sim_fixture.hpp"

#include <gtest/gtest.h>
#include <png.h>

#include <algorithm>
#include <cstdlib>
#include <vector>

using namespace posesynth;
using simtest::Driver;
using simtest::FrameRecord;
using simtest::SimEnvironment;

namespace {

struct Rgba {
    int r = -1, g = -1, b = -1, a = -1;
};

Rgba centrePixel(const std::filesystem::path& file) {
    png_image img{};
    img.version = PNG_IMAGE_VERSION;
    if (png_image_begin_read_from_file(&img, file.c_str()) == 0) return {};
    img.format = PNG_FORMAT_RGBA;
    std::vector<unsigned char> px(PNG_IMAGE_SIZE(img));
    if (png_image_finish_read(&img, nullptr, px.data(), 0, nullptr) == 0) return {};
    const size_t i = (static_cast<size_t>(img.height / 2) * img.width + img.width / 2) * 4;
    return {px[i], px[i + 1], px[i + 2], px[i + 3]};
}

struct VulkanDevice {
    VkInstance instance = VK_NULL_HANDLE;
    VkPhysicalDevice physical = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    VkQueue queue = VK_NULL_HANDLE;
    uint32_t family = 0;
    VkCommandPool pool = VK_NULL_HANDLE;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    ~VulkanDevice() { reset(); }
    void reset() {
        if (pool != VK_NULL_HANDLE) vkDestroyCommandPool(device, pool, nullptr);
        if (device != VK_NULL_HANDLE) vkDestroyDevice(device, nullptr);
        if (instance != VK_NULL_HANDLE) vkDestroyInstance(instance, nullptr);
        instance = VK_NULL_HANDLE;
        physical = VK_NULL_HANDLE;
        device = VK_NULL_HANDLE;
        queue = VK_NULL_HANDLE;
        pool = VK_NULL_HANDLE;
        cmd = VK_NULL_HANDLE;
    }
};

// The renderer-side Vulkan setup through the layer's graphics seam: instance, physical device,
// device with one graphics queue, a command buffer.
core::Status makeVulkan(xr::Context& ctx, uint32_t apiVersion, VulkanDevice& vk) {
    VkApplicationInfo app{};
    app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
    app.pApplicationName = "xr_layer_test";
    app.apiVersion = apiVersion;
    VkInstanceCreateInfo ici{};
    ici.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
    ici.pApplicationInfo = &app;
    if (core::Status s = ctx.createVulkanInstance(ici, &vk.instance); !s) return s;
    core::Result<VkPhysicalDevice> pd = ctx.physicalDevice(vk.instance);
    if (!pd) return pd.status();
    vk.physical = pd.value();

    uint32_t familyCount = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(vk.physical, &familyCount, nullptr);
    std::vector<VkQueueFamilyProperties> families(familyCount);
    vkGetPhysicalDeviceQueueFamilyProperties(vk.physical, &familyCount, families.data());
    bool found = false;
    for (uint32_t i = 0; i < familyCount && !found; ++i)
        if ((families[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) != 0) {
            vk.family = i;
            found = true;
        }
    if (!found) return core::Status::error("no graphics queue");
    const float priority = 1.0f;
    VkDeviceQueueCreateInfo qci{};
    qci.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
    qci.queueFamilyIndex = vk.family;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkDeviceCreateInfo dci{};
    dci.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    if (core::Status s = ctx.createVulkanDevice(vk.physical, dci, &vk.device); !s) return s;
    vkGetDeviceQueue(vk.device, vk.family, 0, &vk.queue);
    VkCommandPoolCreateInfo pci{};
    pci.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
    pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pci.queueFamilyIndex = vk.family;
    if (vkCreateCommandPool(vk.device, &pci, nullptr, &vk.pool) != VK_SUCCESS) return core::Status::error("vkCreateCommandPool");
    VkCommandBufferAllocateInfo cai{};
    cai.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
    cai.commandPool = vk.pool;
    cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    cai.commandBufferCount = 1;
    if (vkAllocateCommandBuffers(vk.device, &cai, &vk.cmd) != VK_SUCCESS) return core::Status::error("vkAllocateCommandBuffers");
    return core::Status::ok();
}

// What happens at the loss: none, the app rebuilds its Vulkan device through the new instance,
// no rebuild hook (the old device is offered again), or a rebuild that fails.
enum class Loss { None, Rebuild, NoRebuild, RebuildFails };

void barrier(VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to, VkAccessFlags src, VkAccessFlags dst,
             VkPipelineStageFlags srcStage, VkPipelineStageFlags dstStage) {
    VkImageMemoryBarrier b{};
    b.sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER;
    b.srcAccessMask = src;
    b.dstAccessMask = dst;
    b.oldLayout = from;
    b.newLayout = to;
    b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    b.image = image;
    b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
    vkCmdPipelineBarrier(cmd, srcStage, dstStage, 0, 0, nullptr, 0, nullptr, 1, &b);
}

// The whole renderer-side sequence; `enable2` picks XR_KHR_vulkan_enable2 or the v1 fallback.
void runVulkanSession(bool enable2, Loss loss = Loss::None) {
    const bool withLoss = loss != Loss::None;
    SimEnvironment env;
    if (withLoss) {
        ::setenv("POSESYNTH_SIM_INJECT", "loss_pending@3", 1);
        ::setenv("POSESYNTH_SIM_RECOVER_MS", "50", 1);
    }
    ::setenv("POSESYNTH_SIM_RESOLUTION", "64x48", 1);
    const std::filesystem::path capture = env.dir() / "capture";
    std::filesystem::create_directories(capture);
    ::setenv("POSESYNTH_SIM_CAPTURE_DIR", capture.c_str(), 1);

    xr::ContextOptions options;
    options.preferVulkanEnable2 = enable2;
    core::Result<std::unique_ptr<xr::Context>> created = xr::Context::create(options);
    ASSERT_TRUE(created) << created.message();
    xr::Context& ctx = *created.value();
    ASSERT_EQ(ctx.graphicsApi(), enable2 ? xr::GraphicsApi::VulkanEnable2 : xr::GraphicsApi::VulkanEnable);
    EXPECT_EQ(ctx.extensionEnabled("XR_KHR_vulkan_enable2"), enable2);
    EXPECT_EQ(ctx.extensionEnabled("XR_KHR_vulkan_enable"), !enable2);
    EXPECT_EQ(ctx.recommendedWidth(), 64u);
    EXPECT_EQ(ctx.recommendedHeight(), 48u);

    core::Result<xr::VulkanRequirements> req = ctx.vulkanRequirements();
    ASSERT_TRUE(req) << req.message();
    EXPECT_LE(req->minApiVersion, req->maxApiVersion);

    VulkanDevice vk;
    const uint32_t apiVersion = std::max<uint32_t>(VK_API_VERSION_1_1, req->minApiVersion);
    core::Status s = makeVulkan(ctx, apiVersion, vk);
    ASSERT_TRUE(s) << s.message();
    int rebuilds = 0;
    if (loss == Loss::Rebuild || loss == Loss::RebuildFails)
        ctx.setGraphicsRebuild([&]() -> core::Result<xr::VulkanBinding> {
            ++rebuilds;
            if (loss == Loss::RebuildFails) return core::Status::error("no device today");
            vk.reset();  // the old swapchain images went with the old session
            if (core::Status made = makeVulkan(ctx, apiVersion, vk); !made) return made;
            return xr::VulkanBinding{vk.instance, vk.physical, vk.device, vk.family, 0};
        });

    s = ctx.beginSession({vk.instance, vk.physical, vk.device, vk.family, 0});
    ASSERT_TRUE(s) << s.message();
    for (int eye = 0; eye < 2; ++eye) {
        const xr::SwapchainImages& sc = ctx.swapchains()[eye];
        EXPECT_TRUE(sc.format == VK_FORMAT_R8G8B8A8_SRGB || sc.format == VK_FORMAT_B8G8R8A8_SRGB) << sc.format;
        EXPECT_EQ(sc.width, 64u);
        EXPECT_EQ(sc.height, 48u);
        ASSERT_FALSE(sc.images.empty());
    }

    // Eye 0 red, eye 1 green: cleared through a transfer and handed back as COLOR_ATTACHMENT_OPTIMAL.
    int acquiredOk = 0, releasedOk = 0, rendered = 0;
    auto onFrame = [&](const FrameRecord& f) -> const xr::Views* {
        if (!f.timing.shouldRender) return nullptr;
        const xr::Views& views = ctx.locateViews(f.timing);
        if (!views.valid) return nullptr;
        for (int eye = 0; eye < 2; ++eye) {
            const int32_t index = ctx.acquireImage(eye);
            if (index < 0 || !ctx.waitImage(eye)) return nullptr;
            ++acquiredOk;
            const VkImage image = ctx.swapchains()[eye].images[static_cast<size_t>(index)];
            vkResetCommandBuffer(vk.cmd, 0);
            VkCommandBufferBeginInfo bi{};
            bi.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
            bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
            vkBeginCommandBuffer(vk.cmd, &bi);
            barrier(vk.cmd, image, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                    VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                    VK_PIPELINE_STAGE_TRANSFER_BIT);
            VkClearColorValue colour{};
            colour.float32[0] = eye == 0 ? 1.0f : 0.0f;
            colour.float32[1] = eye == 1 ? 1.0f : 0.0f;
            colour.float32[3] = 1.0f;
            const VkImageSubresourceRange range{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
            vkCmdClearColorImage(vk.cmd, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &colour, 1, &range);
            barrier(vk.cmd, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                    VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                    VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT);
            vkEndCommandBuffer(vk.cmd);
            VkSubmitInfo si{};
            si.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
            si.commandBufferCount = 1;
            si.pCommandBuffers = &vk.cmd;
            vkQueueSubmit(vk.queue, 1, &si, VK_NULL_HANDLE);
            vkQueueWaitIdle(vk.queue);
            if (ctx.releaseImage(eye)) ++releasedOk;
        }
        ++rendered;
        return &views;
    };
    Driver d(ctx);
    const uint32_t generation = ctx.swapchainGeneration();
    if (loss == Loss::NoRebuild || loss == Loss::RebuildFails) {
        // Issue 20: the new XrInstance refuses the old VkInstance (as Monado does), or the app cannot
        // rebuild; the recovery ends, and its message says so.
        bool failed = false;
        for (int i = 0; i < 3000 && !failed; ++i) {
            failed = d.step(onFrame).failed;
            if (d.lostPolls > 0) ::unsetenv("POSESYNTH_SIM_INJECT");
        }
        ASSERT_TRUE(failed) << ctx.lastErrorMessage();
        const std::string why = ctx.lastErrorMessage();
        EXPECT_NE(why.find("while recovering from the runtime loss"), std::string::npos) << why;
        if (loss == Loss::NoRebuild) {
            EXPECT_NE(why.find("XR_ERROR_VALIDATION_FAILURE"), std::string::npos) << why;
        }
        if (loss == Loss::RebuildFails) {
            EXPECT_NE(why.find("no device today"), std::string::npos) << why;
            EXPECT_EQ(rebuilds, 1);
        }
        created.value().reset();
        return;
    }
    if (withLoss) {
        // The instance goes at frame 3; the layer recreates instance, session and swapchains, the
        // app's hook makes a new Vulkan instance and device through the new instance, and rendering
        // continues into the new images.
        ASSERT_TRUE(d.runUntil(
            [&] {
                if (d.lostPolls > 0) ::unsetenv("POSESYNTH_SIM_INJECT");
                return d.recoveries > 0;
            },
            3000, onFrame))
            << ctx.lastErrorMessage();
        EXPECT_NE(ctx.swapchainGeneration(), generation);
        EXPECT_FALSE(ctx.swapchains()[0].images.empty());
        const int before = rendered;
        ASSERT_TRUE(d.runUntil([&] { return rendered >= before + 4; }, 300, onFrame)) << ctx.lastErrorMessage();
        EXPECT_EQ(ctx.stats().losses, 1u);
        EXPECT_EQ(ctx.stats().graphicsRebuilds, 1u);
        EXPECT_EQ(rebuilds, 1);
    }
    ASSERT_TRUE(d.runUntil([&] { return rendered >= 4; }, 300, onFrame)) << ctx.lastErrorMessage();
    EXPECT_EQ(acquiredOk, 2 * rendered);
    EXPECT_EQ(releasedOk, 2 * rendered);
    if (!withLoss) {
        EXPECT_EQ(ctx.stats().framesEnded, d.frames.size()) << ctx.lastErrorMessage();  // every xrEndFrame accepted
    }

    // The runtime received the layer: its capture of the last frame shows each eye's colour.
    std::vector<std::filesystem::path> eye0, eye1;
    for (const auto& e : std::filesystem::directory_iterator(capture)) {
        const std::string n = e.path().filename().string();
        if (n.find("_eye0.png") != std::string::npos) eye0.push_back(e.path());
        if (n.find("_eye1.png") != std::string::npos) eye1.push_back(e.path());
    }
    ASSERT_FALSE(eye0.empty());
    ASSERT_EQ(eye0.size(), eye1.size());
    std::sort(eye0.begin(), eye0.end());
    std::sort(eye1.begin(), eye1.end());
    const Rgba left = centrePixel(eye0.back()), right = centrePixel(eye1.back());
    EXPECT_EQ(left.r, 255);
    EXPECT_EQ(left.g, 0);
    EXPECT_EQ(right.r, 0);
    EXPECT_EQ(right.g, 255);

    created.value().reset();  // session and swapchains go before the device
}

}  // namespace

TEST(XrLayerVulkan, SessionOnLavapipeRendersIntoSwapchainImagesAndEndsFrames) { runVulkanSession(true); }

TEST(XrLayerVulkan, VulkanEnableV1FallbackRendersToo) { runVulkanSession(false); }

// Issue 20: the strict simulated runtime (as Monado) takes from a new instance only the Vulkan
// instance and device it made; recovery rebuilds them through it.
TEST(XrLayerVulkan, LossPendingRebuildsTheVulkanDeviceThroughTheNewInstance) { runVulkanSession(true, Loss::Rebuild); }

TEST(XrLayerVulkan, LossWithoutARebuildIsRefusedByTheStrictRuntimeSayingItWasRecovering) {
    runVulkanSession(true, Loss::NoRebuild);
}

TEST(XrLayerVulkan, AFailedRebuildEndsTheRecoveryWithItsMessage) { runVulkanSession(true, Loss::RebuildFails); }
