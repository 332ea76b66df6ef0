#include "loop/study_tools.hpp"

#include "loop/outputs.hpp"
#include "loop/session.hpp"
#include "loop/users.hpp"
#include "posesynth/core/clock.hpp"

#include <filesystem>
#include <iostream>

namespace posesynth::app {

namespace {

// The control panel's column at the left of the window (panelColumnWidth); the view keeps its size beside it.
constexpr uint32_t kPanelMinHeight = 640;

}  // namespace

int StudyToolsPart::prepareControl() {
    auto control =
        app::prepareControl(env_.experiment->control, env_.options.controlPort, env_.options.controlTokenFile);
    if (!control) {
        env_.err << control.message() << '\n';
        return env_.fail("error: study tools");
    }
    control_ = std::move(control.value());
    return kExitOk;
}

int StudyToolsPart::setUp(Users& users, Outputs& outputs) {
    const RunOptions& o = env_.options;
    StudyOptions so;
    if (!o.recordFile.empty() && std::filesystem::path(o.recordFile).extension() != ".csv") so.recordDir = o.recordFile;
    so.controlPort = o.controlPort;
    so.controlTokenFile = o.controlTokenFile;
    so.preparedControl = &control_;
    so.experimentText = env_.parts.input.experimentText;
    so.command = env_.parts.input.command;
    so.replayOf = env_.parts.input.replayOf;
    auto study = StudyTools::create(so, *env_.experiment, *env_.parameters, users.names(), env_.out, env_.err);
    if (!study) {
        env_.err << study.message() << '\n';
        return env_.fail("error: study tools");
    }
    study_ = std::move(study.value());
    if (study_) {
        outputs.addSink(study_.get());
        users.addObserver(study_.get());
        if (ControlServer* c = study_->control())
            env_.parts.network.clientEvent = [c](bool joined, const std::string& user) {
                c->clientChanged(joined, user);
            };
    }
    return kExitOk;
}

int StudyToolsPart::openWindow(render::Renderer& renderer) {
    const RunOptions& o = env_.options;
    if (!o.window) return kExitOk;
    const uint32_t width = o.spectatorWidth + (o.panel ? panelColumnWidth(o.panelScale) : 0);
    const uint32_t height = o.panel ? std::max(o.spectatorHeight, kPanelMinHeight) : o.spectatorHeight;
    auto w = renderer.openWindow("PoseSynth - " + env_.name, width, height);
    if (!w) {
        env_.err << "--window: " << w.message() << '\n';
        return env_.fail("error: window");
    }
    window_ = w.value();
    if (o.panel) setUpPanel(renderer);
    return kExitOk;
}

// The control panel beside the view. Without it the run goes on, showing the view alone.
void StudyToolsPart::setUpPanel(render::Renderer& renderer) {
    if (auto s = renderer.enableWindowUi(window_); !s) {
        env_.err << "warning: --window: no control panel: " << s.message() << '\n';
        return;
    }
    const RunOptions& o = env_.options;
    (void)renderer.setWindowViewArea(window_,
                                     {int32_t(panelColumnWidth(o.panelScale)), 0, o.spectatorWidth, o.spectatorHeight});
    panel_ = std::make_unique<ControlPanel>(env_.experiment->graph, *env_.parameters, env_.parts.panel.clients);
    panel_->setFontScale(o.panelScale);
}

core::Status StudyToolsPart::drawWindow(render::Renderer& renderer, const render::ViewParams& view,
                                        const FrameTime& now) {
    if (auto s = drawPanel(renderer, now); !s) return s;
    return renderer.renderWindow(window_, view);
}

// The panel's UI frame, before the window is drawn.
core::Status StudyToolsPart::drawPanel(render::Renderer& renderer, const FrameTime& now) {
    if (!panel_) return core::Status::ok();
    const int64_t t0 = core::monotonicNs();
    PanelProbe* probe = env_.parts.panel.probe;
    render::UiPointer pointer;
    const bool inject = probe && probe->pointer(now.frame, *panel_, pointer.x, pointer.y, pointer.down);
    if (auto s = renderer.beginWindowUi(window_, inject ? &pointer : nullptr); !s) return s;
    PanelStatus status;
    status.experiment = env_.name.c_str();
    status.runtime = session_.runtime().name.c_str();
    status.session = session_.stateName();
    status.frame = now.frame;
    status.experimentTime = now.experimentTime;
    status.study = studyView_;
    panel_->draw(status, 0.0f, 0.0f, float(panelColumnWidth(env_.options.panelScale)),
                 float(renderer.windowExtent(window_).height));
    env_.stats.record(Stage::Panel, core::msSince(t0));
    if (probe && probe->wantsWindow(now.frame)) windowReadback_ = bool(renderer.requestWindowReadback(window_));
    return core::Status::ok();
}

void StudyToolsPart::afterSubmit(render::Renderer& renderer, uint64_t frame) {
    if (window_.value) renderer.pollWindowEvents();
    if (!windowReadback_) return;
    windowReadback_ = false;
    auto pixels = renderer.readWindowPixels(window_);
    if (!pixels) {
        env_.err << "window readback: " << pixels.message() << '\n';
        return;
    }
    env_.parts.panel.probe->windowPixels(frame, pixels.value().width, pixels.value().height, pixels.value().rgba);
}

void StudyToolsPart::finish() {
    env_.parts.network.clientEvent = nullptr;
    if (study_) study_->finish();
}

}  // namespace posesynth::app
