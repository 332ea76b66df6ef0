// The control panel's widgets without a window or GPU: a Dear ImGui context with no backends
// (display size and font atlas set by the test), pointer state written into ImGuiIO, the panel
// drawn each frame and the parameter path applied at each frame boundary, as the frame loop does.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/panel.hpp"
#include "posesynth/config/experiment.hpp"

#include <gtest/gtest.h>
#include <imgui.h>

#include <algorithm>
#include <array>
#include <cfloat>
#include <sstream>

using namespace posesynth;

namespace {

constexpr const char* kExperiment = R"(version = 1
name = "panel widgets"
[poses]
a = "humanoid"
b = "humanoid"
fused = "humanoid"
[[converters]]
name = "motionA"
type = "keyframes"
output = "a"
keys = [ { t = 0.0, joints = { RightLowerArm = [0, 20, 0] } } ]
[[converters]]
name = "motionB"
type = "keyframes"
output = "b"
keys = [ { t = 0.0, joints = { RightLowerArm = [0, 90, 0] } } ]
[[converters]]
name = "mix"
type = "mixer"
inputs = ["a", "b"]
output = "fused"
weights = { a = 0.7, b = 0.3 }
)";

class HeadlessPanel : public ::testing::Test {
protected:
    void SetUp() override { setUpWith(config::loadExperimentString(kExperiment, "panel_widgets.toml"), 900.0f); }
    void setUpWith(config::LoadResult loaded, float height) {
        panelHeight = height;
        ASSERT_TRUE(loaded.ok()) << (loaded.diagnostics.empty() ? "" : loaded.diagnostics[0].format());
        experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
        path = std::make_unique<core::ParameterPath>(experiment->graph);
        panel = std::make_unique<app::ControlPanel>(experiment->graph, *path);
        ImGui::CreateContext();
        ImGuiIO& io = ImGui::GetIO();
        io.IniFilename = nullptr;
        io.DisplaySize = ImVec2(1400.0f, height);
        unsigned char* pixels = nullptr;
        int w = 0, h = 0;
        io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);           // builds the atlas (no texture upload here)
        for (int i = 0; i < 3; ++i) frame(-1.0f, -1.0f, false);  // tables settle their column widths
    }
    void TearDown() override {
        if (ImGui::GetCurrentContext()) ImGui::DestroyContext();
    }

    // One UI frame with this pointer, then the frame boundary.
    void frame(float x, float y, bool down) {
        ImGuiIO& io = ImGui::GetIO();
        io.DeltaTime = 1.0f / 90.0f;
        io.MousePos = x < 0.0f ? ImVec2(-FLT_MAX, -FLT_MAX) : ImVec2(x, y);
        io.MouseDown[0] = down;
        ImGui::NewFrame();
        app::PanelStatus status;
        panel->draw(status, 0.0f, 0.0f, 440.0f, panelHeight);
        ImGui::Render();
        path->applyDue(frameNumber);
        experiment->graph.evaluate({double(frameNumber) / 90.0, frameNumber});
        ++frameNumber;
    }
    void click(const std::string& widget) {
        const auto r = panel->widget(widget);
        ASSERT_TRUE(r) << widget << " is not on the panel";
        frame(r->centerX(), r->centerY(), false);
        frame(r->centerX(), r->centerY(), true);
        frame(r->centerX(), r->centerY(), false);
    }
    double value(const char* converter, const char* name) {
        return experiment->graph.findConverter(converter)->parameter(name).value_or(-1.0);
    }

    std::unique_ptr<config::Experiment> experiment;
    std::unique_ptr<core::ParameterPath> path;
    std::unique_ptr<app::ControlPanel> panel;
    uint64_t frameNumber = 0;
    float panelHeight = 900.0f;
};

}  // namespace

TEST(PanelShares, WeightOverSumWithTheMixersAllZeroRule) {
    std::array<double, 3> shares{};
    app::mixerShares(std::array<double, 2>{0.7, 0.3}, std::array<uint8_t, 2>{1, 1}, {shares.data(), 2});
    EXPECT_DOUBLE_EQ(shares[0], 0.7);
    EXPECT_DOUBLE_EQ(shares[1], 0.3);
    app::mixerShares(std::array<double, 2>{0.2, 0.2}, std::array<uint8_t, 2>{1, 1}, {shares.data(), 2});
    EXPECT_DOUBLE_EQ(shares[0], 0.5);
    // All zero: the inputs that have the group count equally; one without it gets nothing.
    app::mixerShares(std::array<double, 3>{0.0, 0.0, 0.0}, std::array<uint8_t, 3>{1, 1, 1}, shares);
    EXPECT_DOUBLE_EQ(shares[2], 1.0 / 3.0);
    app::mixerShares(std::array<double, 3>{0.0, 0.0, 0.9}, std::array<uint8_t, 3>{1, 1, 0}, shares);
    EXPECT_DOUBLE_EQ(shares[0], 0.5);
    EXPECT_DOUBLE_EQ(shares[1], 0.5);
    EXPECT_DOUBLE_EQ(shares[2], 0.0);
}

TEST_F(HeadlessPanel, HasAWidgetForEveryDeclaredParameter) {
    for (size_t c = 0; c < experiment->graph.converterCount(); ++c) {
        const core::Converter& conv = experiment->graph.converter(c);
        EXPECT_TRUE(panel->widget(conv.name() + "/enabled")) << conv.name();
        for (const core::ParameterInfo& p : conv.parameters())
            EXPECT_TRUE(panel->widget(conv.name() + "/" + p.name)) << p.name;
    }
    EXPECT_TRUE(panel->widget("mix/solo/a"));
    EXPECT_TRUE(panel->widget("mix/solo/b/Right Arm"));
    EXPECT_FALSE(panel->widget("mix/weight/c/Spine"));
}

TEST_F(HeadlessPanel, SoloInOneGroupLeavesTheOtherGroups) {
    click("mix/solo/b/Right Arm");
    EXPECT_EQ(value("mix", "weight/b/Right Arm"), 1.0);
    EXPECT_EQ(value("mix", "weight/a/Right Arm"), 0.0);
    EXPECT_NEAR(value("mix", "weight/a/Spine"), 0.7, 1e-6);
    EXPECT_NEAR(value("mix", "weight/b/Left Arm"), 0.3, 1e-6);
    // The fused right arm is b's now.
    const core::Graph& g = experiment->graph;
    const core::Pose& fused = g.pose(*g.findPose("fused"));
    const core::Pose& b = g.pose(*g.findPose("b"));
    const core::JointGroup& arm = fused.layout->groups()[*fused.layout->findGroup("Right Arm")];
    for (uint32_t j = arm.first; j < arm.first + arm.count; ++j) {
        EXPECT_EQ(fused.joints[j].w, b.joints[j].w) << j;
        EXPECT_EQ(fused.joints[j].y, b.joints[j].y) << j;
    }
    ASSERT_FALSE(path->applied().empty());
    EXPECT_EQ(path->applied().back().origin, "panel");
    EXPECT_EQ(panel->submitted(), 1u);
}

TEST_F(HeadlessPanel, EnableBoxAndWideRangeDragGoThroughThePath) {
    click("motionA/enabled");
    EXPECT_FALSE(experiment->graph.findConverter("motionA")->enabled());
    click("motionA/enabled");
    EXPECT_TRUE(experiment->graph.findConverter("motionA")->enabled());
    // time_offset spans ±1e6 s: dragged in small steps (0.01 per pixel), not across the range.
    const auto r = panel->widget("motionA/time_offset");
    ASSERT_TRUE(r);
    frame(r->centerX(), r->centerY(), false);
    frame(r->centerX(), r->centerY(), true);
    for (int i = 1; i <= 5; ++i) frame(r->centerX() + 10.0f * float(i), r->centerY(), true);
    frame(r->centerX() + 50.0f, r->centerY(), false);
    const double offset = value("motionA", "time_offset");
    EXPECT_GT(offset, 0.1);
    EXPECT_LT(offset, 1.0);
    EXPECT_TRUE(panel->lastError().empty()) << panel->lastError();
}

// The value is text right of its drag on the same line, never under the grab.
TEST_F(HeadlessPanel, ShowsEachValueBesideItsSlider) {
    for (const char* id : {"mix/weight/a/Spine", "mix/weight/b/Right Arm", "motionA/time_offset"}) {
        const auto slider = panel->widget(id);
        const auto text = panel->widget(std::string(id) + ":value");
        ASSERT_TRUE(slider && text) << id;
        EXPECT_GE(text->x0, slider->x1) << id;
        EXPECT_LT(text->y0, slider->y1) << id;
        EXPECT_GT(text->y1, slider->y0) << id;
    }
    // The text is the value and its share: 0.70 of 0.70 + 0.30.
    const auto spine = panel->widget("mix/weight/a/Spine:value");
    EXPECT_FLOAT_EQ(spine->x1 - spine->x0, ImGui::CalcTextSize("0.70  70%").x);
}

// A click on a weight (anywhere on it) changes nothing; a drag moves from the current value.
TEST_F(HeadlessPanel, AClickLeavesTheWeightAndADragMovesFromIt) {
    const auto r = panel->widget("mix/weight/a/Spine");
    ASSERT_TRUE(r);
    for (float x : {r->x0 + 1.0f, r->centerX(), r->x1 - 1.0f})
        for (bool down : {false, true, false}) frame(x, r->centerY(), down);
    EXPECT_NEAR(value("mix", "weight/a/Spine"), 0.7, 1e-6);
    EXPECT_EQ(panel->submitted(), 0u);
    // 20 pixels right: the range [0, 1] crosses in 100 pixels, so +0.2.
    frame(r->centerX(), r->centerY(), false);
    frame(r->centerX(), r->centerY(), true);
    frame(r->centerX() + 20.0f, r->centerY(), true);
    frame(r->centerX() + 20.0f, r->centerY(), false);
    EXPECT_NEAR(value("mix", "weight/a/Spine"), 0.9, 1e-5);
}

// Solo buttons carry the input's name, shortened only while it stays unique (not its last letter).
TEST(PanelSolo, LabelsAreUniqueAbbreviationsOfTheInputNames) {
    const std::vector<std::string> tail{"user", "tailMotion"}, pair{"userA", "userB"}, nested{"user", "user2", "u"};
    EXPECT_EQ(app::soloAbbreviation(tail, 0), "user");
    EXPECT_EQ(app::soloAbbreviation(tail, 1), "tail");
    EXPECT_EQ(app::soloAbbreviation(pair, 0), "userA");
    EXPECT_EQ(app::soloAbbreviation(pair, 1), "userB");
    EXPECT_EQ(app::soloAbbreviation(nested, 0), "user");
    EXPECT_EQ(app::soloAbbreviation(nested, 1), "user2");
    EXPECT_EQ(app::soloAbbreviation(nested, 2), "u");
}

namespace {

class TailCreaturePanel : public HeadlessPanel {
protected:
    void SetUp() override {
        setUpWith(
            config::loadExperimentFile(std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/tail_creature.toml"),
            1600.0f);
    }
};

}  // namespace

// Every row of the grid reads left to right without overlap: the group's label, per input its
// drag and value text, then the solo buttons, each as wide as its input's name.
TEST_F(TailCreaturePanel, GridLabelsValuesAndSoloButtonsAreWhole) {
    const core::Converter& mix = *experiment->graph.findConverter("combine");
    std::vector<std::string> groups;
    for (const core::ParameterInfo& p : mix.parameters())
        if (p.weight && std::find(groups.begin(), groups.end(), p.weight->group) == groups.end())
            groups.push_back(p.weight->group);
    float widest = 0.0f;
    for (const std::string& g : groups) widest = std::max(widest, ImGui::CalcTextSize(g.c_str()).x);
    EXPECT_GT(widest, 70.0f) << "a label wider than the old fixed column";
    ASSERT_NE(std::find(groups.begin(), groups.end(), "Tail"), groups.end());
    const ImGuiStyle& style = ImGui::GetStyle();
    for (const std::string& g : groups) {
        const auto label = panel->widget("combine/group/" + g);
        ASSERT_TRUE(label) << g;
        EXPECT_FLOAT_EQ(label->x1 - label->x0, ImGui::CalcTextSize(g.c_str()).x) << g;
        float right = label->x1;
        for (const char* input : {"user", "tailMotion"}) {
            const std::string cell = "combine/weight/" + std::string(input) + "/" + g;
            const auto slider = panel->widget(cell);
            const auto text = panel->widget(cell + ":value");
            ASSERT_TRUE(slider && text) << cell;
            EXPECT_LE(right, slider->x0) << cell;
            EXPECT_LE(slider->x1, text->x0) << cell;
            right = text->x1;
        }
        for (auto [input, short_] : {std::pair{"user", "user"}, std::pair{"tailMotion", "tail"}}) {
            const auto solo = panel->widget("combine/solo/" + std::string(input) + "/" + g);
            ASSERT_TRUE(solo) << input << " " << g;
            EXPECT_LE(right, solo->x0) << input << " " << g;
            EXPECT_FLOAT_EQ(solo->x1 - solo->x0, ImGui::CalcTextSize(short_).x + 2.0f * style.FramePadding.x) << input;
            right = solo->x1;
        }
        EXPECT_LE(right, 440.0f) << g;
    }
    // The user has no Tail: its cell says so (the weight is not mixed), whole.
    const auto tail = panel->widget("combine/weight/user/Tail:value");
    ASSERT_TRUE(tail);
    EXPECT_FLOAT_EQ(tail->x1 - tail->x0, ImGui::CalcTextSize("1.00  unused").x);
}

// --panel-scale: ImGui's global font scale, so the text (and what is sized from it) grows.
TEST_F(TailCreaturePanel, FontScaleGrowsTheText) {
    const auto before = panel->widget("combine/group/Tail");
    ASSERT_TRUE(before);
    panel->setFontScale(2.0f);
    for (int i = 0; i < 3; ++i) frame(-1.0f, -1.0f, false);
    const auto after = panel->widget("combine/group/Tail");
    ASSERT_TRUE(after);
    EXPECT_FLOAT_EQ(ImGui::GetIO().FontGlobalScale, 2.0f);
    EXPECT_NEAR(after->x1 - after->x0, 2.0f * (before->x1 - before->x0), 1.0f);
    EXPECT_NEAR(after->y1 - after->y0, 2.0f * (before->y1 - before->y0), 1.0f);
}

// Out of range or not a number: refused at the command line (exit 2), naming the option.
TEST(PanelScaleOption, IsValidated) {
    const std::string file = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/tail_creature.toml";
    for (const char* bad : {"0.2", "3.5", "nan", "big"}) {
        std::vector<const char*> argv{"posesynth", "run", file.c_str(), "--headless", "--window", "--panel-scale", bad};
        std::ostringstream out, err;
        EXPECT_EQ(app::runCli(int(argv.size()), argv.data(), out, err), 2) << bad;
        EXPECT_NE((out.str() + err.str()).find("--panel-scale"), std::string::npos) << bad << ": " << err.str();
    }
    // serve's window has the panel too: the same option, the same check.
    const std::string live = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml";
    for (const char* bad : {"0.2", "3.5", "nan"}) {
        std::vector<const char*> argv{"posesynth", "serve",         live.c_str(), "--headless",
                                      "--window",  "--panel-scale", bad};
        std::ostringstream out, err;
        EXPECT_EQ(app::runCli(int(argv.size()), argv.data(), out, err), 2) << bad;
        EXPECT_NE((out.str() + err.str()).find("--panel-scale"), std::string::npos) << bad << ": " << err.str();
        EXPECT_EQ((out.str() + err.str()).find("not expected"), std::string::npos) << "serve has no --panel-scale";
    }
}

namespace {

class CalibratingPanel : public HeadlessPanel {
protected:
    void SetUp() override {
        setUpWith(config::loadExperimentFile(std::string(POSESYNTH_SOURCE_DIR) +
                                             "/config/experiments/coembodiment_weighted.toml"),
                  1600.0f);
    }
    bool calibrated() const {
        const core::AppliedLog& log = path->applied();
        for (size_t i = 0; i < log.size(); ++i)
            if (log[i].change.name == core::kCalibrateParameter.name) return true;
        return false;
    }
};

}  // namespace

// One click on calibrate asks; only the confirm submits it; cancel goes back without a change.
TEST_F(CalibratingPanel, CalibrateSubmitsOnlyOnConfirm) {
    const auto idle = [this] { frame(-1.0f, -1.0f, false); };  // the panel redrawn after a click
    click("calibrate/A");
    idle();
    EXPECT_FALSE(calibrated());
    EXPECT_EQ(panel->submitted(), 0u);
    EXPECT_FALSE(panel->widget("calibrate/A"));
    click("calibrate/A/cancel");
    idle();
    EXPECT_FALSE(calibrated());
    EXPECT_FALSE(panel->widget("calibrate/A/confirm"));
    click("calibrate/A");
    idle();
    click("calibrate/A/confirm");
    idle();
    EXPECT_TRUE(calibrated());
    EXPECT_EQ(panel->submitted(), 1u);
    EXPECT_TRUE(panel->widget("calibrate/A"));
}

namespace {

// Not a mixer: a converter that declares two weight-grid cells and a wide-range parameter.
class GridDeclaring final : public core::ConverterType<GridDeclaring> {
public:
    static constexpr std::string_view kTypeName = "test_grid";
    static constexpr InputCount kInputCount{0, 0};
    static constexpr core::ParameterId kSpan{"span"};
    GridDeclaring() : ConverterType("grid", {}, "out") {}
    std::vector<core::ParameterInfo> parameters() const override {
        return {{"cell x", 0.0, 1.0, "x's weight", core::ValueType::Float, core::WeightCell{"x", "Top", true}},
                {"cell y", 0.0, 1.0, "y's weight", core::ValueType::Float, core::WeightCell{"y", "Top", true}},
                {std::string(kSpan.name), -1000.0, 1000.0, "a wide range"}};
    }

protected:
    core::Status doBind(const core::BindContext&, core::WriteMask& writes) override {
        writes.anchor = true;
        return core::Status::ok();
    }
    void doRun(const core::EvalContext&, std::span<const core::Pose* const>, core::Pose&) override {}
    core::Status doSetParameter(std::string_view name, double value) override {
        (name == kSpan.name ? span_ : name == "cell x" ? x_ : y_) = value;
        return core::Status::ok();
    }
    std::optional<double> doGetParameter(std::string_view name) const override {
        return name == kSpan.name ? span_ : name == "cell x" ? x_ : y_;
    }

private:
    double x_ = 0.5, y_ = 0.5, span_ = 0.0;
};

}  // namespace

// The grid comes from what parameters declare (ParameterInfo::weight), not from the converter's
// type; the sliders beside a grid are the same loop as every converter's (wide ranges drag).
TEST(PanelGrid, AnyConverterDeclaringWeightCellsGetsTheGridAndOneSliderLoop) {
    std::vector<core::PoseDecl> poses{{"out", core::humanoidLayout()}};
    std::vector<std::unique_ptr<core::Converter>> converters;
    converters.push_back(std::make_unique<GridDeclaring>());
    auto built = core::Graph::build(std::move(poses), std::move(converters));
    ASSERT_TRUE(std::holds_alternative<core::Graph>(built));
    core::Graph graph = std::move(std::get<core::Graph>(built));
    core::ParameterPath path(graph);
    app::ControlPanel panel(graph, path);
    ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    io.DisplaySize = ImVec2(1400.0f, 900.0f);
    unsigned char* pixels = nullptr;
    int w = 0, h = 0;
    io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
    uint64_t frameNumber = 0;
    auto frame = [&](float x, float y, bool down) {
        io.DeltaTime = 1.0f / 90.0f;
        io.MousePos = x < 0.0f ? ImVec2(-FLT_MAX, -FLT_MAX) : ImVec2(x, y);
        io.MouseDown[0] = down;
        ImGui::NewFrame();
        panel.draw(app::PanelStatus{}, 0.0f, 0.0f, 440.0f, 900.0f);
        ImGui::Render();
        path.applyDue(frameNumber++);
    };
    for (int i = 0; i < 3; ++i) frame(-1.0f, -1.0f, false);
    core::Converter& conv = graph.converter(0);

    EXPECT_TRUE(panel.widget("grid/solo/x"));
    const auto solo = panel.widget("grid/solo/y/Top");
    ASSERT_TRUE(solo);
    for (bool down : {false, true, false}) frame(solo->centerX(), solo->centerY(), down);
    EXPECT_EQ(conv.parameter("cell y"), std::optional<double>(1.0));
    EXPECT_EQ(conv.parameter("cell x"), std::optional<double>(0.0));

    const auto r = panel.widget("grid/span");
    ASSERT_TRUE(r);
    frame(r->centerX(), r->centerY(), false);
    frame(r->centerX(), r->centerY(), true);
    for (int i = 1; i <= 5; ++i) frame(r->centerX() + 10.0f * float(i), r->centerY(), true);
    frame(r->centerX() + 50.0f, r->centerY(), false);
    const double span = *conv.parameter(GridDeclaring::kSpan);
    EXPECT_GT(span, 0.1);
    EXPECT_LT(span, 1.0) << "a slider across [-1000, 1000] would have jumped";
    EXPECT_TRUE(panel.lastError().empty()) << panel.lastError();
    ImGui::DestroyContext();
}
