// `posesynth evaluate` (evaluate.hpp): the offline configuration of the one frame loop.
#include "evaluate.hpp"

#include "posesynth/app/cli.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/app/pose_csv.hpp"
#include "posesynth/app/run.hpp"
#include "posesynth/app/session_parts.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

namespace posesynth::app {

namespace {

constexpr int64_t kMaxEvaluateFrames = 100000000;
constexpr int64_t kExactTimings = int64_t{1} << 22;

std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ','))
        if (!item.empty()) out.push_back(item);
    return out;
}

struct ClipRig {
    size_t rig;
    ClipUser user;
};

// The users evaluate drives with clips: --rig USER=FILE.bvh, then the file's clip users (a user of
// a kind that works offline is driven by its own source, evaluateSources). Not kExitOk: stop.
int loadClipRigs(const EvaluateOptions& o, const config::Experiment& experiment, std::vector<ClipRig>& clipRigs,
                 std::ostream& out, std::ostream& err) {
    const core::Graph& graph = experiment.graph;
    for (const std::string& spec : o.rigs) {
        const auto eq = spec.find('=');
        if (eq == std::string::npos || eq == 0 || eq + 1 == spec.size()) {
            err << "--rig: expected USER=FILE.bvh, got '" << spec << "'\n";
            return kExitUsage;
        }
        const std::string user = spec.substr(0, eq);
        const auto rig = graph.findRig(user);
        if (!rig) {
            std::string users;
            for (size_t i = 0; i < graph.rigCount(); ++i) users += (users.empty() ? "" : ", ") + graph.rigName(i);
            err << "--rig: the experiment has no user '" << user
                << "' (its ik converters read: " << (users.empty() ? std::string("none") : users) << ")\n";
            return kExitUsage;
        }
        ClipUserOptions options;
        options.points = o.rigPoints;
        options.loop = false;  // offline evaluation holds the clip's last frame
        auto clipUser = ClipUser::load(spec.substr(eq + 1), options);
        if (!clipUser) {
            err << clipUser.message() << '\n';
            return kExitFailure;
        }
        out << "user " << user << " replays " << clipUser->describe() << '\n';
        clipRigs.push_back({*rig, std::move(clipUser.value())});
    }

    // [users.NAME] source = "clip" in the file, and the headset user's headless_motion clip (what
    // the simulated runtime would replay), unless --rig replaced that user.
    for (const config::UserSpec& u : experiment.users) {
        const auto rig = graph.findRig(u.name);
        if (!rig || std::any_of(clipRigs.begin(), clipRigs.end(), [&](const ClipRig& r) { return r.rig == *rig; }))
            continue;
        auto clipUser = ClipUser::forUser(u);
        if (!clipUser) {
            if (u.source == config::UserSpec::Source::Registered && !RigSourceRegistry::worksOffline(u.kindName()))
                out << "user " << u.name << " stays at rest: source = \"" << u.kindName()
                    << "\" does not work offline (its registration does not say offline = true)\n";
            continue;
        }
        if (!*clipUser) {
            err << o.file << ": user '" << u.name << "': " << clipUser->message() << '\n';
            return kExitFailure;
        }
        out << "user " << u.name << " replays " << clipUser->value().describe() << '\n';
        clipRigs.push_back({*rig, std::move(clipUser->value())});
    }

    return kExitOk;
}

// Every frame's chosen Poses to the CSV, and the graph's time per frame: exact for runs of up to
// a few million frames, beyond that the 1 % histogram of the run summary (memory stays bounded).
class EvaluateSink final : public PoseSink {
public:
    EvaluateSink(const std::string& path, const core::Graph& graph, std::vector<size_t> poses, int64_t frames)
        : writer_(path, graph, std::move(poses)), exact_(frames <= kExactTimings) {
        if (exact_) micros_.reserve(static_cast<size_t>(frames));
    }
    void consume(const FrameOutput& frame) override {
        const double us = frame.graphMs * 1000.0;
        if (exact_)
            micros_.push_back(us);
        else
            histogram_.add(frame.graphMs);
        writer_.write(frame.context);
        sanitized_ = frame.graph->stats().sanitizedValues;
    }
    PoseCsvWriter& writer() { return writer_; }
    uint64_t sanitized() const { return sanitized_; }
    double quantileUs(double q) {
        if (!exact_) return histogram_.quantile(q) * 1000.0;
        std::sort(micros_.begin(), micros_.end());
        return micros_.empty() ? 0.0
                               : micros_[std::min(micros_.size() - 1, static_cast<size_t>(q * double(micros_.size())))];
    }

private:
    PoseCsvWriter writer_;
    bool exact_;
    std::vector<double> micros_;
    LogHistogram histogram_;
    uint64_t sanitized_ = 0;
};

// The Poses --poses names (default all); empty with a message when one is not there.
bool chosenPoses(const EvaluateOptions& o, const core::Graph& graph, std::vector<size_t>& poses, std::ostream& err) {
    if (o.poses.empty()) {
        for (size_t i = 0; i < graph.poseCount(); ++i) poses.push_back(i);
        return true;
    }
    for (const std::string& name : splitList(o.poses)) {
        const auto i = graph.findPose(name);
        if (!i) {
            err << "--poses: the experiment has no Pose '" << name << "'\n";
            return false;
        }
        poses.push_back(*i);
    }
    return true;
}

// Every user's rig source, whatever its kind: its clip (loadClipRigs), else the source of its kind
// when that works offline (RigSourceKind::offline, e.g. a plugin's; it samples the same fixed-step
// clock, so evaluate stays deterministic), else none: the user stays at rest.
void evaluateSources(std::vector<ClipRig> clipRigs, SessionParts& parts) {
    auto byRig = std::make_shared<std::map<size_t, ClipUser>>();
    for (ClipRig& r : clipRigs) byRig->emplace(r.rig, std::move(r.user));
    parts.sources.setForEveryKind([byRig](const config::UserSpec& user,
                                          RigSourceContext& context) -> core::Result<std::unique_ptr<core::RigSource>> {
        const auto rig = context.experiment->graph.findRig(user.name);
        const auto it = rig ? byRig->find(*rig) : byRig->end();
        if (it == byRig->end()) return RigSourceRegistry::createOffline(user, context);
        auto source = clipRigSource(std::move(it->second));
        byRig->erase(it);
        return source;
    });
}

}  // namespace

int evaluate(const EvaluateOptions& o, std::ostream& out, std::ostream& err) {
    auto loaded = loadExperimentFor(ExperimentCommand::Evaluate, o.file, err);
    const size_t errors = printDiagnostics(loaded.diagnostics, err);
    if (!loaded.ok()) {
        err << o.file << ": " << errors << " error(s); nothing evaluated\n";
        return kExitFailure;
    }
    SessionParts parts;
    parts.input.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    config::Experiment& experiment = *parts.input.experiment;
    const core::Graph& graph = experiment.graph;
    const double rate = o.rate > 0.0 ? o.rate : experiment.rateHz;
    // Checked in double before the conversion: --seconds 1e7 at --rate 1e4 is 1e11 frames.
    const double wanted = o.frames >= 0 ? double(o.frames) : std::round((o.seconds >= 0.0 ? o.seconds : 5.0) * rate);
    if (!(wanted <= double(kMaxEvaluateFrames))) {
        err << "evaluate: " << wanted << " frames (--seconds x rate) is more than " << kMaxEvaluateFrames
            << ", the --frames limit; evaluate a shorter time or a lower --rate\n";
        return kExitUsage;
    }
    const auto frames = static_cast<int64_t>(wanted);
    std::vector<size_t> poses;
    if (!chosenPoses(o, graph, poses, err)) return kExitUsage;
    std::vector<ClipRig> clipRigs;
    if (const int s = loadClipRigs(o, experiment, clipRigs, out, err); s != kExitOk) return s;

    std::string csvPath = o.csv;
    if (csvPath.empty()) csvPath = "out/" + std::filesystem::path(o.file).stem().string() + ".csv";
    std::error_code ec;
    if (auto parent = std::filesystem::path(csvPath).parent_path(); !parent.empty())
        std::filesystem::create_directories(parent, ec);
    EvaluateSink sink(csvPath, graph, std::move(poses), frames);
    if (!sink.writer().ok()) {
        err << sink.writer().error() << '\n';
        return kExitFailure;
    }
    if (o.printOrder) out << graph.describeOrder();
    const std::string name = experiment.name.empty() ? o.file : experiment.name;

    // The frame loop, offline: every frame at f / rate, the clips and offline sources as the users'
    // rigs, the CSV as the sink (experiment and graph belong to the loop from here on).
    evaluateSources(std::move(clipRigs), parts);
    parts.input.offline = true;
    parts.input.needsXr = false;
    parts.input.rateHz = rate;
    parts.input.command = "evaluate";
    parts.sinks.push_back(&sink);
    parts.stop = [&sink] { return !sink.writer().ok(); };
    RunOptions ro;
    ro.file = o.file;
    ro.frames = frames;
    if (const int s = runSession(ro, parts, out, err); s != kExitOk) return s;

    if (!sink.writer().close()) {
        err << sink.writer().error() << '\n';
        return kExitFailure;
    }
    out << "experiment: " << name << '\n'
        << "evaluated " << frames << " frames at " << rate << " Hz (" << double(frames) / rate
        << " s of experiment time)\n"
        << "graph evaluation: median " << sink.quantileUs(0.5) << " us, p99 " << sink.quantileUs(0.99) << " us\n";
    if (sink.sanitized() > 0)
        out << "sanitised values (NaN or non-unit rotations repaired): " << sink.sanitized() << '\n';
    out << "wrote " << std::filesystem::absolute(csvPath).string() << '\n';
    return kExitOk;
}

}  // namespace posesynth::app
