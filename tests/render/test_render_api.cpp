// Context creation (own and through hooks), external target images, error reporting.
#include "render_test_support.hpp"

#include <cstring>
#include <limits>

namespace posesynth::render::testing {
namespace {

TEST(RenderContext, HooksReceiveTheCreateInfosAndCreateTheObjects) {
    bool instanceHookCalled = false, pickHookCalled = false, deviceHookCalled = false;
    bool sawValidationLayer = false, sawExtraInstanceExtension = false, sawDynamicRendering = false;
    ContextOptions options;
    options.validation = true;
    options.instanceExtensions = {VK_KHR_GET_PHYSICAL_DEVICE_PROPERTIES_2_EXTENSION_NAME};  // as XR_KHR_vulkan_enable v1 would list
    options.hooks.createInstance = [&](const VkInstanceCreateInfo& info, VkInstance* out) {
        instanceHookCalled = true;
        for (uint32_t i = 0; i < info.enabledLayerCount; ++i)
            sawValidationLayer |= std::string(info.ppEnabledLayerNames[i]) == "VK_LAYER_KHRONOS_validation";
        for (uint32_t i = 0; i < info.enabledExtensionCount; ++i)
            sawExtraInstanceExtension |=
                std::string(info.ppEnabledExtensionNames[i]) == VK_KHR_GET_PHYSICAL_DEVICE_PROPERTIES_2_EXTENSION_NAME;
        return vkCreateInstance(&info, nullptr, out);
    };
    options.hooks.pickPhysicalDevice = [&](VkInstance instance) {
        pickHookCalled = true;
        uint32_t count = 1;
        VkPhysicalDevice device = VK_NULL_HANDLE;
        vkEnumeratePhysicalDevices(instance, &count, &device);
        return device;
    };
    options.hooks.createDevice = [&](VkPhysicalDevice gpu, const VkDeviceCreateInfo& info, VkDevice* out) {
        deviceHookCalled = true;
        const auto* features = static_cast<const VkPhysicalDeviceFeatures2*>(info.pNext);
        const auto* f13 = static_cast<const VkPhysicalDeviceVulkan13Features*>(features->pNext);
        sawDynamicRendering = features->sType == VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2 &&
                              f13->sType == VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES &&
                              f13->dynamicRendering == VK_TRUE;
        return vkCreateDevice(gpu, &info, nullptr, out);
    };
    auto context = Context::create(options);
    ASSERT_TRUE(context) << context.message();
    EXPECT_TRUE(instanceHookCalled && pickHookCalled && deviceHookCalled);
    EXPECT_TRUE(sawValidationLayer);
    EXPECT_TRUE(sawExtraInstanceExtension);
    EXPECT_TRUE(sawDynamicRendering);
    EXPECT_TRUE(context.value()->validationEnabled());
    EXPECT_GE(context.value()->deviceProperties().apiVersion, uint32_t(VK_API_VERSION_1_3));
    auto renderer = Renderer::create(*context.value());
    ASSERT_TRUE(renderer) << renderer.message();
    EXPECT_EQ(context.value()->validationErrors(), 0u) << context.value()->firstValidationError();
}

TEST(RenderContext, FailingHooksAndMissingExtensionsAreReportedNotFatal) {
    ContextOptions options;
    options.hooks.createInstance = [](const VkInstanceCreateInfo&, VkInstance*) { return VK_ERROR_INITIALIZATION_FAILED; };
    auto failed = Context::create(options);
    ASSERT_FALSE(failed);
    EXPECT_NE(failed.message().find("createInstance"), std::string::npos) << failed.message();
    EXPECT_NE(failed.message().find("VK_ERROR_INITIALIZATION_FAILED"), std::string::npos) << failed.message();
    EXPECT_NE(failed.message().find("context.cpp:"), std::string::npos) << failed.message();

    ContextOptions missing;
    missing.deviceExtensions = {"VK_POSESYNTH_no_such_extension"};
    auto noDevice = Context::create(missing);
    ASSERT_FALSE(noDevice);
    EXPECT_NE(noDevice.message().find("VK_POSESYNTH_no_such_extension"), std::string::npos) << noDevice.message();
}

class RenderApi : public RenderTest {};

TEST_F(RenderApi, BadModelsAndCallsGiveClearErrors) {
    avatars::AvatarModel model;
    model.name = "broken.glb";
    avatars::Primitive prim;
    prim.vertices.resize(3);
    prim.indices = {0, 1, 7};
    model.primitives.push_back(prim);
    auto r = renderer->addModel(model);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("broken.glb"), std::string::npos) << r.message();
    EXPECT_NE(r.message().find("indices[2] = 7"), std::string::npos) << r.message();

    model.primitives[0].indices = {0, 1, 2};
    model.primitives[0].vertices[1].joints = {5, 0, 0, 0};
    r = renderer->addModel(model);
    ASSERT_FALSE(r);
    EXPECT_NE(r.message().find("joints[0] = 5"), std::string::npos) << r.message();

    model.primitives[0].vertices[1].joints = {0, 0, 0, 0};
    r = renderer->addModel(model);
    ASSERT_TRUE(r) << r.message();
    auto inst = renderer->addInstance(r.value());
    ASSERT_TRUE(inst);
    EXPECT_EQ(renderer->paletteSize(inst.value()), 1u);
    std::vector<glm::mat4> tooMany(3, glm::mat4(1.0f));
    core::Status s = renderer->setPalette(inst.value(), tooMany);
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("takes 1 matrices, got 3"), std::string::npos) << s.message();
    EXPECT_FALSE(renderer->addInstance(ModelId{42}));

    s = renderer->renderView(target, 0, {});
    ASSERT_FALSE(s);
    EXPECT_NE(s.message().find("outside beginFrame"), std::string::npos) << s.message();
    ASSERT_TRUE(renderer->beginFrame());
    EXPECT_FALSE(renderer->beginFrame());
    EXPECT_FALSE(renderer->renderView(TargetId{99}, 0, {}));
    EXPECT_FALSE(renderer->renderView(target, 5, {}));
    EXPECT_FALSE(renderer->addModel(model));  // not inside a frame
    ASSERT_TRUE(renderer->endFrame());
    EXPECT_FALSE(renderer->readPixels(target, 0));  // never read back
    EXPECT_FALSE(renderer->createOffscreenTarget({16, 16}, 1, VK_FORMAT_R32_SFLOAT));
    RendererOptions badOptions;
    badOptions.framesInFlight = 9;
    auto bad = Renderer::create(sharedContext(), badOptions);
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.message().find("framesInFlight"), std::string::npos) << bad.message();
    const VkImage none = VK_NULL_HANDLE;
    EXPECT_FALSE(renderer->registerTargetImages(VK_FORMAT_R8G8B8A8_SRGB, {16, 16}, std::span(&none, 1)));
}

TEST_F(RenderApi, CancelledFrameSubmitsNothingAndTheNextFrameWorks) {
    addMannequin(core::Pose::rest(core::humanoidLayout()));
    const ViewParams view = camera({0.0f, 1.0f, 3.0f}, {0.0f, 1.0f, 0.0f});
    for (int i = 0; i < 3; ++i) {  // every frame-in-flight slot once, and again
        ASSERT_TRUE(renderer->beginFrame());
        ASSERT_TRUE(renderer->renderView(target, 0, view));
        ASSERT_TRUE(renderer->requestReadback(target, 0));
        renderer->cancelFrame();
    }
    auto none = renderer->readPixels(target, 0);
    ASSERT_FALSE(none);  // the cancelled copies never ran
    EXPECT_NE(none.message().find("no readback"), std::string::npos) << none.message();
    const RgbaImage image = snapshot(view);
    EXPECT_GT(foreground(image, background()).count(), 500u);
    EXPECT_GE(renderer->lastFrameStats().fenceWaitMs, 0.0);
}

// Three frames in flight: a readback requested in one frame is still that frame's image after
// later frames (which moved the avatar) were submitted; readPixels waits for the right fence.
class RenderThreeFrames : public RenderTest {
protected:
    RendererOptions rendererOptions() const override {
        RendererOptions o;
        o.framesInFlight = 3;
        return o;
    }
};

TEST_F(RenderThreeFrames, ReadbackKeepsItsFramesImage) {
    core::Pose pose = core::Pose::rest(core::humanoidLayout());
    const InstanceId avatar = addMannequin(pose);
    const ViewParams view = camera({0.0f, 1.0f, 3.5f}, {0.0f, 1.0f, 0.0f});
    std::vector<float> centroids;
    for (int frame = 0; frame < 5; ++frame) {
        pose.anchorPosition.x = -0.6f + 0.3f * float(frame);
        pose_(avatar, pose);
        ASSERT_TRUE(renderer->beginFrame());
        ASSERT_TRUE(renderer->renderView(target, 0, view));
        if (frame == 1) {
            ASSERT_TRUE(renderer->requestReadback(target, 0));
        }
        ASSERT_TRUE(renderer->endFrame());
        centroids.push_back(projectToPixel(view, {pose.anchorPosition.x, 1.0f, 0.0f}, kWidth, kHeight).x);
    }
    auto image = renderer->readPixels(target, 0);
    ASSERT_TRUE(image) << image.message();
    const float x = centroid(foreground(image.value(), background())).x;
    EXPECT_NEAR(x, centroids[1], 2.0f);     // frame 1's avatar position ...
    EXPECT_GT(std::abs(x - centroids[4]), 20.0f);  // ... not the last frame's
}

// Garbage numbers from upstream (NaN / huge palettes, NaN views) draw garbage, never crash.
TEST_F(RenderApi, NonFinitePalettesAndViewsDoNotCrash) {
    const InstanceId avatar = addMannequin(core::Pose::rest(core::humanoidLayout()));
    std::vector<glm::mat4> palette(renderer->paletteSize(avatar), glm::mat4(std::numeric_limits<float>::quiet_NaN()));
    palette[0] = glm::mat4(1e30f);
    ASSERT_TRUE(renderer->setPalette(avatar, palette));
    ViewParams view = camera({0.0f, 1.0f, 3.0f}, {0.0f, 1.0f, 0.0f});
    (void)snapshot(view);
    view.view[0][0] = std::numeric_limits<float>::quiet_NaN();
    view.eye = glm::vec3(std::numeric_limits<float>::infinity());
    MirrorPlane mirror;
    mirror.enabled = true;
    renderer->setMirror(mirror);
    (void)snapshot(view);
}

// An array image made outside the renderer (as an OpenXR runtime with arraySize 2 would), resting
// in COLOR_ATTACHMENT_OPTIMAL, and a way to read one layer back.
class ExternalArrayImage {
public:
    ExternalArrayImage(Context& ctx, uint32_t size, uint32_t layers) : ctx_(ctx), size_(size), layers_(layers) {
        VkDevice device = ctx.device();
        VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
        info.imageType = VK_IMAGE_TYPE_2D;
        info.format = VK_FORMAT_R8G8B8A8_UNORM;
        info.extent = {size, size, 1};
        info.mipLevels = 1;
        info.arrayLayers = layers;
        info.samples = VK_SAMPLE_COUNT_1_BIT;
        info.usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
        EXPECT_EQ(vkCreateImage(device, &info, nullptr, &image), VK_SUCCESS);
        VkMemoryRequirements req{};
        vkGetImageMemoryRequirements(device, image, &req);
        VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        alloc.allocationSize = req.size;
        alloc.memoryTypeIndex = ctx.findMemoryType(req.memoryTypeBits, 0);
        EXPECT_EQ(vkAllocateMemory(device, &alloc, nullptr, &memory_), VK_SUCCESS);
        EXPECT_EQ(vkBindImageMemory(device, image, memory_, 0), VK_SUCCESS);
        VkBufferCreateInfo bufferInfo{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
        bufferInfo.size = VkDeviceSize(size) * size * 4;
        bufferInfo.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
        EXPECT_EQ(vkCreateBuffer(device, &bufferInfo, nullptr, &buffer_), VK_SUCCESS);
        vkGetBufferMemoryRequirements(device, buffer_, &req);
        alloc.allocationSize = req.size;
        alloc.memoryTypeIndex = ctx.findMemoryType(
            req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
        EXPECT_EQ(vkAllocateMemory(device, &alloc, nullptr, &bufferMemory_), VK_SUCCESS);
        EXPECT_EQ(vkBindBufferMemory(device, buffer_, bufferMemory_, 0), VK_SUCCESS);
        VkCommandPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
        poolInfo.queueFamilyIndex = ctx.queueFamily();
        EXPECT_EQ(vkCreateCommandPool(device, &poolInfo, nullptr, &pool_), VK_SUCCESS);
        submit([&](VkCommandBuffer cmd) {
            barrier(cmd, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, 0, layers_);
        });
    }
    ~ExternalArrayImage() {
        VkDevice device = ctx_.device();
        vkDeviceWaitIdle(device);
        vkDestroyCommandPool(device, pool_, nullptr);
        vkDestroyBuffer(device, buffer_, nullptr);
        vkFreeMemory(device, bufferMemory_, nullptr);
        vkDestroyImage(device, image, nullptr);
        vkFreeMemory(device, memory_, nullptr);
    }
    // Reads one layer from COLOR_ATTACHMENT_OPTIMAL and leaves it there.
    RgbaImage read(uint32_t layer) {
        submit([&](VkCommandBuffer cmd) {
            barrier(cmd, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, layer, 1);
            VkBufferImageCopy region{};
            region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, layer, 1};
            region.imageExtent = {size_, size_, 1};
            vkCmdCopyImageToBuffer(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buffer_, 1, &region);
            barrier(cmd, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, layer, 1);
        });
        RgbaImage out{size_, size_, std::vector<uint8_t>(size_t(size_) * size_ * 4)};
        void* mapped = nullptr;
        EXPECT_EQ(vkMapMemory(ctx_.device(), bufferMemory_, 0, VK_WHOLE_SIZE, 0, &mapped), VK_SUCCESS);
        std::memcpy(out.rgba.data(), mapped, out.rgba.size());
        vkUnmapMemory(ctx_.device(), bufferMemory_);
        return out;
    }
    VkImage image = VK_NULL_HANDLE;

private:
    template <class F>
    void submit(F&& record) {
        VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
        alloc.commandPool = pool_;
        alloc.commandBufferCount = 1;
        VkCommandBuffer cmd = VK_NULL_HANDLE;
        ASSERT_EQ(vkAllocateCommandBuffers(ctx_.device(), &alloc, &cmd), VK_SUCCESS);
        VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        vkBeginCommandBuffer(cmd, &begin);
        record(cmd);
        vkEndCommandBuffer(cmd);
        VkSubmitInfo info{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        info.commandBufferCount = 1;
        info.pCommandBuffers = &cmd;
        ASSERT_EQ(vkQueueSubmit(ctx_.queue(), 1, &info, VK_NULL_HANDLE), VK_SUCCESS);
        ASSERT_EQ(vkQueueWaitIdle(ctx_.queue()), VK_SUCCESS);
        vkFreeCommandBuffers(ctx_.device(), pool_, 1, &cmd);
    }
    void barrier(VkCommandBuffer cmd, VkImageLayout from, VkImageLayout to, uint32_t layer, uint32_t count) {
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.oldLayout = from;
        b.newLayout = to;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, layer, count};
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr,
                             0, nullptr, 1, &b);
    }
    Context& ctx_;
    uint32_t size_, layers_;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory bufferMemory_ = VK_NULL_HANDLE;
    VkCommandPool pool_ = VK_NULL_HANDLE;
};

TEST_F(RenderApi, ArraySwapchainLayersAreSeparateTargets) {
    constexpr uint32_t kSize = 96;
    ExternalArrayImage array(sharedContext(), kSize, 2);
    auto left = renderer->registerTargetImages(VK_FORMAT_R8G8B8A8_UNORM, {kSize, kSize}, std::span(&array.image, 1), 0);
    auto right = renderer->registerTargetImages(VK_FORMAT_R8G8B8A8_UNORM, {kSize, kSize}, std::span(&array.image, 1), 1);
    ASSERT_TRUE(left && right) << left.message() << right.message();
    addMannequin(core::Pose::rest(core::humanoidLayout()));
    // Eyes 0.3 m apart (exaggerated so the parallax is many pixels at this size).
    const ViewParams leftEye = camera({-0.15f, 1.0f, 3.0f}, {-0.15f, 1.0f, 0.0f});
    const ViewParams rightEye = camera({0.15f, 1.0f, 3.0f}, {0.15f, 1.0f, 0.0f});
    for (int frame = 0; frame < 2; ++frame) {
        ASSERT_TRUE(renderer->beginFrame());
        ASSERT_TRUE(renderer->renderView(left.value(), 0, leftEye));
        ASSERT_TRUE(renderer->renderView(right.value(), 0, rightEye));
        ASSERT_TRUE(renderer->endFrame());
    }
    ASSERT_TRUE(renderer->waitIdle());
    const Mask l = foreground(array.read(0), background());
    const Mask r = foreground(array.read(1), background());
    ASSERT_GT(l.count(), 100u);
    ASSERT_GT(r.count(), 100u);
    const float expected = projectToPixel(leftEye, {0, 1, 0}, kSize, kSize).x - projectToPixel(rightEye, {0, 1, 0}, kSize, kSize).x;
    EXPECT_GT(expected, 3.0f);
    EXPECT_NEAR(centroid(l).x - centroid(r).x, expected, 1.0f);
    ASSERT_TRUE(renderer->unregisterTarget(left.value()));
    ASSERT_TRUE(renderer->unregisterTarget(right.value()));
}

// External images as an OpenXR runtime hands them over: created elsewhere, already in
// COLOR_ATTACHMENT_OPTIMAL, and they must be left in that layout (the validation layer tracks it).
TEST_F(RenderApi, ExternalImagesAreDrawnAndLeftInColorAttachmentLayout) {
    Context& ctx = sharedContext();
    VkDevice device = ctx.device();
    constexpr uint32_t kSize = 64;
    VkImage images[2] = {};
    VkDeviceMemory memory[2] = {};
    for (int i = 0; i < 2; ++i) {
        VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
        info.imageType = VK_IMAGE_TYPE_2D;
        info.format = VK_FORMAT_R8G8B8A8_SRGB;
        info.extent = {kSize, kSize, 1};
        info.mipLevels = 1;
        info.arrayLayers = 1;
        info.samples = VK_SAMPLE_COUNT_1_BIT;
        info.usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
        ASSERT_EQ(vkCreateImage(device, &info, nullptr, &images[i]), VK_SUCCESS);
        VkMemoryRequirements req{};
        vkGetImageMemoryRequirements(device, images[i], &req);
        VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        alloc.allocationSize = req.size;
        alloc.memoryTypeIndex = ctx.findMemoryType(req.memoryTypeBits, 0);
        ASSERT_EQ(vkAllocateMemory(device, &alloc, nullptr, &memory[i]), VK_SUCCESS);
        ASSERT_EQ(vkBindImageMemory(device, images[i], memory[i], 0), VK_SUCCESS);
    }
    VkBuffer readback = VK_NULL_HANDLE;
    VkDeviceMemory readbackMemory = VK_NULL_HANDLE;
    {
        VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
        info.size = kSize * kSize * 4;
        info.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
        ASSERT_EQ(vkCreateBuffer(device, &info, nullptr, &readback), VK_SUCCESS);
        VkMemoryRequirements req{};
        vkGetBufferMemoryRequirements(device, readback, &req);
        VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        alloc.allocationSize = req.size;
        alloc.memoryTypeIndex = ctx.findMemoryType(
            req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
        ASSERT_EQ(vkAllocateMemory(device, &alloc, nullptr, &readbackMemory), VK_SUCCESS);
        ASSERT_EQ(vkBindBufferMemory(device, readback, readbackMemory, 0), VK_SUCCESS);
    }
    VkCommandPool pool = VK_NULL_HANDLE;
    VkCommandPoolCreateInfo poolInfo{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    poolInfo.queueFamilyIndex = ctx.queueFamily();
    ASSERT_EQ(vkCreateCommandPool(device, &poolInfo, nullptr, &pool), VK_SUCCESS);
    const auto submit = [&](auto&& record) {
        VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
        alloc.commandPool = pool;
        alloc.commandBufferCount = 1;
        VkCommandBuffer cmd = VK_NULL_HANDLE;
        ASSERT_EQ(vkAllocateCommandBuffers(device, &alloc, &cmd), VK_SUCCESS);
        VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        vkBeginCommandBuffer(cmd, &begin);
        record(cmd);
        vkEndCommandBuffer(cmd);
        VkSubmitInfo info{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        info.commandBufferCount = 1;
        info.pCommandBuffers = &cmd;
        ASSERT_EQ(vkQueueSubmit(ctx.queue(), 1, &info, VK_NULL_HANDLE), VK_SUCCESS);
        ASSERT_EQ(vkQueueWaitIdle(ctx.queue()), VK_SUCCESS);
        vkFreeCommandBuffers(device, pool, 1, &cmd);
    };
    const auto barrier = [](VkCommandBuffer cmd, VkImage image, VkImageLayout from, VkImageLayout to) {
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        b.oldLayout = from;
        b.newLayout = to;
        b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr,
                             0, nullptr, 1, &b);
    };
    submit([&](VkCommandBuffer cmd) {
        for (VkImage image : images) barrier(cmd, image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
    });

    auto set = renderer->registerTargetImages(VK_FORMAT_R8G8B8A8_SRGB, {kSize, kSize}, images);
    ASSERT_TRUE(set) << set.message();
    addMannequin(core::Pose::rest(core::humanoidLayout()));
    const ViewParams view = camera({0.0f, 1.0f, 3.0f}, {0.0f, 1.0f, 0.0f});
    for (uint32_t frame = 0; frame < 4; ++frame) {  // like a swapchain: images used in turn
        ASSERT_TRUE(renderer->beginFrame());
        ASSERT_TRUE(renderer->renderView(set.value(), frame % 2, view));
        ASSERT_TRUE(renderer->endFrame());
    }
    ASSERT_TRUE(renderer->waitIdle());
    // Read image 1 the way a compositor would: from COLOR_ATTACHMENT_OPTIMAL.
    submit([&](VkCommandBuffer cmd) {
        barrier(cmd, images[1], VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
        VkBufferImageCopy region{};
        region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        region.imageExtent = {kSize, kSize, 1};
        vkCmdCopyImageToBuffer(cmd, images[1], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback, 1, &region);
        barrier(cmd, images[1], VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
    });
    void* mapped = nullptr;
    ASSERT_EQ(vkMapMemory(device, readbackMemory, 0, VK_WHOLE_SIZE, 0, &mapped), VK_SUCCESS);
    RgbaImage image{kSize, kSize, std::vector<uint8_t>(kSize * kSize * 4)};
    std::memcpy(image.rgba.data(), mapped, image.rgba.size());
    vkUnmapMemory(device, readbackMemory);
    // sRGB-encoded clear colour around, the avatar in the middle.
    const uint8_t* corner = image.pixel(0, 0);
    const uint8_t* middle = image.pixel(kSize / 2, kSize / 2);
    EXPECT_NEAR(corner[0], 63, 3);  // linear 0.05 -> sRGB 63
    EXPECT_GT(std::abs(int(middle[0]) - int(corner[0])) + std::abs(int(middle[1]) - int(corner[1])), 40);

    ASSERT_TRUE(renderer->unregisterTarget(set.value()));
    EXPECT_FALSE(renderer->beginFrame() && renderer->renderView(set.value(), 0, view));
    (void)renderer->endFrame();
    ASSERT_TRUE(renderer->waitIdle());
    vkDestroyCommandPool(device, pool, nullptr);
    vkDestroyBuffer(device, readback, nullptr);
    vkFreeMemory(device, readbackMemory, nullptr);
    for (int i = 0; i < 2; ++i) {
        vkDestroyImage(device, images[i], nullptr);
        vkFreeMemory(device, memory[i], nullptr);
    }
}

}  // namespace
}  // namespace posesynth::render::testing
