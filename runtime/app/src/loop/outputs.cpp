#include "loop/outputs.hpp"

#include "posesynth/render/image_io.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <iostream>

namespace posesynth::app {

namespace {

bool isCsv(const std::string& path) {
    return std::filesystem::path(path).extension() == ".csv";
}
std::string absolute(const std::string& path) {
    return std::filesystem::absolute(path).lexically_normal().string();
}

}  // namespace

// --record FILE.csv: every Pose of every frame, as a sink of the frame's Poses.
class Outputs::CsvRecorder final : public PoseSink {
public:
    CsvRecorder(const std::string& path, const core::Graph& graph) : writer_(path, graph, allPoses(graph)) {}
    void consume(const FrameOutput& frame) override {
        if (writer_.ok()) writer_.write(frame.context);
    }
    PoseCsvWriter& writer() { return writer_; }

private:
    static std::vector<size_t> allPoses(const core::Graph& graph) {
        std::vector<size_t> all(graph.poseCount());
        for (size_t i = 0; i < all.size(); ++i) all[i] = i;
        return all;
    }
    PoseCsvWriter writer_;
};

Outputs::Outputs(RunEnv& env) : env_(env) {}
Outputs::~Outputs() = default;

// --record is a CSV file or a recording folder.
int Outputs::check() {
    const RunOptions& o = env_.options;
    core::Status s;
    if (!o.summaryFile.empty()) s = checkOutputFile(o.summaryFile, "--summary");
    if (s && !o.recordFile.empty())
        s = isCsv(o.recordFile) ? checkOutputFile(o.recordFile, "--record")
                                : checkOutputDirectory(o.recordFile, "--record");
    if (s && !o.captureDir.empty()) s = checkOutputDirectory(o.captureDir, "--capture");
    if (s) return kExitOk;
    env_.err << s.message() << '\n';
    return env_.fail("error: output file");
}

int Outputs::setUpRecorder() {
    const std::string& file = env_.options.recordFile;
    if (file.empty() || !isCsv(file)) return kExitOk;
    recorder_ = std::make_unique<CsvRecorder>(file, env_.experiment->graph);
    if (!recorder_->writer().ok()) {
        env_.err << "--record: " << recorder_->writer().error() << '\n';
        return env_.fail("error: record file");
    }
    sinks_.push_back(recorder_.get());
    return kExitOk;
}

void Outputs::emit(const FrameTime& now, int64_t oldestRigNs, double graphMs) {
    if (sinks_.empty()) return;
    FrameOutput frame;
    frame.graph = &env_.experiment->graph;
    frame.context = {now.experimentTime, now.frame};
    frame.displayTimeNs = now.displayTimeNs;
    frame.oldestRigNs = oldestRigNs;
    frame.graphMs = graphMs;
    for (PoseSink* sink : sinks_) sink->consume(frame);
}

void Outputs::saveCapture(const std::string& path, const render::RgbaImage& image) {
    if (auto s = render::writePng(path, image); !s) {
        if (captures_.failed == 0) env_.err << "--capture: " << s.message() << '\n';
        ++captures_.failed;
        return;
    }
    ++captures_.written;
}

void Outputs::reportCaptures() {
    const std::string& dir = env_.options.captureDir;
    if (!dir.empty()) env_.out << "captures: " << captures_.written << " PNG file(s) in " << absolute(dir) << '\n';
    if (captures_.failed > 0)
        failures_.add("--capture: " + std::to_string(captures_.failed) + " PNG file(s) could not be written in " + dir);
}

void Outputs::closeRecorder() {
    if (!recorder_) return;
    if (!recorder_->writer().close())
        failures_.add("--record: " + recorder_->writer().error());
    else
        env_.out << "recorded Poses: " << absolute(env_.options.recordFile) << '\n';
}

void Outputs::writeSummaryFile(const std::string& runtime, const nlohmann::json& network) {
    const RunOptions& o = env_.options;
    if (o.summaryFile.empty()) return;
    std::string json = summaryJson(env_.stats, o.file, runtime, o.captureDir);
    if (!network.empty()) {  // the session's network figures as one more member
        nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
        if (!j.is_discarded()) {
            j["network"] = network;
            json = j.dump(2) + "\n";
        }
    }
    if (auto s = writeWholeFile(o.summaryFile, json); !s)
        failures_.add("--summary: " + s.message());
    else
        env_.out << "summary: " << absolute(o.summaryFile) << '\n';
}

// Outputs that could not be written fail the run, whatever else went right.
int Outputs::reportFailures(int status) {
    if (!failures_.any()) return status;
    env_.err << "error: " << failures_.messages().size() << " output(s) not written completely:\n";
    for (const std::string& m : failures_.messages()) env_.err << "  " << m << '\n';
    return status == kExitOk ? kExitFailure : status;
}

}  // namespace posesynth::app
