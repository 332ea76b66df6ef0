// hitHeadsetPanel: a pointer ray against the participant's panel (pure function, no GPU).
#include "posesynth/render/headset_panel.hpp"

#include <gtest/gtest.h>
#include <glm/gtc/quaternion.hpp>

using namespace posesynth::render;

namespace {

HeadsetPanel panelAt(glm::vec3 center = {0.0f, 1.5f, -1.0f}) {
    HeadsetPanel p;
    p.visible = true;
    p.center = center;
    p.sizeMetres = {0.9f, 0.5f};
    return p;
}

// The ray from a hand 1 m in front of the panel towards the panel point at `uv`.
std::optional<HeadsetPanelHit> aimAt(const HeadsetPanel& p, glm::vec2 uv) {
    const glm::vec3 origin = p.center + glm::vec3(0.1f, -0.2f, 1.0f);
    const glm::vec3 target = p.center + glm::vec3((uv.x - 0.5f) * p.sizeMetres.x, (0.5f - uv.y) * p.sizeMetres.y, 0.0f);
    return hitHeadsetPanel(p, origin, target - origin);
}

}  // namespace

TEST(HeadsetPanelHit, TheCentreIsUvOneHalfAtItsDistance) {
    const HeadsetPanel p = panelAt();
    const auto hit = hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {0.0f, 0.0f, -2.0f});  // direction need not be unit
    ASSERT_TRUE(hit);
    EXPECT_NEAR(hit->uv.x, 0.5f, 1e-5f);
    EXPECT_NEAR(hit->uv.y, 0.5f, 1e-5f);
    EXPECT_NEAR(hit->distance, 1.0f, 1e-5f);
    EXPECT_NEAR(hit->point.z, -1.0f, 1e-5f);
    EXPECT_EQ(hit->option, -1);  // a Message has no options
    EXPECT_FALSE(hit->sliderValue);
}

TEST(HeadsetPanelHit, CornersMapToUvCornersTopLeftFirstAndJustOutsideMisses) {
    const HeadsetPanel p = panelAt();
    const auto topLeft = aimAt(p, {0.001f, 0.001f});
    ASSERT_TRUE(topLeft);
    EXPECT_NEAR(topLeft->uv.x, 0.001f, 1e-4f);
    EXPECT_NEAR(topLeft->uv.y, 0.001f, 1e-4f);
    EXPECT_LT(topLeft->point.x, p.center.x);
    EXPECT_GT(topLeft->point.y, p.center.y);  // uv v grows downwards
    const auto bottomRight = aimAt(p, {0.999f, 0.999f});
    ASSERT_TRUE(bottomRight);
    EXPECT_NEAR(bottomRight->uv.x, 0.999f, 1e-4f);
    EXPECT_NEAR(bottomRight->uv.y, 0.999f, 1e-4f);
    EXPECT_FALSE(aimAt(p, {-0.01f, 0.5f}));
    EXPECT_FALSE(aimAt(p, {1.01f, 0.5f}));
    EXPECT_FALSE(aimAt(p, {0.5f, -0.01f}));
    EXPECT_FALSE(aimAt(p, {0.5f, 1.01f}));
}

TEST(HeadsetPanelHit, ARotatedPanelUsesItsOwnAxes) {
    HeadsetPanel p = panelAt({1.0f, 1.5f, 0.0f});
    p.orientation =
        glm::angleAxis(glm::radians(-90.0f), glm::vec3(0.0f, 1.0f, 0.0f));  // +Z faces -X: towards the origin
    // Seen from the origin (looking along +X), +Z is to the viewer's right: u > 0.5 there.
    const auto hit = hitHeadsetPanel(p, {0.0f, 1.5f, 0.2f}, {1.0f, 0.0f, 0.0f});
    ASSERT_TRUE(hit);
    EXPECT_NEAR(hit->uv.x, 0.5f + 0.2f / 0.9f, 1e-4f);
    EXPECT_NEAR(hit->uv.y, 0.5f, 1e-4f);
    EXPECT_FALSE(hitHeadsetPanel(p, {2.0f, 1.5f, 0.0f}, {-1.0f, 0.0f, 0.0f})) << "hit from behind";
}

TEST(HeadsetPanelHit, MissesBehindTheOriginFromBehindParallelAndWhenInvisible) {
    HeadsetPanel p = panelAt();
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {0.0f, 0.0f, 1.0f})) << "the panel is behind the ray";
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, -2.0f}, {0.0f, 0.0f, 1.0f})) << "from the panel's back";
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, -0.5f}, {0.0f, 0.0f, 1.0f}));
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {1.0f, 0.0f, 0.0f})) << "parallel";
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, -1.0f}, {0.0f, 1.0f, 0.0f})) << "parallel, in its plane";
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {0.0f, 0.0f, 0.0f})) << "no direction";
    p.visible = false;
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {0.0f, 0.0f, -1.0f})) << "invisible";
    p.visible = true;
    p.sizeMetres = {0.0f, 0.5f};
    EXPECT_FALSE(hitHeadsetPanel(p, {0.0f, 1.5f, 0.0f}, {0.0f, 0.0f, -1.0f})) << "no size";
}

TEST(HeadsetPanelHit, OptionBoxesSplitTheRowAndTheGapsBetweenThemHitNone) {
    HeadsetPanel p = panelAt();
    p.kind = HeadsetPanel::Kind::Choices;
    p.options = {"1", "2", "3", "4", "5"};
    // Five boxes between the 4% margins with 1.5% gaps: each (0.92 - 0.06) / 5 = 0.172 wide.
    const float w = 0.172f, v = 0.7f;
    for (int i = 0; i < 5; ++i) {
        const float u0 = 0.04f + float(i) * (w + 0.015f);
        EXPECT_EQ(aimAt(p, {u0 + 0.002f, v})->option, i) << "left edge of " << i;
        EXPECT_EQ(aimAt(p, {u0 + w * 0.5f, v})->option, i) << "middle of " << i;
        EXPECT_EQ(aimAt(p, {u0 + w - 0.002f, v})->option, i) << "right edge of " << i;
        if (i < 4) {
            EXPECT_EQ(aimAt(p, {u0 + w + 0.0075f, v})->option, -1) << "gap after " << i;
        }
    }
    EXPECT_EQ(aimAt(p, {0.02f, v})->option, -1) << "left margin";
    EXPECT_EQ(aimAt(p, {0.5f, 0.3f})->option, -1) << "over the text, above the row";
    EXPECT_EQ(aimAt(p, {0.5f, 0.9f})->option, -1) << "over the footer";
    p.options.resize(2);  // two options: two wide boxes
    EXPECT_EQ(aimAt(p, {0.3f, v})->option, 0);
    EXPECT_EQ(aimAt(p, {0.7f, v})->option, 1);
    EXPECT_FALSE(aimAt(p, {0.3f, v})->sliderValue);
}

TEST(HeadsetPanelHit, TheSliderGivesZeroToOneAlongItsLineClampedAtItsEnds) {
    HeadsetPanel p = panelAt();
    p.kind = HeadsetPanel::Kind::Slider;
    p.options = {"not at all", "completely"};
    const float v = 0.64f;
    EXPECT_NEAR(*aimAt(p, {0.12f, v})->sliderValue, 0.0f, 1e-3f);
    EXPECT_NEAR(*aimAt(p, {0.88f, v})->sliderValue, 1.0f, 1e-3f);
    EXPECT_NEAR(*aimAt(p, {0.5f, v})->sliderValue, 0.5f, 1e-3f);
    EXPECT_NEAR(*aimAt(p, {0.12f + 0.25f * 0.76f, v})->sliderValue, 0.25f, 1e-3f);
    EXPECT_NEAR(*aimAt(p, {0.02f, v})->sliderValue, 0.0f, 1e-6f) << "left of the line";
    EXPECT_NEAR(*aimAt(p, {0.98f, v})->sliderValue, 1.0f, 1e-6f) << "right of the line";
    EXPECT_FALSE(aimAt(p, {0.5f, 0.3f})->sliderValue) << "above the slider's row";
    EXPECT_FALSE(aimAt(p, {0.5f, 0.9f})->sliderValue) << "below it";
    EXPECT_EQ(aimAt(p, {0.5f, v})->option, -1);
}
