#pragma once
// `posesynth export DIR ...`: a session recording (docs/recording.md) in formats other tools read.
//   --bvh POSE OUT.bvh  one recorded Pose as a BVH clip (Blender, MotionBuilder)
//   --bids OUT          the users' tracked devices as a BIDS-Motion dataset (BEP029, BIDS 1.9)
// Both read the recording with the one reader (plain or .csv.gz) and the Pose layouts from the
// experiment stored in it.
#include <ostream>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace posesynth::app {

struct ExportOptions {
    std::string dir;               // the recording folder
    std::vector<std::string> bvh;  // --bvh POSE OUT.bvh: empty or those two
    std::string bidsOut;           // --bids OUT
    std::string task;              // BIDS task label; empty: from the experiment's name
    std::string session;           // BIDS session label; empty: no ses- level
};

// Adds the `export` subcommand to the command line (cli.cpp), filling `options`.
CLI::App* addExportCommand(CLI::App& app, ExportOptions& options);

// Exit codes as the other commands (kExitOk, kExitFailure); messages name the file or the Pose.
int exportRecording(const ExportOptions& options, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
