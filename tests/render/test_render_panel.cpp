// The participant's headset panel (issue 19) in eye-like views on lavapipe: where it appears, that
// its text and its highlighted option are drawn, that an invisible panel costs no pixel, that the
// drawing is not redone when nothing changed, and that it survives a move to another device.
#include "render_test_support.hpp"

#include <algorithm>
#include <cmath>

using namespace posesynth;
using namespace posesynth::render;
using namespace posesynth::render::testing;

namespace {

// About 11 pixels a degree (a headset has 15 to 25): the panel is ~460 pixels wide.
constexpr uint32_t kEye = 1024;

// An eye at standing height looking straight ahead at the panel's default place, 1 m away.
ViewParams eyeView(glm::vec3 eye = {0.0f, 1.5f, 0.0f}, glm::vec3 at = {0.0f, 1.5f, -1.0f}) {
    return makeViewParams(lookAt(eye, at), symmetricFov(1.5708f, 1.0f), 0.05f, 50.0f);
}

HeadsetPanel question() {
    HeadsetPanel p;
    p.visible = true;
    p.kind = HeadsetPanel::Kind::Choices;
    p.title = "Question 2 of 5";
    p.body = "It felt as if the virtual body I saw was my own body.";
    p.options = {"1", "2", "3", "4", "5"};
    p.highlighted = 1;
    p.footer = "Trigger to confirm";
    return p;
}

class RenderPanel : public RenderTest {
protected:
    void SetUp() override {
        RenderTest::SetUp();
        auto t = renderer->createOffscreenTarget({kEye, kEye}, 1, VK_FORMAT_R8G8B8A8_SRGB);
        ASSERT_TRUE(t) << t.message();
        eyes = t.value();
        SceneParams scene;
        scene.floorGrid = true;  // something behind the panel
        renderer->setScene(scene);
    }
    RgbaImage eyeSnapshot(const ViewParams& view = eyeView()) {
        auto r = renderOffscreenSnapshot(*renderer, eyes, 0, view);
        EXPECT_TRUE(r) << r.message();
        if (const char* dir = std::getenv("POSESYNTH_RENDER_TEST_OUT"); r && dir && *dir) {
            const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
            EXPECT_TRUE(
                writePng(std::string(dir) + "/" + info->name() + "." + std::to_string(shots_++) + ".png", r.value()));
        }
        return r ? std::move(r.value()) : RgbaImage{};
    }
    // Pixel position of a point of the panel given in its uv.
    static glm::vec2 pixelOf(const HeadsetPanel& p, glm::vec2 uv, const ViewParams& view = eyeView()) {
        const glm::vec3 world =
            p.center + glm::vec3((uv.x - 0.5f) * p.sizeMetres.x, (0.5f - uv.y) * p.sizeMetres.y, 0.0f);
        return projectToPixel(view, world, kEye, kEye);
    }
    static const uint8_t* at(const RgbaImage& image, glm::vec2 px) {
        return image.pixel(uint32_t(std::clamp(px.x, 0.0f, float(kEye - 1))),
                           uint32_t(std::clamp(px.y, 0.0f, float(kEye - 1))));
    }
    static int differs(const uint8_t* a, const uint8_t* b) {
        return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
    }
    // Pixels of `region` (pixel rectangle) where a and b differ; with `outside`, those outside it.
    static size_t changed(const RgbaImage& a, const RgbaImage& b, glm::vec2 lo, glm::vec2 hi, bool outside = false) {
        size_t n = 0;
        for (uint32_t y = 0; y < a.height; ++y)
            for (uint32_t x = 0; x < a.width; ++x) {
                const bool inside = float(x) >= lo.x && float(x) < hi.x && float(y) >= lo.y && float(y) < hi.y;
                if (inside != outside && differs(a.pixel(x, y), b.pixel(x, y)) > 0) ++n;
            }
        return n;
    }
    TargetId eyes;
    int shots_ = 0;
};

}  // namespace

TEST_F(RenderPanel, AppearsInsideItsProjectedRectangleAndNowhereElse) {
    addMannequin(core::Pose::rest(core::humanoidLayout()));  // at the origin, behind the eye: not seen
    const RgbaImage scene = eyeSnapshot();
    const HeadsetPanel p = question();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage withPanel = eyeSnapshot();
    const glm::vec2 lo = pixelOf(p, {0.0f, 0.0f}), hi = pixelOf(p, {1.0f, 1.0f});
    // 90 degree field of view, 0.9 x 0.5 m at 1 m: x 281.6..742.4, y 384..640.
    EXPECT_NEAR(lo.x, 281.6f, 1.0f);
    EXPECT_NEAR(hi.y, 640.0f, 1.0f);
    const glm::vec2 inset(2.0f), outset(2.0f);
    const size_t area = size_t((hi.x - lo.x - 4.0f) * (hi.y - lo.y - 4.0f));
    EXPECT_GT(changed(scene, withPanel, lo + inset, hi - inset), area * 95 / 100)
        << "the panel does not cover its rectangle";
    EXPECT_EQ(changed(scene, withPanel, lo - outset, hi + outset, true), 0u) << "pixels changed outside the panel";
}

TEST_F(RenderPanel, TheTitleIsDrawnAsTextAndDifferentTitlesDrawDifferentPixels) {
    HeadsetPanel p = question();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage first = eyeSnapshot();
    // The title line: the top ~16% of the panel, inside its margins.
    const glm::vec2 lo = pixelOf(p, {0.04f, 0.02f}), hi = pixelOf(p, {0.96f, 0.16f});
    size_t light = 0, dark = 0;
    for (uint32_t y = uint32_t(lo.y); y < uint32_t(hi.y); ++y)
        for (uint32_t x = uint32_t(lo.x); x < uint32_t(hi.x); ++x) {
            const uint8_t* px = first.pixel(x, y);
            const int luma = (px[0] * 3 + px[1] * 6 + px[2]) / 10;
            light += luma > 150 ? 1 : 0;
            dark += luma < 60 ? 1 : 0;
        }
    EXPECT_GT(light, 150u) << "no bright glyph pixels in the title line";
    EXPECT_GT(dark, 2000u) << "no dark background between the glyphs";
    p.title = "Thank you!";
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage second = eyeSnapshot();
    EXPECT_GT(changed(first, second, lo, hi), 100u) << "another title drew the same pixels";
    EXPECT_EQ(changed(first, second, pixelOf(p, {0.0f, 0.2f}), pixelOf(p, {1.0f, 1.0f})), 0u)
        << "the title changed pixels below the title line";
}

TEST_F(RenderPanel, TheHighlightedOptionStandsOutAndFollowsHighlighted) {
    HeadsetPanel p = question();
    // A point of each box's fill, clear of its centred label.
    const auto sample = [&](const RgbaImage& image, int i) {
        const float w = (1.0f - 0.08f - 4 * 0.015f) / 5.0f;
        return at(image, pixelOf(p, {0.04f + float(i) * (w + 0.015f) + 0.2f * w, 0.61f}));
    };
    for (int highlighted : {1, 3}) {
        p.highlighted = highlighted;
        ASSERT_TRUE(renderer->setHeadsetPanel(p));
        const RgbaImage image = eyeSnapshot();
        const int other = highlighted == 1 ? 0 : 1;
        for (int i = 0; i < 5; ++i) {
            if (i == highlighted) continue;
            EXPECT_LE(differs(sample(image, i), sample(image, other)), 2)
                << "option " << i << " differs from option " << other;
            EXPECT_GT(differs(sample(image, i), sample(image, highlighted)), 80)
                << "option " << i << " looks like the highlighted one (" << highlighted << ")";
        }
        const uint8_t* h = sample(image, highlighted);
        EXPECT_GT(int(h[0]), int(h[2]) + 100) << "the highlight is not the warm highlight colour";
    }
}

TEST_F(RenderPanel, AnInvisiblePanelLeavesEveryPixelAsWithoutOne) {
    addMannequin(core::Pose::rest(core::humanoidLayout()));
    const ViewParams view = eyeView({0.0f, 1.4f, 1.5f}, {0.0f, 1.0f, 0.0f});
    const RgbaImage none = eyeSnapshot(view);
    HeadsetPanel p = question();
    p.visible = false;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_TRUE(eyeSnapshot(view).rgba == none.rgba);
    EXPECT_EQ(renderer->headsetPanelRedraws(), 0u) << "an invisible panel was drawn";
    p.visible = true;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_FALSE(eyeSnapshot(view).rgba == none.rgba);
    p.visible = false;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_TRUE(eyeSnapshot(view).rgba == none.rgba) << "a hidden panel left pixels";
    // Seen from behind: not drawn.
    p.visible = true;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const ViewParams behind = eyeView({0.0f, 1.5f, -2.5f}, {0.0f, 1.5f, -1.0f});
    const RgbaImage back = eyeSnapshot(behind);
    p.visible = false;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_TRUE(eyeSnapshot(behind).rgba == back.rgba) << "the panel is drawn from behind";
}

TEST_F(RenderPanel, UnchangedContentIsNotDrawnAgainAndThePointerDotCostsNoRedraw) {
    HeadsetPanel p = question();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage first = eyeSnapshot();
    EXPECT_EQ(renderer->headsetPanelRedraws(), 1u);
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(renderer->setHeadsetPanel(p));
    p.center.x += 0.01f;  // moving it is not a new drawing either
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    p.center.x -= 0.01f;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_TRUE(eyeSnapshot().rgba == first.rgba);
    EXPECT_EQ(renderer->headsetPanelRedraws(), 1u);
    // The pointer's dot where the ray meets the panel's centre.
    p.pointerHit = p.center;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage pointed = eyeSnapshot();
    EXPECT_EQ(renderer->headsetPanelRedraws(), 1u);
    const glm::vec2 centre = pixelOf(p, {0.5f, 0.5f});
    EXPECT_GT(differs(at(first, centre), at(pointed, centre)), 100) << "no pointer dot at the panel's centre";
    EXPECT_GT(changed(first, pointed, centre - glm::vec2(12.0f), centre + glm::vec2(12.0f)), 20u);
    EXPECT_EQ(changed(first, pointed, centre - glm::vec2(12.0f), centre + glm::vec2(12.0f), true), 0u);
    p.highlighted = 2;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_EQ(renderer->headsetPanelRedraws(), 2u);
}

TEST_F(RenderPanel, SliderAndNumberPanelsDrawTheirControls) {
    HeadsetPanel p = question();
    p.kind = HeadsetPanel::Kind::Slider;
    p.options = {"not at all", "completely"};
    p.value = -1.0f;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage unset = eyeSnapshot();
    p.value = 0.75f;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage set = eyeSnapshot();
    const glm::vec2 marker = pixelOf(p, {0.12f + 0.75f * 0.76f, 0.64f});
    EXPECT_GT(differs(at(unset, marker), at(set, marker)), 60) << "no marker at value 0.75";
    const uint8_t* m = at(set, marker);
    EXPECT_GT(int(m[0]), int(m[2]) + 100);
    // Only around the marker.
    EXPECT_EQ(changed(unset, set, marker - glm::vec2(16.0f), marker + glm::vec2(16.0f), true), 0u);
    p.kind = HeadsetPanel::Kind::Number;
    p.body = "42";
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage fortyTwo = eyeSnapshot();
    p.body = "17";
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage seventeen = eyeSnapshot();
    EXPECT_GT(changed(fortyTwo, seventeen, pixelOf(p, {0.3f, 0.56f}), pixelOf(p, {0.7f, 0.8f})), 30u);
    EXPECT_EQ(changed(fortyTwo, seventeen, pixelOf(p, {0.3f, 0.56f}), pixelOf(p, {0.7f, 0.8f}), true), 0u);
}

TEST_F(RenderPanel, AVisiblePanelDrawsTheSamePixelsAfterAMoveToAnotherDevice) {
    HeadsetPanel p = question();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const RgbaImage before = eyeSnapshot();
    ContextOptions options;
    options.applicationName = "posesynth panel move test";
    options.validation = true;
    auto next = Context::create(options);
    ASSERT_TRUE(next) << next.message();
    ASSERT_TRUE(renderer->moveToContext(*next.value()));
    EXPECT_TRUE(eyeSnapshot().rgba == before.rgba) << "the panel changed on the new device";
    EXPECT_EQ(renderer->headsetPanelRedraws(), 1u) << "the move drew the panel again on the CPU";
    p.highlighted = 4;  // and it still follows its content there
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_FALSE(eyeSnapshot().rgba == before.rgba);
    EXPECT_EQ(next.value()->validationErrors(), 0u) << next.value()->firstValidationError();
    renderer.reset();  // before the Context it now lives on
}

TEST_F(RenderPanel, OddContentIsDrawnWithoutCrashingAndABadSizeHidesThePanel) {
    HeadsetPanel p = question();
    const RgbaImage none = eyeSnapshot();
    // Text far longer than the panel, bytes that are not UTF-8, Latin-1 and characters the font
    // lacks, more options than fit, a highlighted index out of range, a NaN slider value.
    p.title = std::string(5000, 'W');
    p.body = "Caf\xc3\xa9 \xe2\x82\xac \xff\xfe broken \xe2\x82 " + std::string(100000, 'x') + " end";
    p.options.assign(40, "a rather long option label");
    p.highlighted = 99;
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_FALSE(eyeSnapshot().rgba == none.rgba);
    p.kind = HeadsetPanel::Kind::Slider;
    p.value = std::nanf("");
    p.options.clear();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    const uint64_t redraws = renderer->headsetPanelRedraws();
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_EQ(renderer->headsetPanelRedraws(), redraws) << "a NaN value counts as a change every frame";
    p.kind = HeadsetPanel::Kind::Number;
    p.body.clear();
    p.sizeMetres = {0.2f, 1.5f};  // taller than wide
    ASSERT_TRUE(renderer->setHeadsetPanel(p));
    EXPECT_FALSE(eyeSnapshot().rgba == none.rgba);
    // Sizes that place nothing: hidden, as if invisible.
    for (glm::vec2 size :
         {glm::vec2(0.0f, 0.5f), glm::vec2(-1.0f, 0.5f), glm::vec2(std::nanf(""), 0.5f), glm::vec2(0.9f, INFINITY)}) {
        p.sizeMetres = size;
        ASSERT_TRUE(renderer->setHeadsetPanel(p));
        EXPECT_TRUE(eyeSnapshot().rgba == none.rgba) << size.x << " x " << size.y;
    }
}
