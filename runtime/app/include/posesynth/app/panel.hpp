#pragma once
// The experimenter's control panel in the desktop window (`posesynth run --window`): Dear ImGui
// widgets generated from what the graph's converters declare (Converter::parameters(), enabled()),
// not written per converter type. Every change goes through core::ParameterPath::submit with
// origin "panel", so it applies at the next frame boundary and reaches the same listeners
// (recorder, network) as any other change.
//
// Sections: the runtime and session state with a frame-time graph; per user the state of every
// bind seen (tracked / valid / lost) and a calibrate button (for the converters that declare
// core::kCalibrateParameter; submitted only after a second click on its confirm button); per converter whose parameters
// are cells of a weight grid (ParameterInfo::weight: a mixer) a grid of weight sliders (rows: joint groups, columns:
// inputs) with solo buttons per input and per group and the shares each input gets; per converter an enable box and a
// slider for every other parameter (one slider loop for all); the connected clients of a multi-user session. Every
// slider is a drag that moves from the current value (a click without movement changes nothing: 0.01 per pixel for
// ranges wider than 10, the whole range in 100 pixels otherwise; ImGui's Alt slows a drag, Shift speeds it up), with
// its value as text to its right, never under the grab. The grid's group column is as wide as its widest label;
// per-group solo buttons carry a unique abbreviation of the input's name (soloAbbreviation; the tooltip has the full
// name).
//
// draw() issues ImGui calls only (no Vulkan): the renderer opens the UI frame and records it.

#include "posesynth/app/panel_study.hpp"
#include "posesynth/core/graph.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/core/rig.hpp"

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::app {

// One connected client of a multi-user session, as the network reports it.
struct PanelClientRow {
    std::string name;
    double roundTripMs = 0.0;
    double lossPercent = 0.0;
};
// Fills the rows (the vector is reused from frame to frame). Unset: the session is single-user
// and the panel has no clients section.
using PanelClientsFn = std::function<void(std::vector<PanelClientRow>&)>;

// What the panel shows about the run besides the graph; filled by the frame loop every frame.
struct PanelStatus {
    const char* experiment = "";
    const char* runtime = "";  // OpenXR runtime name; "" without OpenXR
    const char* session = "";  // session state ("focused", ...), or "tick clock" without OpenXR
    uint64_t frame = 0;
    double experimentTime = 0.0;
    const PanelStudyView* study = nullptr;  // `posesynth study`: its section (panel_study.hpp)
};

// A widget's screen rectangle in the last drawn frame (window pixels).
struct PanelRect {
    float x0 = 0.0f, y0 = 0.0f, x1 = 0.0f, y1 = 0.0f;
    float centerX() const { return 0.5f * (x0 + x1); }
    float centerY() const { return 0.5f * (y0 + y1); }
};

// One item the panel drew in the last frame (every widget, label, value text, header, table cell
// and axis label): what it is, where, and the clip rectangle it was drawn into (its table cell, or
// the panel's inner area). For layout checks: an item is unclipped when its rect lies inside its
// clip rect; `what` points to text the panel keeps (a widget id, a label, a bind name).
struct PanelItem {
    const char* what = "";
    PanelRect rect, clip;
    bool visible = false;  // inside the panel's visible (scrolled) area
};

// The share each input of a mixer gets in one joint group, as PoseMixer combines them: w_i / sum
// over the inputs that have the group; when all of those weights are 0 they count equally. An
// input without the group gets 0. All three spans have one entry per input.
void mixerShares(std::span<const double> weights, std::span<const uint8_t> hasGroup, std::span<double> shares);

// The label of input `i`'s per-group solo buttons: its name's first 4 characters, longer while
// another input's name starts the same ("user", "tail" for user/tailMotion; "userA", "userB").
std::string soloAbbreviation(std::span<const std::string> inputs, size_t i);

// The width of the panel's column at the left of the window: 440 px at font scale 1, growing with
// the scale (`--panel-scale`) so that the same layout fits.
uint32_t panelColumnWidth(float fontScale);

class ControlPanel {
public:
    ControlPanel(core::Graph& graph, core::ParameterPath& parameters, PanelClientsFn clients = {});
    ControlPanel(const ControlPanel&) = delete;
    ControlPanel& operator=(const ControlPanel&) = delete;

    void addFrameTime(float ms);
    // ImGui's global font scale (`--panel-scale`), set by draw() for the UI frames after it.
    void setFontScale(float scale) { fontScale_ = scale; }
    // The ImGui calls of one UI frame: the panel fills (x, y, width, height) of the window.
    // Allocates nothing in steady state (labels are made once); submitting a change does.
    void draw(const PanelStatus& status, float x, float y, float width, float height);

    // Where a widget was in the last drawn frame, if it was visible. Ids: "<converter>/<parameter>"
    // for sliders, "<converter>/<parameter>:value" for the value text beside a slider,
    // "<converter>/enabled", "<mixer>/solo/<input>" (every group), "<mixer>/solo/<input>/<group>",
    // "<mixer>/group/<group>" (a grid row's label), "calibrate/<user>", and after it was clicked
    // "calibrate/<user>/confirm" (submits) and "calibrate/<user>/cancel".
    std::optional<PanelRect> widget(std::string_view id) const;
    // Every item of the last drawn frame, in drawing order (at most kMaxItems; the rest are counted
    // in itemsLeftOut()). Recorded every frame into storage reserved once.
    static constexpr size_t kMaxItems = 1024;
    std::span<const PanelItem> items() const { return items_; }
    size_t itemsLeftOut() const { return itemsLeftOut_; }
    // The frame-time graph's scale: its top line (ms), a step of 10, 20, 50, 100, ... above the
    // slowest frame shown (at least 20).
    static float frameTimeScale(float worstMs);
    // Batches submitted so far, and the last submit error (empty if none).
    uint64_t submitted() const { return submitted_; }
    const std::string& lastError() const { return lastError_; }

private:
    struct Widget {
        std::string id;
        PanelRect rect;
        bool visible = false;
    };
    struct Slider {
        std::string name;   // parameter name
        std::string label;  // "##<name>" (ImGui id; the name is drawn beside it)
        double minValue = 0.0, maxValue = 0.0;
        std::string description;
        size_t widget = 0;
        size_t valueWidget = 0;  // the value's text, right of the drag
    };
    // The parameters a converter declares as cells of a weight grid (a mixer's weights).
    struct WeightGrid {
        std::vector<std::string> inputs;                // columns
        std::vector<std::string> groups;                // rows
        std::vector<std::vector<int32_t>> cell;         // [group][input] -> index into sliders, or -1
        std::vector<std::vector<uint8_t>> contributes;  // [group][input]: the input has the group (WeightCell)
        std::vector<size_t> soloInput;                  // widget per input
        std::vector<std::vector<size_t>> soloGroup;     // widget per [group][input]
        std::vector<std::string> soloLabels;            // per input: "solo <input>##<c>"
        std::vector<std::string> inputLabels;           // per input: "<abbreviation>##in<i>" (per-group solo)
        std::vector<size_t> groupWidget;                // widget per group label
    };
    struct Entry {
        size_t converter = 0;
        std::string header;  // "<name> (<type>)"
        size_t enabledWidget = 0;
        std::vector<Slider> sliders;
        std::optional<WeightGrid> grid;
        std::vector<size_t> others;  // sliders not in the grid
    };
    struct User {
        size_t rig = 0;
        std::string name;
        std::string header;
        std::vector<size_t> calibrating;  // converters with a core::kCalibrateParameter reading this rig
        size_t calibrateWidget = 0, confirmWidget = 0, cancelWidget = 0;
        bool confirming = false;                            // calibrate was clicked: confirm or cancel shown instead
        std::array<uint8_t, core::kBindPointCount> seen{};  // the bind was usable at least once
    };

    Entry makeEntry(size_t converter);
    size_t addWidget(std::string id);
    void place(size_t widget);    // the last ImGui item's rectangle (and an item named by the widget's id)
    void note(const char* what);  // the last ImGui item, recorded in items_
    void noteRect(const char* what, PanelRect rect);  // something drawn without an item (axis labels)
    void drawFrameTimes(float worst);                 // the frame-time graph with its ms axis
    void submit(std::vector<core::ParameterChange> batch);
    void drawStatus(const PanelStatus& status);
    void drawUsers();
    // The converter's header and enable box; false (nothing pushed) while it is collapsed.
    bool beginEntry(Entry& entry);
    // One parameter's slider (a drag for wide ranges) with `format` for its value; submits a change.
    bool drawSlider(const core::Converter& conv, Slider& slider, const char* format);
    void drawList(Entry& entry);  // the sliders not in a grid, each beside its name
    // Solo `input` in `group` (every group if none): it 1, the other inputs 0.
    void soloButton(const core::Converter& conv, const Entry& entry, size_t input, std::optional<size_t> group);
    void drawGrid(Entry& entry);
    void drawConverter(Entry& entry);
    void drawCalibrate(User& user);  // the calibrate button, then confirm / cancel
    void drawClients();

    core::Graph& graph_;
    core::ParameterPath& parameters_;
    PanelClientsFn clients_;
    std::vector<PanelClientRow> clientRows_;
    std::vector<Entry> entries_;
    std::vector<User> users_;
    std::vector<Widget> widgets_;
    std::vector<PanelItem> items_;
    size_t itemsLeftOut_ = 0;
    std::array<float, 240> frameTimes_{};
    size_t frameHead_ = 0;
    size_t frameCount_ = 0;
    uint64_t submitted_ = 0;
    float fontScale_ = 1.0f;
    std::string lastError_;
    std::array<char, 128> text_{};                // scratch for formatted labels
    std::array<char, 64> value_{};                // scratch: a slider's value text
    std::array<std::array<char, 16>, 3> axis_{};  // the frame-time axis labels (0, half, top)
    std::vector<double> weights_, shares_;        // scratch, one per input of the widest mixer
};

// Tests: drives the panel with a pointer instead of the mouse and reads the window back.
class PanelProbe {
public:
    virtual ~PanelProbe() = default;
    // Before the UI frame of `frame`: the pointer to use (window pixels; down = primary button).
    // False: the window's own mouse.
    virtual bool pointer(uint64_t frame, const ControlPanel& panel, float& x, float& y, bool& down) = 0;
    // True: copy this frame's window image (3D view and panel) and hand it to windowPixels.
    virtual bool wantsWindow(uint64_t /*frame*/) { return false; }
    virtual void windowPixels(uint64_t /*frame*/, uint32_t /*width*/, uint32_t /*height*/,
                              const std::vector<uint8_t>& /*rgba*/) {}
};

}  // namespace posesynth::app
