#pragma once
// `posesynth replay DIR [EXPERIMENT]`: a session recording (docs/recording.md) drives the graph
// again. Every recorded user's rig comes from the recording by frame, and the recorded parameter
// changes are submitted through the parameter path at their frames (origin "replay"). Either way
// the graph is evaluated at the recorded clock (frame numbers and times of frames.csv), which
// reproduces the recorded Poses bit for bit through the same graph: with --csv offline; without it
// the whole application runs headless (simulated runtime, renderer), the recorded users standing
// in for their live sources.
#include <cstdint>
#include <iosfwd>
#include <string>

namespace posesynth::app {

struct ReplayOptions {
    std::string dir;
    std::string experiment;  // empty: the experiment stored in the recording
    std::string csv;         // offline evaluation: every Pose of every frame to this CSV
    std::string record;      // a new recording of the replay (a folder, or FILE.csv)
    std::string summary;     // run mode: the run summary
    bool window = false;     // run mode: a desktop window with the spectator view
    std::string captureDir;  // run mode: PNG captures
};

int replayRecording(const ReplayOptions& options, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
