#include "loop/users.hpp"

#include "posesynth/app/user_placement.hpp"
#include "posesynth/ik/ik_mapper.hpp"

#include "posesynth/core/clock.hpp"

#include <iostream>

namespace posesynth::app {

int Users::setUp() {
    context_.experiment = env_.experiment.get();
    for (const config::UserSpec& u : env_.experiment->users)
        if (const int s = addUser(u); s != kExitOk) return s;
    core::Graph& graph = env_.experiment->graph;
    for (size_t c = 0; c < graph.converterCount(); ++c) {
        core::Converter& conv = graph.converter(c);
        if (!conv.parameter(core::kCalibrateParameter)) continue;
        for (size_t f = 0; f < feeds_.size(); ++f)
            if (conv.rigName() == feeds_[f].name) calibrating_.push_back({f, &conv});
    }
    return kExitOk;
}

int Users::addUser(const config::UserSpec& u) {
    const config::Experiment& experiment = *env_.experiment;
    const SessionParts& parts = env_.parts;
    const auto rig = experiment.graph.findRig(u.name);
    const bool local = u.source == config::UserSpec::Source::Headset;
    if (!rig && !(local && parts.network.localRig)) return kExitOk;
    if (!parts.sources.has(u.kindName())) {
        if (u.source == config::UserSpec::Source::None) return kExitOk;
        env_.err << experiment.file << ": user '" << u.name << "': source = \"" << u.kindName()
                 << "\" is not available in this command"
                 << (u.source == config::UserSpec::Source::Remote ? " (remote users join a 'posesynth serve' session)"
                                                                  : "")
                 << '\n';
        return env_.fail("error: user source");
    }
    auto source = parts.sources.create(u, context_);
    if (!source) {
        env_.err << experiment.file << ": user '" << u.name << "': " << source.message() << '\n';
        return env_.fail("error: user source");
    }
    if (!source.value()) return kExitOk;
    Feed feed;
    feed.rig = rig;
    feed.name = u.name;
    feed.local = local;
    feed.source = placedSource(u, std::move(source.value()));  // a placed headset user's floor space
    env_.out << "user " << u.name << ' ' << feed.source->describe() << '\n';
    feeds_.push_back(std::move(feed));
    return kExitOk;
}

std::vector<std::string> Users::names() const {
    std::vector<std::string> out;
    for (const Feed& f : feeds_) out.push_back(f.name);
    return out;
}

void Users::sample(const FrameTime& now, xr::Context* xr, const xr::FrameTiming& timing) {
    core::Graph& graph = env_.experiment->graph;
    const SessionParts& parts = env_.parts;
    context_.xr = xr;
    context_.timing = &timing;
    const core::SampleRequest req = now.request();
    oldestRigNs_ = 0;
    for (size_t f = 0; f < feeds_.size(); ++f) {
        Feed& feed = feeds_[f];
        if (!feed.source->sample(req, feed.sample)) continue;
        for (RigObserver* o : observers_) o->observeRig(req, f, feed.name, feed.sample);
        if (feed.rig) graph.setRig(*feed.rig, feed.sample.rig);
        if (feed.sample.hostTimeNs && (oldestRigNs_ == 0 || feed.sample.hostTimeNs < oldestRigNs_))
            oldestRigNs_ = feed.sample.hostTimeNs;
        if (feed.local && parts.network.localRig) parts.network.localRig(feed.sample, now.frame);
        if (feed.sample.calibrate) calibrate(f, now.frame);
        calibrationToReport_ = calibrationToReport_ || feed.sample.calibrate;
    }
    context_.timing = nullptr;
}

// A calibrate gesture goes through the parameter path, like any other change.
void Users::calibrate(size_t feed, uint64_t frame) {
    for (const auto& [user, conv] : calibrating_)
        if (user == feed)
            if (auto s = env_.parameters->submit({{core::ParameterChange::Kind::Parameter, conv->name(),
                                                   std::string(core::kCalibrateParameter.name), 1.0}},
                                                 frame, "gesture");
                !s)
                env_.err << "calibrate: " << s.message() << '\n';
}

// Pose-to-display: how far ahead of the bind sampling the frame will be shown, on the host
// clock. A frame it cannot be measured in is counted with the reason (the summary says why).
void Users::recordPoseToDisplay(int64_t displayTimeNs, const char* missing) {
    for (const Feed& feed : feeds_) {
        if (!feed.local) continue;
        if (missing)
            env_.stats.skip(Stage::PoseToDisplay, missing);
        else if (displayTimeNs < feed.sample.hostTimeNs)
            env_.stats.skip(Stage::PoseToDisplay,
                            "the display time had passed when the binds were sampled (a late frame)");
        else
            env_.stats.record(Stage::PoseToDisplay, core::nsToMs(displayTimeNs - feed.sample.hostTimeNs));
    }
}

void Users::reportCalibration() {
    if (!calibrationToReport_) return;  // the mappers measured the T-pose in this evaluation
    for (const auto& [user, conv] : calibrating_)
        env_.out << "calibrate: " << conv->name() << " measured eye height "
                 << conv->parameter(ik::IkMapper::kEyeHeight).value_or(0.0) << " m, grip span "
                 << conv->parameter(ik::IkMapper::kGripSpan).value_or(0.0) << " m\n";
    calibrationToReport_ = false;
}

}  // namespace posesynth::app
