#pragma once
// What every part of the frame loop shares (runtime/app/src/run.cpp): the options, the output
// streams, the run's statistics, the experiment and its parameter path, the command's SessionParts.
// The parts own their own state; this is only the common ground they were handed. A part that
// fails sets the exit reason through fail() and returns its exit code.
#include "posesynth/app/cli.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/render/headset_panel.hpp"

#include <algorithm>
#include <iosfwd>
#include <memory>
#include <string>

namespace posesynth::app {

// Ctrl-C (or requestInterrupt()) was asked for since the session started.
bool interrupted();
// Milliseconds since the process started (static initialisation; close enough to exec).
double processMs();

struct RunEnv {
    const RunOptions& options;
    SessionParts& parts;
    std::ostream& out;
    std::ostream& err;
    FrameStats stats;
    std::unique_ptr<config::Experiment> experiment;
    std::unique_ptr<core::ParameterPath> parameters;
    std::string name;  // the experiment's name, else its file
    // What the participant sees in front of them this frame (the study runner writes it, the
    // presenter draws it in the eye views); not visible outside a study.
    render::HeadsetPanel headsetPanel;

    // Records why the run ends and returns `code`.
    int fail(const char* reason, int code = kExitFailure) {
        stats.exitReason = reason;
        return code;
    }
    bool capturing(uint64_t frame) const {
        return !options.captureDir.empty() && (frame % uint64_t(std::max(1, options.captureEvery)) == 0);
    }
};

// The frame being made, as the clock stamped it.
struct FrameTime {
    uint64_t frame = 0;
    double experimentTime = 0.0;
    int64_t displayTimeNs = 0;  // host monotonic ns; 0 = unknown
    core::SampleRequest request() const { return {experimentTime, frame, displayTimeNs}; }
};

}  // namespace posesynth::app
