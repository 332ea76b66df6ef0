#pragma once
// The control panel's study section (`posesynth study --window`): the protocol's progress (block,
// trial, condition, state, time left) and the experimenter's pause / repeat / skip buttons (and
// start / end for trials that wait for them). Drawn by drawStudySection (panel_study.cpp) from
// ControlPanel::draw when PanelStatus::study is set; the study runner keeps the view up to date.
#include <cstddef>
#include <functional>
#include <string>

namespace posesynth::app {

struct PanelStudyView {
    bool active = false;
    std::string participant;
    std::string block, condition;  // condition: the trial's, or "break" / "calibration"
    const char* state = "";        // "instruction", "running", "questionnaire", "done"
    size_t trial = 0, trials = 0;  // 1-based place in the whole plan, planned trials
    size_t trialInBlock = 0, blockTrials = 0;
    size_t done = 0;         // trials with a row in trials.csv
    double timeLeft = -1.0;  // seconds of a duration rule; negative: not timed
    bool paused = false;
    // "start", "end", "pause", "unpause", "repeat", "skip": taken at the next frame (false: one still waits).
    std::function<bool(const char* action)> command;
};

// The section's ImGui calls (inside the panel's window). Allocates nothing in steady state.
void drawStudySection(const PanelStudyView& view);

}  // namespace posesynth::app
