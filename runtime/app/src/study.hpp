#pragma once
// The experimenter's tools in the frame loop: the session recording (--record DIR, or started from
// the control API) and the control API server. One object that is a sink of the Poses, an
// observer of the rigs and a listener of the parameter path, so run.cpp only wires it in.
#include "posesynth/app/control.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/app/session_parts.hpp"

#include <array>
#include <chrono>
#include <functional>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

namespace posesynth::app {

struct StudyOptions {
    std::string recordDir;         // a recording from the first frame; empty: none (the API may start one)
    int controlPort = -1;          // -1: the experiment's [control] port, if any; 0: any free port
    std::string controlTokenFile;  // overrides [control] token_file
    PreparedControl* preparedControl = nullptr;  // opened before the session's set-up (taken from here)
    std::string experimentText;    // empty: read the experiment's file
    std::string command = "run";
    std::string replayOf;
};

class StudyTools final : public PoseSink, public RigObserver, public ControlBackend {
public:
    // Null (and no error) when the session asks for neither a recording nor the control API.
    static core::Result<std::unique_ptr<StudyTools>> create(const StudyOptions& options, config::Experiment& experiment,
                                                            core::ParameterPath& parameters,
                                                            std::vector<std::string> users, std::ostream& out,
                                                            std::ostream& err);
    ~StudyTools() override;

    // Frame thread.
    void observeRig(const core::SampleRequest& request, size_t user, std::string_view name,
                    const core::RigSample& sample) override;
    void consume(const FrameOutput& frame) override;
    // Stops the server and closes the recording; prints where it is.
    void finish();

    // ControlBackend
    core::ParameterPath& parameters() override { return parameters_; }
    core::Graph& graph() override { return experiment_.graph; }
    FrameGate& gate() override { return gate_; }
    const std::vector<std::string>& users() const override { return users_; }
    std::string experimentName() const override { return experiment_.name; }
    uint64_t frame() const override { return frame_; }
    double time() const override { return time_; }
    void markEvent(const std::string& label, const std::string& payloadJson) override;
    core::Result<nlohmann::json> recording(const std::string& action, const std::string& dir) override;

    ControlServer* control() { return control_.get(); }
    // `posesynth study`: what the control API's study.* methods call (frame thread).
    void setStudyControl(std::function<core::Result<nlohmann::json>(const std::string&)> handler) {
        studyControl_ = std::move(handler);
    }
    core::Result<nlohmann::json> study(const std::string& action) override {
        if (!studyControl_) return core::Result<nlohmann::json>::failure("no study runs in this session (posesynth study)");
        return studyControl_(action);
    }

private:
    StudyTools(const StudyOptions& o, config::Experiment& e, core::ParameterPath& p, std::vector<std::string> users,
               std::ostream& out, std::ostream& err)
        : options_(o), experiment_(e), parameters_(p), users_(std::move(users)), out_(out), err_(err) {}
    core::Status startRecording(const std::string& dir, uint64_t firstFrame);
    core::Status stopRecording(nlohmann::json& report);
    std::string nextAutoDir();

    StudyOptions options_;
    config::Experiment& experiment_;
    core::ParameterPath& parameters_;
    std::vector<std::string> users_;
    std::ostream& out_;
    std::ostream& err_;
    std::string experimentText_;
    FrameGate gate_;
    std::unique_ptr<RecordingWriter> writer_;
    std::unique_ptr<ControlServer> control_;
    std::vector<std::array<uint8_t, core::kBindPointCount>> bindState_;  // 0 never tracked, 1 tracked, 2 lost
    std::vector<std::string> finished_;                                  // recordings closed during the session
    std::string autoBase_;
    int autoPart_ = 0;
    uint64_t frame_ = 0;
    double time_ = 0.0;
    bool anyFrame_ = false;
    bool reportedWriteError_ = false;
    std::chrono::steady_clock::time_point lastFrame_{};
    std::function<core::Result<nlohmann::json>(const std::string&)> studyControl_;
};

}  // namespace posesynth::app
