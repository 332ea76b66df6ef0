#pragma once
// The experimenter's tools: the session recording and the control API (StudyTools, study.hpp),
// wired in as a sink and a rig observer; the desktop window (--window) and its control panel,
// drawn into the window beside the view each frame, and the test probe that drives the panel.
#include "loop/run_env.hpp"
#include "posesynth/app/panel.hpp"
#include "posesynth/app/panel_study.hpp"
#include "posesynth/render/renderer.hpp"
#include "study.hpp"

#include <memory>
#include <string>
#include <vector>

namespace posesynth::app {

class Outputs;
class Session;
class Users;

class StudyToolsPart {
public:
    StudyToolsPart(RunEnv& env, const Session& session) : env_(env), session_(session) {}

    // The control API's token and socket, before OpenXR and Vulkan: a token or port problem fails
    // in a second, not after the runtime is up.
    int prepareControl();
    // --record DIR and the control API, seeing every frame's Poses and rig samples.
    int setUp(Users& users, Outputs& outputs);
    // --window: the window, and the panel beside the view (--no-panel: the view alone).
    int openWindow(render::Renderer& renderer);

    bool hasWindow() const { return window_.value != 0; }
    bool windowClosed(const render::Renderer* renderer) const {
        return window_.value && renderer->windowShouldClose(window_);
    }
    // The panel's UI frame and the window with `view` (renderWindow records the panel over it).
    core::Status drawWindow(render::Renderer& renderer, const render::ViewParams& view, const FrameTime& now);
    // After the frame's submit: the window's events, and the window image the probe asked for.
    void afterSubmit(render::Renderer& renderer, uint64_t frame);
    void addFrameTime(double ms) {
        if (panel_) panel_->addFrameTime(float(ms));
    }
    StudyTools* tools() { return study_.get(); }  // null without a recording or control API
    void showStudy(const PanelStudyView* view) { studyView_ = view; }  // the panel's study section
    // Stops the control API and closes the recording.
    void finish();

private:
    core::Status drawPanel(render::Renderer& renderer, const FrameTime& now);
    void setUpPanel(render::Renderer& renderer);

    RunEnv& env_;
    const Session& session_;
    PreparedControl control_;  // the control API's socket, from prepareControl() until setUp() serves it
    std::unique_ptr<StudyTools> study_;
    render::WindowId window_;
    std::unique_ptr<ControlPanel> panel_;
    bool windowReadback_ = false;
    const PanelStudyView* studyView_ = nullptr;
};

}  // namespace posesynth::app
