// The control panel of `posesynth run --window`, in-process under Xvfb: the run's frame loop with
// a probe that drives the panel with pointer events (as a mouse would: hover, press, release on
// the widget where the panel drew it) and reads the window image back. Checked: the window shows
// both the panel and the avatars; a weight slider, a solo button, the calibrate button (and its confirm) and an
// enable box, worked through the UI, change the fused Pose (or the graph) through the parameter
// path with origin "panel"; the eye images are the same with and without the panel; steady-state
// frames with the panel allocate nothing (operator new and Dear ImGui's allocator counted).
#include "../support/allocation_counter.hpp"
#include "../support/panel_layout_check.hpp"
#include "posesynth/app/panel.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/render/image_io.hpp"

#include <gtest/gtest.h>
#include <imgui.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>

using namespace posesynth;
namespace fs = std::filesystem;

namespace {

const std::string kExperiment = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/coembodiment_weighted.toml";

// Largest difference between two Poses' joint rotations over one joint group (q and -q are the
// same rotation). 0 when the group's rotations are the same numbers.
double groupDifference(const core::Pose& a, const core::Pose& b, const core::JointGroup& g) {
    double worst = 0.0;
    for (uint32_t j = g.first; j < g.first + g.count; ++j) {
        const core::Quat& p = a.joints[j];
        const core::Quat& q = b.joints[j];
        const double same =
            std::max({std::abs(p.w - q.w), std::abs(p.x - q.x), std::abs(p.y - q.y), std::abs(p.z - q.z)});
        const double flip =
            std::max({std::abs(p.w + q.w), std::abs(p.x + q.x), std::abs(p.y + q.y), std::abs(p.z + q.z)});
        worst = std::max(worst, std::min(same, flip));
    }
    return worst;
}

// A click is three UI frames: hover, press, release (a slider's drag four: hover, press, move, release).
struct Click {
    uint64_t frame;  // the hover frame; press at +1, release at +2
    std::string widget;
};

class Probe final : public app::PanelProbe, public app::PoseSink {
public:
    std::vector<Click> clicks;
    uint64_t windowFrame = UINT64_MAX;
    std::vector<std::string> missing;  // widgets the panel did not show when they were clicked
    render::RgbaImage window;
    // Copied during the run (the graph and the parameter path end with it).
    std::vector<core::AppliedChange> applied;
    core::LayoutPtr layout;
    std::map<std::string, double> lastWeights;
    bool mixerEnabled = true;
    // Per evaluated frame, per group of the fused Pose: the difference from user B's Pose.
    std::vector<std::vector<double>> fromB;

    bool pointer(uint64_t frame, const app::ControlPanel& panel, float& x, float& y, bool& down) override {
        x = y = -1.0f;
        down = false;
        for (const Click& c : clicks) {
            // Sliders are dragged (a click leaves them): pressed at their right end, moved to the
            // window's left edge (over 100 pixels: past the minimum of a [0, 1] weight) and released
            // there. Everything else is clicked in the middle.
            const bool slider = c.widget.find("/weight/") != std::string::npos;
            if (frame < c.frame || frame > c.frame + (slider ? 3 : 2)) continue;
            const auto rect = panel.widget(c.widget);
            if (!rect) {
                if (frame == c.frame) missing.push_back(c.widget);
                return true;
            }
            x = !slider ? rect->centerX() : frame >= c.frame + 2 ? 1.0f : rect->x1 - 1.0f;
            y = rect->centerY();
            down = slider ? frame == c.frame + 1 || frame == c.frame + 2 : frame == c.frame + 1;
        }
        return true;
    }
    bool wantsWindow(uint64_t frame) override { return frame == windowFrame; }
    void windowPixels(uint64_t, uint32_t width, uint32_t height, const std::vector<uint8_t>& rgba) override {
        window.width = width;
        window.height = height;
        window.rgba = rgba;
    }
    void consume(const app::FrameOutput& frame) override {
        const core::Graph& g = *frame.graph;
        const core::Pose& fused = g.pose(*g.findPose("fused"));
        const core::Pose& b = g.pose(*g.findPose("userB"));
        std::vector<double> row;
        for (const core::JointGroup& group : fused.layout->groups()) row.push_back(groupDifference(fused, b, group));
        fromB.push_back(std::move(row));
        const core::Converter* mixer = nullptr;
        for (size_t c = 0; c < g.converterCount(); ++c)
            if (g.converter(c).name() == "mix") mixer = &g.converter(c);
        const core::Converter& mix = *mixer;
        for (const char* name : {"weight/userA/Head", "weight/userB/Head"})
            lastWeights[name] = mix.parameter(name).value_or(-1.0);
        mixerEnabled = mix.enabled();
    }
};

struct PanelRun {
    int rc = -1;
    std::string output;
};

PanelRun runWithPanel(app::RunOptions o, Probe& probe) {
    app::SessionParts parts;
    parts.panel.probe = &probe;
    parts.sinks.push_back(&probe);
    parts.onGraph = [&](core::Graph& g, core::ParameterPath& p) {
        probe.layout = g.pose(*g.findPose("fused")).layout;
        p.addListener([&probe](const core::AppliedChange& a) { probe.applied.push_back(a); });
    };
    std::ostringstream out, err;
    PanelRun r;
    r.rc = app::runSession(o, parts, out, err);
    r.output = out.str() + err.str();
    return r;
}

app::RunOptions windowOptions(int64_t frames) {
    app::RunOptions o;
    o.file = kExperiment;
    o.headless = true;
    o.window = true;
    o.frames = frames;
    return o;
}

// The first frame at which a change of the parameter was applied with origin "panel".
std::optional<uint64_t> appliedFrame(const std::vector<core::AppliedChange>& applied, const std::string& converter,
                                     const std::string& name, double value) {
    for (const core::AppliedChange& a : applied)
        if (a.origin == "panel" && a.change.converter == converter && a.change.name == name && a.change.value == value)
            return a.frame;
    return std::nullopt;
}

bool bright(const uint8_t* p) {
    return p[0] > 200 && p[1] > 200 && p[2] > 200;
}
bool saturated(const uint8_t* p) {
    return std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]}) > 60;
}

}  // namespace

TEST(Panel, ShowsBesideTheAvatarsAndItsWidgetsChangeTheGraph) {
    Probe probe;
    probe.clicks = {{8, "mix/weight/userA/Left Arm"},  // weight of A in the left arm -> 0
                    {20, "mix/solo/userB"},            // B alone in every group
                    {28, "calibrate/A"},               // asks to confirm ...
                    {32, "calibrate/A/confirm"},       // ... user A's IK measures the T-pose
                    {36, "mix/enabled"}};              // the mixer off
    probe.windowFrame = 16;
    app::RunOptions o = windowOptions(42);
    o.validation = true;
    const PanelRun run = runWithPanel(o, probe);
    ASSERT_EQ(run.rc, 0) << run.output;
    EXPECT_EQ(run.output.find("Vulkan validation"), std::string::npos) << run.output;
    EXPECT_EQ(run.output.find("no control panel"), std::string::npos) << run.output;
    EXPECT_TRUE(probe.missing.empty()) << "not on the panel: " << probe.missing.front();
    ASSERT_NE(probe.layout, nullptr);
    ASSERT_GE(probe.fromB.size(), 42u);  // every submitted frame (and a skipped one) was evaluated

    // The window: the panel on the left (dark background, light text, blue headers), the view with
    // the avatars on the right (the mannequins' group colours).
    const render::RgbaImage& img = probe.window;
    ASSERT_EQ(img.width, 440u + 960u) << "window read back at frame " << probe.windowFrame;
    ASSERT_EQ(img.height, 640u);
    if (const char* dir = std::getenv("POSESYNTH_PANEL_TEST_OUT"))
        (void)render::writePng(std::string(dir) + "/panel_window.png", img);
    size_t panelText = 0, panelBlue = 0, viewColour = 0;
    for (uint32_t y = 0; y < 540; ++y)
        for (uint32_t x = 0; x < img.width; ++x) {
            const uint8_t* p = &img.rgba[(size_t(y) * img.width + x) * 4];
            if (x < 440) {
                panelText += bright(p);
                panelBlue += p[2] > p[0] + 60 && p[2] > 120;
            } else {
                viewColour += saturated(p);
            }
        }
    EXPECT_GT(panelText, 1000u) << "the panel's text";
    EXPECT_GT(panelBlue, 2000u) << "the panel's header bars";
    EXPECT_GT(viewColour, 1500u) << "the avatars in the view";

    const core::LayoutPtr& layout = probe.layout;
    const size_t arm = *layout->findGroup("Left Arm");
    const size_t spine = *layout->findGroup("Spine");

    // 1. The slider, dragged left past its minimum: A's left-arm weight 0, so the fused left arm is B's
    //    (the mixer skips weight 0), while the other groups stay a 70/30 mix.
    const auto slid = appliedFrame(probe.applied, "mix", "weight/userA/Left Arm", 0.0);
    std::ostringstream changes;
    for (const core::AppliedChange& a : probe.applied)
        changes << a.frame << ' ' << a.origin << ' ' << a.change.converter << '.' << a.change.name << '='
                << a.change.value << '\n';
    ASSERT_TRUE(slid) << "no panel change of the slider's weight reached the graph; applied:\n" << changes.str();
    EXPECT_LE(*slid, 12u);
    for (uint64_t f = 2; f < *slid; ++f) EXPECT_GT(probe.fromB[f][arm], 1e-3) << "frame " << f;
    for (uint64_t f = *slid; f < 20; ++f) {
        EXPECT_EQ(probe.fromB[f][arm], 0.0) << "frame " << f;
        EXPECT_GT(probe.fromB[f][spine], 1e-3) << "frame " << f;
    }

    // 2. Solo B: every group is B's from the frame the batch applied (one batch, one frame).
    const auto solo = appliedFrame(probe.applied, "mix", "weight/userB/Spine", 1.0);
    ASSERT_TRUE(solo);
    EXPECT_EQ(appliedFrame(probe.applied, "mix", "weight/userA/Spine", 0.0), solo);
    for (uint64_t f = *solo; f < 34; ++f)
        for (size_t group = 0; group < layout->groups().size(); ++group)
            EXPECT_EQ(probe.fromB[f][group], 0.0) << "frame " << f << " group " << layout->groups()[group].label;
    EXPECT_EQ(probe.lastWeights["weight/userA/Head"], 0.0);
    EXPECT_EQ(probe.lastWeights["weight/userB/Head"], 1.0);

    // 3. Calibrate: submitted for user A's IK converter.
    //    Only after the confirm (pressed at frame 33): the first click (released at 30) asked.
    const auto calibrated = appliedFrame(probe.applied, "trackA", "calibrate", 1.0);
    ASSERT_TRUE(calibrated);
    EXPECT_GT(*calibrated, 31u);
    EXPECT_FALSE(appliedFrame(probe.applied, "trackB", "calibrate", 1.0));

    // 4. The enable box: the mixer is off.
    bool disabled = false;
    for (const core::AppliedChange& a : probe.applied)
        disabled = disabled || (a.origin == "panel" && a.change.kind == core::ParameterChange::Kind::Enable &&
                                a.change.converter == "mix" && a.change.value == 0.0);
    EXPECT_TRUE(disabled);
    EXPECT_FALSE(probe.mixerEnabled);
}

TEST(Panel, IsNeverInTheEyeImages) {
    // The same run with and without the panel: identical eye images (the panel is drawn in the
    // window's own pass only). No pointer: nothing on the panel is touched.
    std::map<bool, std::vector<render::RgbaImage>> eyes;
    for (bool panel : {true, false}) {
        const fs::path dir = fs::path(POSESYNTH_TEST_WORK_DIR) / (panel ? "panel_eyes_on" : "panel_eyes_off");
        fs::remove_all(dir);
        Probe probe;
        app::RunOptions o = windowOptions(3);
        o.panel = panel;
        o.captureDir = dir.string();
        o.captureEvery = 2;
        const PanelRun run = runWithPanel(o, probe);
        ASSERT_EQ(run.rc, 0) << run.output;
        for (const char* eye : {"left", "right"}) {
            auto image = render::readPng((dir / (std::string("frame_000002_") + eye + ".png")).string());
            ASSERT_TRUE(image) << image.message();
            eyes[panel].push_back(std::move(image.value()));
        }
    }
    for (size_t e = 0; e < 2; ++e) {
        ASSERT_EQ(eyes[true][e].rgba.size(), eyes[false][e].rgba.size());
        EXPECT_TRUE(eyes[true][e].rgba == eyes[false][e].rgba) << "eye " << e << " differs with the panel on";
    }
}

namespace {

// Copies the panel's items at one frame and reads the window back at the same frame.
class LayoutProbe final : public app::PanelProbe {
public:
    uint64_t at = 0;
    std::vector<app::PanelItem> items;
    std::vector<std::string> names;  // the items' `what`, kept past the run
    float width = 0.0f;
    uint32_t windowWidth = 0, windowHeight = 0;
    bool pointer(uint64_t frame, const app::ControlPanel& panel, float& x, float& y, bool& down) override {
        x = y = -1.0f;
        down = false;
        if (frame == at) {
            items.assign(panel.items().begin(), panel.items().end());
            for (const app::PanelItem& i : items) names.push_back(i.what);
            for (size_t i = 0; i < items.size(); ++i) items[i].what = names[i].c_str();
        }
        return true;
    }
    bool wantsWindow(uint64_t frame) override { return frame == at; }
    void windowPixels(uint64_t, uint32_t w, uint32_t h, const std::vector<uint8_t>&) override {
        windowWidth = w;
        windowHeight = h;
    }
};

}  // namespace

// The real window under Xvfb at 1400x640 (the default) and 1920x1080 (a 1480x1080 view): the items
// the panel drew in the window are whole and apart, the frame-time axis is there, and the window
// is the size asked for (the panel column 440 px wide).
TEST(Panel, LayoutIsWholeInTheWindowAt1400x640And1920x1080) {
    for (auto [viewWidth, viewHeight] : {std::pair<uint32_t, uint32_t>{960, 540}, {1480, 1080}}) {
        LayoutProbe probe;
        probe.at = 6;
        app::RunOptions o = windowOptions(8);
        o.spectatorWidth = viewWidth;
        o.spectatorHeight = viewHeight;
        app::SessionParts parts;
        parts.panel.probe = &probe;
        std::ostringstream out, err;
        ASSERT_EQ(app::runSession(o, parts, out, err), 0) << out.str() << err.str();
        const uint32_t height = std::max(viewHeight, 640u);
        EXPECT_EQ(probe.windowWidth, 440u + viewWidth);
        EXPECT_EQ(probe.windowHeight, height);
        ASSERT_FALSE(probe.items.empty());
        for (const std::string& problem : test::panelLayoutProblems(probe.items, 440.0f))
            ADD_FAILURE() << probe.windowWidth << "x" << probe.windowHeight << ": " << problem;
        size_t axis = 0, visible = 0;
        for (const app::PanelItem& i : probe.items) {
            axis += std::string_view(i.what).rfind("frametime/axis/", 0) == 0 && i.visible;
            visible += i.visible && i.rect.y1 <= float(height);
        }
        EXPECT_EQ(axis, 3u);
        EXPECT_GT(visible, 60u) << "the grid, the users and the ik sections";
    }
}

namespace {

uint64_t gImguiAllocations = 0;
void* countingImguiAlloc(size_t size, void*) {
    ++gImguiAllocations;
    return std::malloc(size);
}
void countingImguiFree(void* p, void*) {
    std::free(p);
}

// Takes both allocation counts at two frames of the run.
class CountingProbe final : public app::PanelProbe {
public:
    uint64_t from = 0, to = 0;
    std::array<uint64_t, 2> atFrom{}, atTo{};
    bool pointer(uint64_t frame, const app::ControlPanel&, float& x, float& y, bool& down) override {
        x = y = -1.0f;
        down = false;
        if (frame == from) atFrom = {test::allocationCount(), gImguiAllocations};
        if (frame == to) atTo = {test::allocationCount(), gImguiAllocations};
        return true;
    }
};

}  // namespace

TEST(Panel, SteadyStateFramesDoNotAllocate) {
    ImGui::SetAllocatorFunctions(countingImguiAlloc, countingImguiFree);
    CountingProbe probe;
    probe.from = 30;  // after the first-use allocations (fonts, vertex buffers, table state)
    probe.to = 80;
    app::SessionParts parts;
    parts.panel.probe = &probe;
    std::ostringstream out, err;
    uint64_t total = 0;
    int rc = -1;
    {
        test::AllocationCounter counter;
        rc = app::runSession(windowOptions(int64_t(probe.to) + 2), parts, out, err);
        total = counter.stop();
    }
    ImGui::SetAllocatorFunctions([](size_t size, void*) { return std::malloc(size); },
                                 [](void* p, void*) { std::free(p); });
    ASSERT_EQ(rc, 0) << out.str() << err.str();
    EXPECT_GT(total, 1000u) << "the counter must see the set-up's allocations";
    EXPECT_GT(probe.atFrom[1], 0u) << "Dear ImGui's allocator was not counted";
    EXPECT_EQ(probe.atTo[0], probe.atFrom[0]) << "operator new in frames " << probe.from << ".." << probe.to;
    EXPECT_EQ(probe.atTo[1], probe.atFrom[1]) << "ImGui allocations in frames " << probe.from << ".." << probe.to;
}
