// Desktop window on lavapipe (run by CTest under `xvfb-run -a`): GLFW surface, swapchain, present,
// together with an offscreen view in the same frame; validation errors fail the test.
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/render/renderer.hpp"

#include <gtest/gtest.h>

namespace posesynth::render {
namespace {

TEST(RenderWindow, PresentsFramesUnderXvfb) {
    ContextOptions options;
    options.validation = true;
    options.windowSupport = true;
    auto context = Context::create(options);
    ASSERT_TRUE(context) << context.message();
    {
        auto renderer = Renderer::create(*context.value());
        ASSERT_TRUE(renderer) << renderer.message();
        Renderer& r = *renderer.value();
        auto window = r.openWindow("PoseSynth render test", 320, 240);
        ASSERT_TRUE(window) << window.message();
        EXPECT_GT(r.windowExtent(window.value()).width, 0u);
        auto offscreen = r.createOffscreenTarget({64, 64}, 1);
        ASSERT_TRUE(offscreen) << offscreen.message();

        const avatars::AvatarModel model = avatars::makeMannequin(core::humanoidLayout());
        avatars::AvatarPoser poser(model);
        auto modelId = r.addModel(model);
        ASSERT_TRUE(modelId) << modelId.message();
        auto instance = r.addInstance(modelId.value());
        ASSERT_TRUE(instance);
        std::vector<glm::mat4> palette(poser.paletteSize());
        core::Pose pose = core::Pose::rest(core::humanoidLayout());

        const ViewParams view = makeViewParams(lookAt({0.0f, 1.4f, 3.0f}, {0.0f, 1.0f, 0.0f}),
                                               symmetricFov(1.0f, 320.0f / 240.0f), 0.05f, 50.0f);
        for (int frame = 0; frame < 5; ++frame) {
            r.pollWindowEvents();
            pose.anchorPosition.x = 0.1f * float(frame);
            poser.computePalette(pose, palette);
            ASSERT_TRUE(r.setPalette(instance.value(), palette));
            ASSERT_TRUE(r.beginFrame());
            ASSERT_TRUE(r.renderWindow(window.value(), view));
            ASSERT_TRUE(r.renderView(offscreen.value(), 0, view));
            ASSERT_TRUE(r.endFrame());
        }
        // Resize: the swapchain is rebuilt at the new size and frames keep presenting.
        ASSERT_TRUE(r.resizeWindow(window.value(), 200, 150));
        for (int frame = 0; frame < 3; ++frame) {
            r.pollWindowEvents();
            ASSERT_TRUE(r.beginFrame());
            ASSERT_TRUE(r.renderWindow(window.value(), view));
            ASSERT_TRUE(r.endFrame());
        }
        EXPECT_EQ(r.windowExtent(window.value()).width, 200u);
        EXPECT_EQ(r.windowExtent(window.value()).height, 150u);
        EXPECT_FALSE(r.windowShouldClose(window.value()));
        ASSERT_TRUE(r.closeWindow(window.value()));
        EXPECT_TRUE(r.windowShouldClose(window.value()));
        EXPECT_FALSE(r.beginFrame() && r.renderWindow(window.value(), view));
        ASSERT_TRUE(r.endFrame());
    }
    EXPECT_EQ(context.value()->validationErrors(), 0u) << context.value()->firstValidationError();
    EXPECT_EQ(context.value()->validationWarnings(), 0u);
}

TEST(RenderWindow, WindowWithoutWindowSupportIsAnError) {
    auto context = Context::create({});
    ASSERT_TRUE(context) << context.message();
    auto renderer = Renderer::create(*context.value());
    ASSERT_TRUE(renderer);
    auto window = renderer.value()->openWindow("x", 10, 10);
    ASSERT_FALSE(window);
    EXPECT_NE(window.message().find("windowSupport"), std::string::npos) << window.message();
}

}  // namespace
}  // namespace posesynth::render
