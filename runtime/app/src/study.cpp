#include "study.hpp"

#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

std::string absoluteText(const std::string& path) {
    std::error_code ec;
    return fs::absolute(path, ec).lexically_normal().string();
}

}  // namespace

core::Result<std::unique_ptr<StudyTools>> StudyTools::create(const StudyOptions& options,
                                                             config::Experiment& experiment,
                                                             core::ParameterPath& parameters,
                                                             std::vector<std::string> users, std::ostream& out,
                                                             std::ostream& err) {
    const int port =
        options.controlPort >= 0 ? options.controlPort : (experiment.control.port > 0 ? experiment.control.port : -1);
    if (options.recordDir.empty() && port < 0) return std::unique_ptr<StudyTools>{};
    std::unique_ptr<StudyTools> t(new StudyTools(options, experiment, parameters, std::move(users), out, err));
    t->experimentText_ = options.experimentText.empty() ? readText(experiment.file) : options.experimentText;
    t->bindState_.assign(t->users_.size(), {});
    parameters.addListener([p = t.get()](const core::AppliedChange& c) {
        if (p->writer_) p->writer_->change(c);
    });
    if (!options.recordDir.empty()) {
        t->autoBase_ = options.recordDir;
        t->autoPart_ = 1;
        if (core::Status s = t->startRecording(options.recordDir, 0); !s)
            return core::Status::error("--record: " + s.message());
    }
    if (port >= 0) {
        PreparedControl prepared;
        if (options.preparedControl && options.preparedControl->active()) {
            prepared = std::move(*options.preparedControl);
        } else {
            auto p = prepareControl(experiment.control, options.controlPort, options.controlTokenFile);
            if (!p) return core::Status::error(p.message());
            prepared = std::move(p.value());
        }
        const std::string tokenFile = prepared.tokenFile();
        auto server = ControlServer::start(std::move(prepared), *t);
        if (!server) return core::Status::error(server.message());
        t->control_ = std::move(server.value());
        out << "control: JSON-RPC on 127.0.0.1:" << t->control_->port() << " (token from " << tokenFile << ")"
            << std::endl;
    }
    return t;
}

StudyTools::~StudyTools() {
    finish();
}

core::Status StudyTools::startRecording(const std::string& dir, uint64_t firstFrame) {
    RecordingSetup setup;
    setup.experiment = &experiment_;
    setup.experimentText = experimentText_;
    setup.users = users_;
    setup.command = options_.command;
    setup.replayOf = options_.replayOf;
    auto w = RecordingWriter::open(dir, setup);
    if (!w) return core::Status::error(w.message());
    writer_ = std::move(w.value());
    // What every parameter and enable flag is now: a recording started mid-session replays from
    // the state it began in.
    const core::Graph& graph = experiment_.graph;
    for (size_t i = 0; i < graph.converterCount(); ++i) {
        const core::Converter& c = graph.converter(i);
        writer_->snapshot(firstFrame, {core::ParameterChange::Kind::Enable, c.name(), {}, c.enabled() ? 1.0 : 0.0});
        for (const core::ParameterInfo& p : c.parameters())
            if (auto v = c.parameterAsSet(p))
                writer_->snapshot(firstFrame, {core::ParameterChange::Kind::Parameter, c.name(), p.name, *v});
    }
    reportedWriteError_ = false;
    out_ << "recording: " << absoluteText(dir) << std::endl;
    return core::Status::ok();
}

core::Status StudyTools::stopRecording(nlohmann::json& report) {
    if (!writer_) return core::Status::error("no recording runs");
    const core::Status s = writer_->close();
    report["stopped"] = absoluteText(writer_->dir());
    report["frames"] = writer_->frames();
    finished_.push_back(writer_->dir());
    writer_.reset();
    if (!s) return core::Status::error("recording: " + s.message());
    return core::Status::ok();
}

std::string StudyTools::nextAutoDir() {
    if (autoBase_.empty()) {
        const std::time_t now = std::time(nullptr);
        std::tm tm{};
        gmtime_r(&now, &tm);
        char stamp[32];
        std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
        autoBase_ = (fs::path("recordings") / (fs::path(experiment_.file).stem().string() + "-" + stamp)).string();
    }
    std::error_code ec;
    while (true) {
        ++autoPart_;
        const std::string dir = autoPart_ == 1 ? autoBase_ : autoBase_ + "-part" + std::to_string(autoPart_);
        if (!fs::exists(fs::path(dir) / "meta.json", ec)) return dir;
    }
}

void StudyTools::observeRig(const core::SampleRequest& request, size_t user, std::string_view,
                            const core::RigSample& sample) {
    if (writer_) writer_->rig(request.frame, user, sample);
    if (user >= bindState_.size()) return;
    auto& state = bindState_[user];
    for (size_t b = 1; b < core::kBindPointCount; ++b) {
        const bool tracked = sample.rig.points[b].tracked;
        if (tracked && state[b] != 1) {
            if (state[b] == 2 && control_) control_->bindChanged(request.frame, user, b, false);
            state[b] = 1;
        } else if (!tracked && state[b] == 1) {
            if (control_) control_->bindChanged(request.frame, user, b, true);
            state[b] = 2;
        }
    }
}

void StudyTools::consume(const FrameOutput& frame) {
    frame_ = frame.context.frame;
    time_ = frame.context.timeSeconds;
    if (writer_) {
        writer_->endFrame(frame.context, frame.displayTimeNs);
        if (writer_->failed() && !reportedWriteError_) {
            err_ << "recording: " << writer_->error() << " (the session goes on; the recording stops growing)"
                 << std::endl;
            reportedWriteError_ = true;
        }
    }
    const auto now = std::chrono::steady_clock::now();
    if (control_ && anyFrame_)
        control_->frameDone(frame_, std::chrono::duration<double, std::milli>(now - lastFrame_).count());
    lastFrame_ = now;
    anyFrame_ = true;
    gate_.poll();  // API jobs see the frame just evaluated; a recording they start begins with the next
}

void StudyTools::markEvent(const std::string& label, const std::string& payloadJson) {
    if (writer_) writer_->event(frame_, "api", label, payloadJson);
}

core::Result<nlohmann::json> StudyTools::recording(const std::string& action, const std::string& dir) {
    nlohmann::json report = nlohmann::json::object();
    const uint64_t next = anyFrame_ ? frame_ + 1 : 0;
    if (action == "status") {
        report["recording"] = writer_ != nullptr;
        if (writer_) {
            report["dir"] = absoluteText(writer_->dir());
            report["frames"] = writer_->frames();
        }
        return report;
    }
    if (action == "stop") {
        if (core::Status s = stopRecording(report); !s) return s;
        return report;
    }
    if (action == "start" && writer_)
        return core::Status::error("a recording runs already (" + absoluteText(writer_->dir()) +
                                   "); stop or rotate it first");
    if (action == "rotate") {
        if (!writer_) return core::Status::error("no recording runs (start one first)");
        if (core::Status s = stopRecording(report); !s) return s;
    } else if (action != "start") {
        return core::Status::error("unknown recording action '" + action + "'");
    }
    const std::string target = dir.empty() ? nextAutoDir() : dir;
    if (core::Status s = startRecording(target, next); !s) return s;
    report["started"] = absoluteText(target);
    report["first_frame"] = next;
    return report;
}

void StudyTools::finish() {
    control_.reset();  // joins the server thread: nothing reads the graph after this
    if (writer_) {
        nlohmann::json report;
        const uint64_t frames = writer_->frames();
        const std::string dir = writer_->dir();
        if (core::Status s = stopRecording(report); !s)
            err_ << s.message() << '\n';
        else
            out_ << "recorded session: " << absoluteText(dir) << " (" << frames << " frames)\n";
    }
}

}  // namespace posesynth::app
