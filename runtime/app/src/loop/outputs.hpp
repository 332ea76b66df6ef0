#pragma once
// Where the run's results go: the sinks of every frame's Poses (--record FILE.csv, the study
// tools, the network), the PNG captures, the printed and JSON summary, and the outputs that could
// not be written (which fail the run at its end). Every output is checked before the session starts.
#include "loop/run_env.hpp"
#include "posesynth/app/output_file.hpp"
#include "posesynth/app/pose_csv.hpp"

#include <memory>
#include <string>
#include <vector>

namespace posesynth::render {
struct RgbaImage;
}

namespace posesynth::app {

class Outputs {
public:
    explicit Outputs(RunEnv& env);
    ~Outputs();

    // A wrong path fails in a second, not after the participant's session.
    int check();
    // --record FILE.csv: every Pose of every frame.
    int setUpRecorder();
    void addSink(PoseSink* sink) { sinks_.push_back(sink); }

    // The frame's Poses to every sink (`graphMs`: what the changes and the evaluation took).
    void emit(const FrameTime& now, int64_t oldestRigNs, double graphMs);
    // One --capture PNG; the first failure is said, every one counted.
    void saveCapture(const std::string& path, const render::RgbaImage& image);
    // At the end: where the captures are; the recording closed; the JSON summary written, with
    // the session's network figures (`network`, may be empty) as one more member.
    void reportCaptures();
    void closeRecorder();
    void writeSummaryFile(const std::string& runtime, const nlohmann::json& network);
    // The outputs that were not written completely; turns an ok status into a failure.
    int reportFailures(int status);

private:
    class CsvRecorder;

    RunEnv& env_;
    std::unique_ptr<CsvRecorder> recorder_;
    std::vector<PoseSink*> sinks_;
    struct Captures {
        uint64_t written = 0;
        uint64_t failed = 0;
    } captures_;
    OutputFailures failures_;
};

}  // namespace posesynth::app
