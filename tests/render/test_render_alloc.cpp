// The per-frame path allocates nothing in steady state: posing, setPalette, beginFrame, two
// renderView (mirror on), endFrame; and the same with a visible headset panel. Counts global
// operator new (tests/support/allocation_counter), so it runs without the validation layer (which
// is C++ and allocates for its own bookkeeping).
#include "../support/allocation_counter.hpp"
#include "posesynth/avatars/poser.hpp"
#include "posesynth/avatars/procedural.hpp"
#include "posesynth/render/renderer.hpp"

#include <gtest/gtest.h>

namespace posesynth::render {
namespace {

TEST(RenderFrame, SteadyStateFramesDoNotAllocate) {
    auto context = Context::create({});
    ASSERT_TRUE(context) << context.message();
    auto rendererResult = Renderer::create(*context.value());
    ASSERT_TRUE(rendererResult) << rendererResult.message();
    Renderer& r = *rendererResult.value();
    auto target = r.createOffscreenTarget({96, 96}, 2);
    ASSERT_TRUE(target);
    const avatars::AvatarModel model = avatars::makeMannequin(core::humanoidLayout());
    avatars::AvatarPoser poser(model);
    auto id = r.addModel(model);
    ASSERT_TRUE(id);
    std::vector<InstanceId> instances{r.addInstance(id.value()).value(), r.addInstance(id.value()).value()};
    std::vector<core::Pose> poses(2, core::Pose::rest(core::humanoidLayout()));
    poses[1].anchorPosition.x = 1.0f;
    std::vector<glm::mat4> palette(poser.paletteSize());
    MirrorPlane mirror;
    mirror.enabled = true;
    r.setMirror(mirror);
    const ViewParams view = makeViewParams(lookAt({0, 1.5f, 3}, {0, 1, 0}), symmetricFov(1.0f, 1.0f), 0.05f, 50.0f);

    const auto frame = [&](int f) {
        for (size_t i = 0; i < instances.size(); ++i) {
            poses[i].joints[9] = core::quatFromAxisAngle({0, 1, 0}, 0.1f * float(f));
            poser.computePalette(poses[i], palette);
            if (!r.setPalette(instances[i], palette)) return false;
        }
        r.setTint(instances[0], {1.0f, 0.5f + 0.01f * float(f % 10), 1.0f, 1.0f});
        return r.beginFrame().isOk() && r.renderView(target.value(), 0, view).isOk() &&
               r.renderView(target.value(), 1, view).isOk() && r.endFrame().isOk();
    };
    for (int f = 0; f < 5; ++f) ASSERT_TRUE(frame(f));
    test::AllocationCounter counter;
    bool ok = true;
    for (int f = 5; f < 35; ++f) ok = ok && frame(f);
    const uint64_t allocations = counter.stop();
    EXPECT_TRUE(ok);
    EXPECT_EQ(allocations, 0u);
    ASSERT_TRUE(r.waitIdle());
}

}  // namespace
}  // namespace posesynth::render

namespace posesynth::render {
namespace {

// A visible questionnaire panel handed over every frame (the study runner's way), with the
// pointer dot moving over it: after the first drawing, no frame allocates.
TEST(RenderFrame, SteadyStateFramesWithAHeadsetPanelDoNotAllocate) {
    auto context = Context::create({});
    ASSERT_TRUE(context) << context.message();
    auto rendererResult = Renderer::create(*context.value());
    ASSERT_TRUE(rendererResult) << rendererResult.message();
    Renderer& r = *rendererResult.value();
    auto target = r.createOffscreenTarget({96, 96}, 2);
    ASSERT_TRUE(target);
    HeadsetPanel panel;
    panel.visible = true;
    panel.kind = HeadsetPanel::Kind::Choices;
    panel.title = "Question 1 of 3";
    panel.body = "I felt as if I was causing the movements of the virtual body.";
    panel.options = {"strongly disagree", "disagree", "neutral", "agree", "strongly agree"};
    panel.highlighted = 2;
    panel.footer = "Trigger to confirm";
    const ViewParams view = makeViewParams(lookAt({0, 1.5f, 0}, {0, 1.5f, -1}), symmetricFov(1.5f, 1.0f), 0.05f, 50.0f);
    const auto frame = [&](int f) {
        panel.pointerHit = panel.center + glm::vec3(0.01f * float(f % 10), 0.0f, 0.0f);
        return r.setHeadsetPanel(panel).isOk() && r.beginFrame().isOk() &&
               r.renderView(target.value(), 0, view).isOk() && r.renderView(target.value(), 1, view).isOk() &&
               r.endFrame().isOk();
    };
    for (int f = 0; f < 5; ++f) ASSERT_TRUE(frame(f));
    test::AllocationCounter counter;
    bool ok = true;
    for (int f = 5; f < 35; ++f) ok = ok && frame(f);
    const uint64_t allocations = counter.stop();
    EXPECT_TRUE(ok);
    EXPECT_EQ(allocations, 0u);
    EXPECT_EQ(r.headsetPanelRedraws(), 1u);
    ASSERT_TRUE(r.waitIdle());
}

}  // namespace
}  // namespace posesynth::render
