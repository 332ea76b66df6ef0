// Desktop window on lavapipe (run by CTest under `xvfb-run -a`): GLFW surface, swapchain, present,
// together with an offscreen view in the same frame; validation errors fail the test.
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/render/renderer.hpp"

#include <gtest/gtest.h>

#include <algorithm>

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

// The participant's headset panel is drawn in window views too (the experimenter's "eye" view).
TEST(RenderWindow, TheHeadsetPanelIsDrawnInAWindowView) {
    ContextOptions options;
    options.validation = true;
    options.windowSupport = true;
    auto context = Context::create(options);
    ASSERT_TRUE(context) << context.message();
    {
        auto renderer = Renderer::create(*context.value());
        ASSERT_TRUE(renderer) << renderer.message();
        Renderer& r = *renderer.value();
        auto window = r.openWindow("PoseSynth panel test", 320, 240);
        ASSERT_TRUE(window) << window.message();
        const VkExtent2D extent = r.windowExtent(window.value());
        const ViewParams view =
            makeViewParams(lookAt({0.0f, 1.5f, 0.0f}, {0.0f, 1.5f, -1.0f}),
                           symmetricFov(1.2f, float(extent.width) / float(extent.height)), 0.05f, 50.0f);
        const auto shot = [&]() -> RgbaImage {
            r.pollWindowEvents();
            EXPECT_TRUE(r.beginFrame());
            EXPECT_TRUE(r.requestWindowReadback(window.value()));
            EXPECT_TRUE(r.renderWindow(window.value(), view));
            EXPECT_TRUE(r.endFrame());
            auto pixels = r.readWindowPixels(window.value());
            EXPECT_TRUE(pixels) << pixels.message();
            return pixels ? std::move(pixels.value()) : RgbaImage{};
        };
        const RgbaImage without = shot();
        HeadsetPanel panel;
        panel.visible = true;
        panel.title = "Please wait";
        panel.body = "The experimenter will start the next trial.";
        ASSERT_TRUE(r.setHeadsetPanel(panel));
        const RgbaImage with = shot();
        ASSERT_EQ(with.rgba.size(), without.rgba.size());
        ASSERT_FALSE(with.rgba.empty());
        // The window centre is the panel's centre; its corners are the empty scene.
        const auto same = [&](uint32_t x, uint32_t y) {
            return std::equal(with.pixel(x, y), with.pixel(x, y) + 3, without.pixel(x, y));
        };
        EXPECT_FALSE(same(with.width / 2, with.height / 2 + 10)) << "no panel at the window's centre";
        EXPECT_TRUE(same(2, 2));
        EXPECT_TRUE(same(with.width - 3, 2));
    }
    EXPECT_EQ(context.value()->validationErrors(), 0u) << context.value()->firstValidationError();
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
