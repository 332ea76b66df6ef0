// Renderer::moveToContext (runtime recovery, issue 20), warmUp and the pipeline cache file.
#include "render_test_support.hpp"

#include <filesystem>
#include <fstream>

#include <unistd.h>

using namespace posesynth;
using namespace posesynth::render;
using namespace posesynth::render::testing;

namespace {

std::unique_ptr<Context> freshContext() {
    ContextOptions options;
    options.applicationName = "posesynth render move test";
    options.validation = true;
    auto created = Context::create(options);
    EXPECT_TRUE(created) << created.message();
    return created ? std::move(created.value()) : nullptr;
}

class RenderMove : public RenderTest {};

}  // namespace

TEST_F(RenderMove, TheSameSceneDrawsTheSamePixelsOnANewDeviceWithTheSameIds) {
    const InstanceId avatar = addMannequin(core::Pose::rest(core::humanoidLayout()));
    renderer->setTint(avatar, {0.9f, 0.3f, 0.2f, 1.0f});
    MirrorPlane mirror;
    mirror.enabled = true;
    mirror.center = {0.0f, 1.0f, -1.0f};
    mirror.normal = {0.0f, 0.0f, 1.0f};
    renderer->setMirror(mirror);
    const ViewParams view = camera({0.3f, 1.2f, 3.0f}, {0.0f, 1.0f, 0.0f});
    const RgbaImage before = snapshot(view);
    ASSERT_GT(foreground(before, background()).count(), 500u);

    std::unique_ptr<Context> next = freshContext();
    ASSERT_NE(next, nullptr);
    const VkDevice oldDevice = renderer->context().device();
    const uint32_t paletteBefore = renderer->paletteSize(avatar);
    ASSERT_TRUE(renderer->moveToContext(*next));
    EXPECT_EQ(&renderer->context(), next.get());
    EXPECT_NE(renderer->context().device(), oldDevice);
    const uint32_t paletteSize = renderer->paletteSize(avatar);
    EXPECT_EQ(paletteSize, paletteBefore);
    // Same target id, same instance id, same tint and mirror: the same image.
    const RgbaImage after = snapshot(view);
    ASSERT_EQ(after.width, before.width);
    EXPECT_TRUE(after.rgba == before.rgba) << "the image changed on the new device";
    EXPECT_EQ(next->validationErrors(), 0u) << next->firstValidationError();
    // The scene still moves: a new palette reaches the new device.
    core::Pose raised = core::Pose::rest(core::humanoidLayout());
    raised.anchorPosition.y += 0.3f;
    pose_(avatar, raised);
    const RgbaImage moved = snapshot(view);
    EXPECT_LT(centroid(foreground(moved, background())).y, centroid(foreground(after, background())).y);
    renderer.reset();  // before the Context it now lives on
    EXPECT_EQ(next->validationErrors(), 0u) << next->firstValidationError();
}

TEST_F(RenderMove, WarmUpLeavesTheRendererReadyForFrames) {
    addMannequin(core::Pose::rest(core::humanoidLayout()));
    const VkFormat formats[] = {VK_FORMAT_R8G8B8A8_SRGB, VK_FORMAT_B8G8R8A8_SRGB};
    ASSERT_TRUE(renderer->warmUp(formats));
    const ViewParams view = camera({0.0f, 1.0f, 3.0f}, {0.0f, 1.0f, 0.0f});
    EXPECT_GT(foreground(snapshot(view), background()).count(), 500u);
}

TEST(RenderPipelineCache, WrittenAtDestructionWithThisDevicesHeaderAndAGarbageFileIsIgnored) {
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() / ("posesynth_pipeline_cache_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    const std::string file = (dir / "sub" / "cache.bin").string();
    RendererOptions options;
    options.pipelineCacheFile = file;
    {
        auto r = Renderer::create(sharedContext(), options);
        ASSERT_TRUE(r) << r.message();
        ASSERT_TRUE(r.value()->createOffscreenTarget({16, 16}, 1));  // builds a pipeline set
    }
    ASSERT_TRUE(std::filesystem::exists(file));
    std::ifstream in(file, std::ios::binary);
    VkPipelineCacheHeaderVersionOne header{};
    in.read(reinterpret_cast<char*>(&header), sizeof header);
    ASSERT_TRUE(in);
    EXPECT_EQ(header.vendorID, sharedContext().deviceProperties().vendorID);
    EXPECT_EQ(header.deviceID, sharedContext().deviceProperties().deviceID);
    EXPECT_FALSE(std::filesystem::exists(file + "." + std::to_string(::getpid()) + ".tmp"));
    in.close();
    // Another device's or a damaged file: ignored, the renderer works and writes a good one.
    std::ofstream(file, std::ios::binary | std::ios::trunc) << "not a pipeline cache at all, but long enough to parse";
    {
        auto r = Renderer::create(sharedContext(), options);
        ASSERT_TRUE(r) << r.message();
        ASSERT_TRUE(r.value()->createOffscreenTarget({16, 16}, 1));
    }
    std::ifstream again(file, std::ios::binary);
    again.read(reinterpret_cast<char*>(&header), sizeof header);
    EXPECT_EQ(header.vendorID, sharedContext().deviceProperties().vendorID);
    std::filesystem::remove_all(dir);
}
