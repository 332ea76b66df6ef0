// The control panel's layout in the window's panel column (440 px wide) at the heights of a
// 1400x640 and a 1920x1080 window, for every shipped experiment, checked from the rectangles of the
// items the panel drew (ControlPanel::items(): every widget, label, value, header, table cell and
// axis label), with Dear ImGui's default font as in the window: no item is clipped by its cell or
// the panel, no two items overlap, and scrolling with the mouse wheel brings every section (the ik
// converters' included) fully into view. The same checks run on the real window under Xvfb in
// tests/e2e/test_panel.cpp.
#include "panel_layout_check.hpp"
#include "posesynth/app/panel.hpp"
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>
#include <imgui.h>

#include <algorithm>
#include <cfloat>
#include <filesystem>
#include <set>
#include <sstream>

using namespace posesynth;
namespace fs = std::filesystem;

namespace {

class PanelAt {
public:
    PanelAt(const fs::path& file, float height, float scale)
        : width(float(app::panelColumnWidth(scale))), height_(height) {
        auto loaded = config::loadExperimentFile(file.string());
        if (!loaded.ok()) {
            error = loaded.diagnostics.empty() ? "load failed" : loaded.diagnostics[0].format();
            return;
        }
        experiment_ = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
        path_ = std::make_unique<core::ParameterPath>(experiment_->graph);
        panel = std::make_unique<app::ControlPanel>(experiment_->graph, *path_);
        panel->setFontScale(scale);
        ImGui::CreateContext();
        ImGuiIO& io = ImGui::GetIO();
        io.IniFilename = nullptr;
        io.DisplaySize = ImVec2(1920.0f, height);
        unsigned char* pixels = nullptr;
        int w = 0, h = 0;
        io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
        // Some frame times, so that the graph has values and its axis a scale above 20 ms.
        for (int i = 0; i < 50; ++i) panel->addFrameTime(float(i % 7) * 4.5f);
        for (int i = 0; i < 4; ++i) frame(0.0f);  // the font scale, then the tables' column widths
    }
    ~PanelAt() {
        if (ImGui::GetCurrentContext()) ImGui::DestroyContext();
    }
    // One UI frame with the pointer over the panel and this much wheel (negative: down).
    void frame(float wheel) {
        ImGuiIO& io = ImGui::GetIO();
        io.DeltaTime = 1.0f / 90.0f;
        io.MousePos = ImVec2(width / 2.0f, height_ / 2.0f);
        io.MouseWheel = wheel;
        ImGui::NewFrame();
        app::PanelStatus status;
        status.experiment = experiment_->name.c_str();
        status.runtime = "PoseSynth simulated runtime";
        status.session = "focused";
        status.frame = 123456;
        panel->draw(status, 0.0f, 0.0f, width, height_);
        ImGui::Render();
    }
    const config::Experiment& experiment() const { return *experiment_; }

    const float width;  // the window's panel column at this font scale
    std::string error;
    std::unique_ptr<app::ControlPanel> panel;

private:
    float height_;
    std::unique_ptr<config::Experiment> experiment_;
    std::unique_ptr<core::ParameterPath> path_;
};

// The ids of every section header and widget the panel has for this experiment's graph.
std::vector<std::string> expectedItems(const config::Experiment& e) {
    std::vector<std::string> ids;
    for (size_t c = 0; c < e.graph.converterCount(); ++c) {
        const core::Converter& conv = e.graph.converter(c);
        ids.push_back(conv.name() + "/enabled");
        for (const core::ParameterInfo& p : conv.parameters())
            if (p.name != core::kCalibrateParameter.name) {
                ids.push_back(conv.name() + "/" + p.name);
                ids.push_back(conv.name() + "/" + p.name + ":value");
            }
    }
    return ids;
}

std::vector<fs::path> shippedExperiments() {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(fs::path(POSESYNTH_SOURCE_DIR) / "config/experiments"))
        if (entry.path().extension() == ".toml") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    return files;
}

// Scrolls the panel from top to bottom, checking the layout at every step; returns the ids of the
// items that were wholly in view at some step.
std::set<std::string> scrollThrough(PanelAt& p, float height, const std::string& where) {
    std::set<std::string> seen;
    float lastTop = FLT_MAX;
    for (int step = 0; step < 200; ++step) {
        const auto items = p.panel->items();
        EXPECT_EQ(p.panel->itemsLeftOut(), 0u) << where;
        for (const std::string& problem : test::panelLayoutProblems(items, p.width))
            ADD_FAILURE() << where << ", scroll step " << step << ": " << problem;
        for (const app::PanelItem& i : items)
            if (i.visible && i.rect.y0 >= 0.0f && i.rect.y1 <= height) seen.insert(i.what);
        const float top = items.empty() ? 0.0f : items.front().rect.y0;
        if (top == lastTop) break;  // the wheel no longer moves the panel: its end is in view
        lastTop = top;
        p.frame(-1.0f);
    }
    return seen;
}

}  // namespace

// Heights of a 1400x640 and a 1920x1080 window at font scale 1; at 1080 also larger scales, whose
// column is wider (panelColumnWidth).
TEST(PanelLayout, EveryExperimentReadsWholeAt1400x640And1920x1080) {
    const auto files = shippedExperiments();
    ASSERT_GE(files.size(), 8u);
    const std::pair<float, float> sizes[] = {{640.0f, 1.0f}, {1080.0f, 1.0f}, {1080.0f, 1.5f}, {1080.0f, 2.0f}};
    for (const fs::path& file : files)
        for (auto [height, scale] : sizes) {
            const std::string where = file.filename().string() + " at height " + std::to_string(int(height)) +
                                      ", scale " + std::to_string(scale);
            PanelAt p(file, height, scale);
            ASSERT_TRUE(p.error.empty()) << where << ": " << p.error;
            const std::set<std::string> seen = scrollThrough(p, height, where);
            for (const std::string& id : expectedItems(p.experiment()))
                EXPECT_TRUE(seen.count(id)) << where << ": " << id << " never wholly in view";
            for (const char* id : {"frametime/plot", "frametime/axis/0", "frametime/axis/half", "frametime/axis/top"})
                EXPECT_TRUE(seen.count(id)) << where << ": " << id;
        }
}

TEST(PanelLayout, TheColumnGrowsWithTheFontScale) {
    EXPECT_EQ(app::panelColumnWidth(1.0f), 440u);
    EXPECT_EQ(app::panelColumnWidth(1.5f), 660u);
    EXPECT_EQ(app::panelColumnWidth(3.0f), 1320u);
}

// The ik sections sit below the fold of a 640 px panel; the wheel brings them up, whole.
TEST(PanelLayout, TheWheelReachesTheIkSectionsAt640) {
    PanelAt p(fs::path(POSESYNTH_SOURCE_DIR) / "config/experiments/coembodiment_weighted.toml", 640.0f, 1.0f);
    ASSERT_TRUE(p.error.empty()) << p.error;
    auto visibleAtStart = [&](const std::string& id) {
        for (const app::PanelItem& i : p.panel->items())
            if (i.what == id) return i.visible && i.rect.y1 <= 640.0f;
        return false;
    };
    EXPECT_FALSE(visibleAtStart("trackB/enabled")) << "the test needs a section below the fold";
    const std::set<std::string> seen = scrollThrough(p, 640.0f, "coembodiment_weighted");
    for (const char* id : {"trackA/enabled", "trackB/enabled"}) EXPECT_TRUE(seen.count(id)) << id;
    bool anyIkSlider = false;
    for (const std::string& id : seen) anyIkSlider = anyIkSlider || id.rfind("trackB/", 0) == 0;
    EXPECT_TRUE(anyIkSlider);
}

// The axis: labels 0, half and the top of the scale in ms, each at the height of its scale line
// (the top one at the plot's top), left of the plot.
TEST(PanelLayout, FrameTimeGraphHasALabelledMsAxis) {
    EXPECT_EQ(app::ControlPanel::frameTimeScale(0.0f), 20.0f);
    EXPECT_EQ(app::ControlPanel::frameTimeScale(11.1f), 20.0f);
    EXPECT_EQ(app::ControlPanel::frameTimeScale(27.0f), 50.0f);
    EXPECT_EQ(app::ControlPanel::frameTimeScale(50.0f), 50.0f);
    EXPECT_EQ(app::ControlPanel::frameTimeScale(51.0f), 100.0f);
    EXPECT_EQ(app::ControlPanel::frameTimeScale(180.0f), 200.0f);
    EXPECT_GE(app::ControlPanel::frameTimeScale(std::numeric_limits<float>::quiet_NaN()), 1e6f);

    PanelAt p(fs::path(POSESYNTH_SOURCE_DIR) / "config/experiments/tail_creature.toml", 640.0f, 1.0f);
    ASSERT_TRUE(p.error.empty()) << p.error;
    auto find = [&](std::string_view id) {
        for (const app::PanelItem& i : p.panel->items())
            if (i.what == id) return std::optional<app::PanelRect>(i.rect);
        return std::optional<app::PanelRect>();
    };
    const auto plot = find("frametime/plot"), zero = find("frametime/axis/0"), half = find("frametime/axis/half"),
               top = find("frametime/axis/top");
    ASSERT_TRUE(plot && zero && half && top);
    // The frame times reach 27 ms: the scale is 50 ms, labelled "0", "25" and "50 ms".
    EXPECT_FLOAT_EQ(top->x1 - top->x0, ImGui::CalcTextSize("50 ms").x);
    EXPECT_FLOAT_EQ(half->x1 - half->x0, ImGui::CalcTextSize("25").x);
    EXPECT_FLOAT_EQ(zero->x1 - zero->x0, ImGui::CalcTextSize("0").x);
    for (const auto& label : {*zero, *half, *top}) EXPECT_LE(label.x1, plot->x0);
    EXPECT_FLOAT_EQ(top->y0, plot->y0);
    EXPECT_FLOAT_EQ(zero->y1, plot->y1);
    EXPECT_NEAR(half->centerY(), plot->centerY(), 1.0f);
}
