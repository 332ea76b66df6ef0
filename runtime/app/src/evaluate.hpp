#pragma once
// `posesynth evaluate`: the experiment's graph offline on its scripted motion, every frame of the
// chosen Poses to CSV. It runs the one frame loop (run.cpp) offline: no runtime, no graphics,
// frame n at n / rate exactly, the clip users as rig sources, the CSV as a sink.
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace posesynth::app {

struct EvaluateOptions {
    std::string file;
    int64_t frames = -1;
    double seconds = -1.0;
    double rate = 0.0;
    std::string csv;
    std::string poses;
    bool printOrder = false;
    std::vector<std::string> rigs;  // USER=FILE.bvh
    int rigPoints = 3;
};

int evaluate(const EvaluateOptions& o, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
