#pragma once
// Shared by the export formats (export.hpp): a recording with its experiment loaded, and one
// recorded Pose read back from poses.csv(.gz) frame by frame.
#include "posesynth/app/export.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/pose.hpp"
#include "posesynth/recording/recording.hpp"

#include <string>
#include <vector>

namespace posesynth::app {

struct LoadedRecording {
    recording::Recording rec;
    config::Experiment experiment;  // the experiment stored in the recording
};

// One Pose over the recording's whole frames (those frames.csv lists; a torn or missing last frame
// of poses.csv is left out).
struct PoseTrack {
    std::string name;
    core::LayoutPtr layout;
    std::vector<uint64_t> frames;
    std::vector<double> times;      // time_s of each frame
    std::vector<core::Pose> poses;  // joints: local rotations; anchor and pelvis offset as recorded
};

// The recorded Pose `pose` from `dir`'s poses.csv or poses.csv.gz. Errors name the file and line, or
// list the recorded Poses when there is none of that name.
core::Result<PoseTrack> readPoseTrack(const LoadedRecording& loaded, const std::string& pose);

// The mean interval between the recorded frames (seconds), or 1/rate_hz with fewer than 2 frames.
double meanFrameInterval(const LoadedRecording& loaded);

// `posesynth study` recordings: the trials of the session's trials.csv recorded in this recording,
// as BIDS event rows (onset, the row's text) for *_events.tsv (export_bids_trials.cpp).
std::vector<std::pair<double, std::string>> studyTrialEvents(const recording::Recording& rec);

core::Status writeBvh(const PoseTrack& track, double frameTime, const std::string& path);
// Writes the BIDS dataset under `options.bidsOut`; prints the files it wrote to `out`.
core::Status writeBids(const LoadedRecording& loaded, const ExportOptions& options, std::ostream& out);

}  // namespace posesynth::app
