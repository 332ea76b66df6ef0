#include "posesynth/app/replay.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/recording.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"
#include "posesynth/core/clock.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

namespace posesynth::app {

namespace fs = std::filesystem;

namespace {

// For every recorded user, the row of rec.rigs holding its sample at each frame index (or -1).
std::vector<std::vector<int32_t>> rowsByFrame(const Recording& rec) {
    std::vector<std::vector<int32_t>> rows(rec.users.size(), std::vector<int32_t>(rec.frames.size(), -1));
    size_t fi = 0;
    for (size_t k = 0; k < rec.rigs.size(); ++k) {
        const RecordedRig& r = rec.rigs[k];
        while (fi < rec.frames.size() && rec.frames[fi].frame < r.frame) ++fi;
        if (fi == rec.frames.size()) break;
        if (rec.frames[fi].frame == r.frame) rows[r.user][fi] = int32_t(k);
    }
    return rows;
}

// A recorded user's rig, by frame number: the run is on the recorded clock (SessionInput::clock).
class ReplaySource final : public core::RigSource {
public:
    ReplaySource(std::shared_ptr<const Recording> rec, std::string user, std::vector<int32_t> rows)
        : rec_(std::move(rec)), user_(std::move(user)), rows_(std::move(rows)) {}
    std::string_view kind() const override { return "replay"; }
    std::string describe() const override {
        return "replays its recorded rig from " + rec_->dir + " (" +
               std::to_string(std::count_if(rows_.begin(), rows_.end(), [](int32_t r) { return r >= 0; })) +
               " samples)";
    }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        const auto it = std::lower_bound(rec_->frames.begin(), rec_->frames.end(), request.frame,
                                         [](const RecordedFrame& f, uint64_t n) { return f.frame < n; });
        if (it == rec_->frames.end() || it->frame != request.frame) return false;
        const int32_t row = rows_[size_t(it - rec_->frames.begin())];
        if (row < 0) return false;
        out = rec_->rigs[size_t(row)].sample;
        out.calibrate = false;  // the recorded calibrations replay from params.csv
        out.hostTimeNs = core::monotonicNs();
        out.displayTimeNs = request.displayTimeNs;
        return true;
    }

private:
    std::shared_ptr<const Recording> rec_;
    std::string user_;
    std::vector<int32_t> rows_;
};

// Submits the recorded parameter and enable changes, one batch per recorded frame. A changed
// experiment keeps its own starting values (snapshot rows are skipped) and drops changes it cannot take.
void submitChanges(core::ParameterPath& path, const Recording& rec, bool changedExperiment, std::ostream& err) {
    path.raiseScheduledLimit(rec.changes.size());  // the whole recording is scheduled up front
    size_t skipped = 0;
    size_t i = 0;
    while (i < rec.changes.size()) {
        const uint64_t frame = rec.changes[i].frame;
        std::vector<core::ParameterChange> batch;
        for (; i < rec.changes.size() && rec.changes[i].frame == frame; ++i) {
            const RecordedChange& c = rec.changes[i];
            if (c.kind == RecordedChange::Kind::Event) continue;
            if (changedExperiment && c.origin == "snapshot") continue;
            batch.push_back({c.kind == RecordedChange::Kind::Enable ? core::ParameterChange::Kind::Enable
                                                                    : core::ParameterChange::Kind::Parameter,
                             c.converter, c.name, c.value});
        }
        if (batch.empty()) continue;
        if (path.submit(batch, frame, "replay")) continue;
        for (const core::ParameterChange& c : batch)  // take what this graph can take
            if (core::Status s = path.submit({c}, frame, "replay"); !s) {
                if (++skipped <= 3)
                    err << "replay: frame " << frame << ": recorded change skipped: " << s.message() << '\n';
            }
    }
    if (skipped > 3) err << "replay: " << skipped << " recorded changes skipped in all\n";
}

// The offline replay's users: a recorded user replays its rig, one that was not recorded its clip
// (if it has one), else its own source if its kind works offline (RigSourceKind::offline); said in
// that order. The clips by rig, for the rig sources.
using ClipsByRig = std::map<size_t, ClipUser>;
int offlineUsers(const Recording& rec, config::Experiment& e, ClipsByRig& clips, std::ostream& out, std::ostream& err) {
    core::Graph& graph = e.graph;
    for (size_t u = 0; u < rec.users.size(); ++u) {
        if (!graph.findRig(rec.users[u]))
            out << "recorded user " << rec.users[u] << " is not read by this experiment\n";
        else
            out << "user " << rec.users[u] << " replays its recorded rig\n";
    }
    for (const config::UserSpec& u : e.users) {
        const auto rig = graph.findRig(u.name);
        if (!rig || std::find(rec.users.begin(), rec.users.end(), u.name) != rec.users.end()) continue;
        auto clip = ClipUser::forUser(u);
        if (!clip) {
            if (RigSourceRegistry::worksOffline(u.kindName()))
                out << "user " << u.name << " (not recorded) is driven by its source \"" << u.kindName() << "\"\n";
            else
                out << "user " << u.name << " is not in the recording and has no clip"
                    << (u.source == config::UserSpec::Source::Registered
                            ? " (source = \"" + std::string(u.kindName()) + "\" does not work offline)"
                            : std::string())
                    << ": it stays at rest\n";
            continue;
        }
        if (!*clip) {
            err << e.file << ": user '" << u.name << "': " << clip->message() << '\n';
            return kExitFailure;
        }
        out << "user " << u.name << " (not recorded) replays " << clip->value().describe() << '\n';
        clips.emplace(*rig, std::move(clip->value()));
    }
    return kExitOk;
}

// Offline, every user's rig source, whatever its kind: the recorded rig, else its clip, else the
// source of its kind if that works offline (on the recorded clock), else none.
void offlineSources(const std::shared_ptr<const Recording>& rec, ClipsByRig clipsByRig, SessionParts& parts) {
    auto rows = std::make_shared<std::vector<std::vector<int32_t>>>(rowsByFrame(*rec));
    auto clips = std::make_shared<ClipsByRig>(std::move(clipsByRig));
    parts.sources.setForEveryKind(
        [rec, rows, clips](const config::UserSpec& user,
                           RigSourceContext& context) -> core::Result<std::unique_ptr<core::RigSource>> {
            const auto it = std::find(rec->users.begin(), rec->users.end(), user.name);
            if (it != rec->users.end())
                return std::unique_ptr<core::RigSource>(
                    std::make_unique<ReplaySource>(rec, user.name, (*rows)[size_t(it - rec->users.begin())]));
            const auto rig = context.experiment->graph.findRig(user.name);
            const auto clip = rig ? clips->find(*rig) : clips->end();
            if (clip == clips->end()) return RigSourceRegistry::createOffline(user, context);
            auto source = clipRigSource(std::move(clip->second));
            clips->erase(clip);
            return source;
        });
}

// The offline replay's outputs, one sink: every frame's Poses to the CSV, and with --record the
// recorded rigs and trial events of the frame into the new recording (the parameter changes reach
// it from the parameter path); progress in tenths for long replays.
class OfflineOutputs final : public PoseSink {
public:
    OfflineOutputs(const Recording& rec, std::ostream& out) : rec_(rec), out_(out) {}
    int open(const ReplayOptions& o, config::Experiment& e, const std::string& text, std::ostream& err);
    void consume(const FrameOutput& frame) override;
    bool failed() const { return !csv_->ok(); }
    int close(const ReplayOptions& o, std::ostream& out, std::ostream& err);
    RecordingWriter* writer() { return writer_.get(); }

private:
    const Recording& rec_;
    std::ostream& out_;
    std::unique_ptr<PoseCsvWriter> csv_;
    std::unique_ptr<RecordingWriter> writer_;
    size_t frame_ = 0, rig_ = 0, change_ = 0, nextTenth_ = 1;
};

int OfflineOutputs::open(const ReplayOptions& o, config::Experiment& e, const std::string& text, std::ostream& err) {
    core::Graph& graph = e.graph;
    std::error_code ec;
    if (auto parent = fs::path(o.csv).parent_path(); !parent.empty()) fs::create_directories(parent, ec);
    std::vector<size_t> poses(graph.poseCount());
    for (size_t i = 0; i < poses.size(); ++i) poses[i] = i;
    csv_ = std::make_unique<PoseCsvWriter>(o.csv, graph, poses);
    if (!csv_->ok()) {
        err << csv_->error() << '\n';
        return kExitFailure;
    }
    if (o.record.empty()) return kExitOk;
    RecordingSetup setup;
    setup.experiment = &e;
    setup.experimentText = text;
    setup.users = rec_.users;
    setup.command = "replay";
    setup.replayOf = fs::absolute(rec_.dir, ec).lexically_normal().string();
    auto w = RecordingWriter::open(o.record, setup);
    if (!w) {
        err << "--record: " << w.message() << '\n';
        return kExitFailure;
    }
    writer_ = std::move(w.value());
    return kExitOk;
}

// One recorded frame, just evaluated at its recorded number and time.
void OfflineOutputs::consume(const FrameOutput& frame) {
    const size_t total = rec_.frames.size();
    if (frame_ >= total) return;
    const RecordedFrame& f = rec_.frames[frame_];
    while (rig_ < rec_.rigs.size() && rec_.rigs[rig_].frame < f.frame) ++rig_;
    for (; rig_ < rec_.rigs.size() && rec_.rigs[rig_].frame == f.frame; ++rig_)
        if (writer_) writer_->rig(f.frame, rec_.rigs[rig_].user, rec_.rigs[rig_].sample);
    csv_->write(frame.context);
    if (writer_) {
        for (; change_ < rec_.changes.size() && rec_.changes[change_].frame <= f.frame; ++change_)
            if (rec_.changes[change_].kind == RecordedChange::Kind::Event)
                writer_->event(f.frame, rec_.changes[change_].origin, rec_.changes[change_].name,
                               rec_.changes[change_].payload);
        writer_->endFrame(frame.context, f.displayTimeNs);
    }
    ++frame_;
    if (total >= 1000 && frame_ * 10 >= nextTenth_ * total) {  // long exports show progress
        out_ << "replay: " << nextTenth_ * 10 << "% (" << frame_ << " of " << total << " frames)" << std::endl;
        ++nextTenth_;
    }
}

int OfflineOutputs::close(const ReplayOptions& o, std::ostream& out, std::ostream& err) {
    if (!csv_->close()) {
        err << csv_->error() << '\n';
        return kExitFailure;
    }
    std::error_code ec;
    if (writer_) {
        if (core::Status s = writer_->close(); !s) {
            err << "--record: " << s.message() << '\n';
            return kExitFailure;
        }
        out << "recorded replay: " << fs::absolute(o.record, ec).lexically_normal().string() << '\n';
    }
    return kExitOk;
}

// Offline (--csv): the one frame loop with no runtime, at the recorded clock, as fast as it goes.
int offline(const ReplayOptions& o, const std::shared_ptr<const Recording>& rec, std::unique_ptr<config::Experiment> e,
            const std::string& text, bool changed, std::ostream& out, std::ostream& err) {
    ClipsByRig clips;
    if (const int s = offlineUsers(*rec, *e, clips, out, err); s != kExitOk) return s;
    OfflineOutputs outputs(*rec, out);
    if (const int s = outputs.open(o, *e, text, err); s != kExitOk) return s;
    SessionParts parts;
    offlineSources(rec, std::move(clips), parts);
    parts.input.experiment = std::move(e);
    parts.input.offline = true;
    parts.input.needsXr = false;
    parts.input.command = "replay";
    for (const RecordedFrame& f : rec->frames) parts.input.clock.push_back({f.frame, f.timeSeconds});
    parts.onGraph = [&](core::Graph&, core::ParameterPath& path) {
        submitChanges(path, *rec, changed, err);
        if (RecordingWriter* writer = outputs.writer())
            path.addListener([writer](const core::AppliedChange& c) { writer->change(c); });
    };
    parts.sinks.push_back(&outputs);
    parts.stop = [&outputs] { return outputs.failed(); };
    RunOptions ro;
    ro.file = o.experiment.empty() ? rec->experimentFile : o.experiment;
    if (const int s = runSession(ro, parts, out, err); s != kExitOk) return s;
    if (const int s = outputs.close(o, out, err); s != kExitOk) return s;
    std::error_code ec;
    const size_t total = rec->frames.size();
    out << "replayed " << total << " frames ("
        << (total ? rec->frames.back().timeSeconds - rec->frames.front().timeSeconds : 0.0)
        << " s of experiment time)\n"
        << "wrote " << fs::absolute(o.csv, ec).lexically_normal().string() << '\n';
    return kExitOk;
}

}  // namespace

int replayRecording(const ReplayOptions& o, std::ostream& out, std::ostream& err) {
    auto read = readRecording(o.dir);
    if (!read) {
        err << "replay: " << read.message() << '\n';
        return kExitFailure;
    }
    auto rec = std::make_shared<Recording>(std::move(read.value()));
    for (const std::string& d : rec->damage) err << "warning: " << d << '\n';
    if (!rec->damage.empty())
        err << "warning: replaying the " << rec->frames.size() << " whole frame(s) before the damage\n";
    else if (!rec->complete)
        err << "warning: " << o.dir << ": the recording was not closed (the session ended abruptly); replaying its "
            << rec->frames.size() << " frame(s)\n";
    if (rec->frames.empty()) {
        err << "replay: " << o.dir << ": no whole frame to replay\n";
        return kExitFailure;
    }

    const bool changed = !o.experiment.empty();
    std::string text = rec->experimentText;
    config::LoadResult loaded;
    if (changed) {
        loaded = loadExperimentFor(ExperimentCommand::Replay, o.experiment, err);
        std::ifstream in(o.experiment, std::ios::binary);
        std::stringstream s;
        s << in.rdbuf();
        text = s.str();
    } else {
        // Relative paths in the stored text resolve against where the file was.
        loaded = loadExperimentTextFor(ExperimentCommand::Replay, rec->experimentText, rec->experimentFile, err);
    }
    const size_t errors = printDiagnostics(loaded.diagnostics, err);
    if (!loaded.ok()) {
        err << (changed ? o.experiment : rec->experimentFile + " (as stored in the recording)") << ": " << errors
            << " error(s); nothing replayed\n";
        return kExitFailure;
    }
    out << "replay: " << fs::path(o.dir).lexically_normal().string() << ", " << rec->frames.size() << " frames, users "
        <<
        [&] {
            std::string s;
            for (const std::string& u : rec->users) s += (s.empty() ? "" : ", ") + u;
            return s.empty() ? std::string("none") : s;
        }()
        << (changed ? ", experiment " + o.experiment : std::string()) << '\n';

    if (!o.csv.empty())
        return offline(o, rec, std::make_unique<config::Experiment>(std::move(*loaded.experiment)), text, changed, out,
                       err);

    // The whole application, headless: the recorded users stand in for their live sources.
    RunOptions ro;
    ro.file = changed ? o.experiment : rec->experimentFile;
    ro.headless = true;
    ro.runtime = "sim";  // whatever the experiment's [xr] runtime: the runtime runCli's start-up named
    ro.window = o.window;
    ro.captureDir = o.captureDir;
    ro.recordFile = o.record;
    ro.summaryFile = o.summary;
    SessionParts parts;
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    parts.input.experimentText = text;
    parts.input.command = "replay";
    std::error_code ec;
    parts.input.replayOf = fs::absolute(o.dir, ec).lexically_normal().string();
    for (const RecordedFrame& f : rec->frames) parts.input.clock.push_back({f.frame, f.timeSeconds});
    auto rows = std::make_shared<std::vector<std::vector<int32_t>>>(rowsByFrame(*rec));
    const RigSourceRegistry builtin = RigSourceRegistry::builtin();
    parts.sources.setForEveryKind(
        [rec, rows, builtin](const config::UserSpec& user,
                             RigSourceContext& context) -> core::Result<std::unique_ptr<core::RigSource>> {
            const auto it = std::find(rec->users.begin(), rec->users.end(), user.name);
            if (it == rec->users.end()) return builtin.create(user, context);
            return std::unique_ptr<core::RigSource>(
                std::make_unique<ReplaySource>(rec, user.name, (*rows)[size_t(it - rec->users.begin())]));
        });
    parts.onGraph = [rec, changed, &err](core::Graph&, core::ParameterPath& path) {
        submitChanges(path, *rec, changed, err);
    };
    return runSession(ro, parts, out, err);
}

}  // namespace posesynth::app
