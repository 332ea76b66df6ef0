#include "loop/session.hpp"

#include "runtime_choice.hpp"

#include "posesynth/core/clock.hpp"
#include "posesynth/render/context.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <thread>

namespace posesynth::app {

namespace {

bool truthy(const char* value) {
    const std::string v = value ? value : "";
    return v == "1" || v == "true" || v == "yes" || v == "on";
}

xr::CalibrateGesture gestureFromName(const std::string& name) {
    if (name == "menu") return xr::CalibrateGesture::MenuClick;
    if (name == "both_triggers") return xr::CalibrateGesture::BothTriggers;
    if (name == "none") return xr::CalibrateGesture::None;
    return xr::CalibrateGesture::BothPrimary;
}

xr::FloorSpace floorSpaceFromName(const std::string& space) {
    return space == "local_floor" ? xr::FloorSpace::LocalFloor
           : space == "stage"     ? xr::FloorSpace::Stage
           : space == "local"     ? xr::FloorSpace::LocalEstimate
                                  : xr::FloorSpace::Auto;
}

}  // namespace

bool Session::wantsXr() const {
    if (env_.parts.input.offline) return false;
    bool use = env_.parts.input.needsXr;
    for (const config::UserSpec& u : env_.experiment->users) use = use || u.source == config::UserSpec::Source::Headset;
    return use;
}

void Session::startClock() {
    const SessionInput& in = env_.parts.input;
    clock_.emplace(in.clock, in.rateHz > 0.0 ? in.rateHz : env_.experiment->rateHz, in.offline);
}

int Session::chooseRuntime() {
    const RunOptions& o = env_.options;
    const config::Experiment& experiment = *env_.experiment;
    // The one start-up set XR_RUNTIME_JSON for (runtime_choice.hpp): here it is only checked.
    const RuntimeWish wish = wantedRuntime(o.runtime, experiment.xr.runtime, o.headless);
    const bool fromCommandLine = wish.from == RuntimeWish::From::CommandLine;
    if (!wish.nameOrPath.empty()) {
        const std::string who = fromCommandLine                              ? std::string("--runtime: ")
                                : wish.from == RuntimeWish::From::Experiment ? experiment.file + ": [xr] runtime: "
                                                                             : std::string("--headless: ");
        auto selected = xr::findRuntime(wish.nameOrPath);
        if (!selected) {
            env_.err << who << selected.message()
                     << "\nrun 'posesynth runtimes' to list the runtimes of this machine\n";
            return env_.fail("error: unknown runtime", fromCommandLine ? kExitUsage : kExitFailure);
        }
        if (const core::Status loads = xr::checkLoaderLoads(selected.value()); !loads) {
            env_.err << who << loads.message() << '\n';
            return env_.fail("error: runtime not loaded");
        }
        selected->active = true;
        runtime_ = selected.value();
    } else if (auto active = xr::activeRuntime()) {
        // The loader would read it too: a directory or /dev/zero must be an error here, not there.
        if (auto read = xr::readRuntimeManifest(active->manifest); !read) {
            env_.err << "the active OpenXR runtime cannot be used: " << read.message()
                     << "\n  fix XR_RUNTIME_JSON / active_runtime.json, or name one: --runtime NAME|MANIFEST\n";
            return env_.fail("error: no runtime");
        }
        runtime_ = *active;  // named as `posesynth runtimes` lists it, not after active_runtime.json
    } else {
        env_.err
            << "no OpenXR runtime is active on this machine\n"
            << "  run with a headset runtime: posesynth run FILE --runtime NAME|MANIFEST (see 'posesynth runtimes')\n"
            << "  or without a headset:       posesynth run FILE --headless\n";
        return env_.fail("error: no runtime");
    }
    // Our simulated runtime takes its device motion and clock from the settings this run
    // registers with it (posesynth/xrsim/instance_settings.hpp): this run's own, never the
    // process environment. A POSESYNTH_SIM_* variable the user set still wins, in the runtime as here.
    simSettings_ = {};
    if (runtime_.name == "sim") {
        for (const config::UserSpec& u : experiment.users)
            if (u.source == config::UserSpec::Source::Headset && !u.headlessMotion.empty())
                simSettings_.set("motion", u.headlessMotion);
        if (o.headless && !o.realtime) simSettings_.set("fixed_step", "1");
        const char* userFixedStep = std::getenv("POSESYNTH_SIM_FIXED_STEP");
        fixedStepClock_ = userFixedStep ? truthy(userFixedStep) : (o.headless && !o.realtime);
    }
    env_.out << "runtime: " << runtime_.name << " (" << runtime_.manifest.string() << ")\n";
    if (o.headless && runtime_.name != "sim")
        env_.out
            << "note: --headless with runtime '" << runtime_.name
            << "': fixed-step time and headless_motion are features of PoseSynth's simulated runtime only, so this\n"
               "  is an ordinary real-time session on that runtime (its own devices, its own pace; --realtime changes "
               "nothing)\n";
    return kExitOk;
}

int Session::createXr() {
    const config::Experiment& experiment = *env_.experiment;
    xr::ContextOptions xo;
    xo.applicationName = "PoseSynth";
    xo.binds.trackers = experiment.xr.trackers;
    xo.binds.handJoints = experiment.xr.handTracking;
    xo.binds.calibrate = gestureFromName(experiment.xr.calibrateButton);
    xo.floorSpace = floorSpaceFromName(experiment.xr.floorSpace);
    for (const auto& [roleName, bindName] : experiment.xr.trackerBinds) {
        const auto role = xr::trackerRoleFromName(roleName);
        if (!role) {
            std::string roles;
            for (size_t r = 0; r < xr::kTrackerRoleCount; ++r)
                roles += std::string(r ? ", " : "") + std::string(xr::trackerRoleName(static_cast<xr::TrackerRole>(r)));
            env_.err << experiment.xr.trackerBindsWhere.file << ":" << experiment.xr.trackerBindsWhere.line
                     << ": error: [xr] tracker_binds: unknown tracker role '" << roleName
                     << "'\n  hint: roles: " << roles << '\n';
            return env_.fail("error: experiment file");
        }
        xo.binds.trackerBinds[static_cast<size_t>(*role)] =
            bindName == "none" ? core::BindPoint::Invalid : *core::bindFromName(bindName);
    }
    // Registered with the simulated runtime's library; the engine name carries only the token.
    auto engineName = simSettings_.engineName("PoseSynth", runtime_.library);
    if (!engineName) {
        env_.err << engineName.message() << '\n';
        return env_.fail("error: runtime unavailable");
    }
    xo.engineName = engineName.value();
    auto xrc = xr::Context::create(xo);
    if (!xrc) {
        env_.err << xrc.message() << '\n';
        return env_.fail("error: runtime unavailable");
    }
    xr_ = std::move(xrc.value());
    std::ostream& out = env_.out;
    out << "OpenXR: " << xr_->runtimeName() << ", system " << xr_->systemName() << '\n';
    // Said once, here: what the experiment asks for and this runtime cannot give.
    if (const char* why = xr_->trackersMissing())
        out << "note: " << why << ": the Vive tracker roles of [xr] stay unbound and the ik converters solve without\n"
            << "  waist, chest or foot trackers ([xr] trackers = false stops asking for them)\n";
    if (const char* why = xr_->handTrackingMissing())
        out << "note: " << why << ": fingers follow the controllers' trigger and grip instead\n"
            << "  ([xr] hand_tracking = false stops asking for it)\n";
    if (const char* why = xr_->hostClockMissing()) out << "note: pose_to_display cannot be measured: " << why << '\n';
    return kExitOk;
}

int Session::beginSession(const render::Context& vulkan) {
    const xr::VulkanBinding binding{vulkan.instance(), vulkan.physicalDevice(), vulkan.device(), vulkan.queueFamily(),
                                    0};
    if (auto s = xr_->beginSession(binding); !s) {
        env_.err << "OpenXR session: " << s.message() << '\n';
        return env_.fail("error: session");
    }
    env_.out << "OpenXR session: " << xr_->recommendedWidth() << "x" << xr_->recommendedHeight()
             << " per eye, floor space " << xr_->floorSpaceKind() << '\n';
    return kExitOk;
}

Step Session::begin(bool exitAsked, uint64_t& frame) {
    return xr_ ? beginXrFrame(exitAsked, frame) : beginTick(frame);
}

// Loss and recovery: reported once, retried until --runtime-timeout. False: give up.
bool Session::followLoss(const xr::PollResult& ev) {
    const RunOptions& o = env_.options;
    if (ev.lost && !loss_.reported) {
        env_.err << "runtime lost (" << runtime_.name << "): tearing down and retrying with backoff";
        if (o.runtimeTimeoutSeconds > 0)
            env_.err << " for up to " << o.runtimeTimeoutSeconds << " s (--runtime-timeout)";
        env_.err << '\n';
        loss_.reported = true;
    }
    // Down = no frame since the loss: a runtime lost again right after each recovery stays down.
    if (ev.lost && !loss_.downSinceNs) loss_.downSinceNs = core::monotonicNs();
    if (loss_.downSinceNs) {
        const double down = core::nsToSeconds(core::monotonicNs() - *loss_.downSinceNs);
        if (o.runtimeTimeoutSeconds > 0 && down >= o.runtimeTimeoutSeconds) {
            env_.err << "runtime down for " << int(down) << " s: giving up (--runtime-timeout "
                     << o.runtimeTimeoutSeconds << ")\n";
            env_.stats.exitReason = "error: runtime lost";
            return false;
        }
        if (down >= loss_.nextReport) {
            if (loss_.nextReport > 0) env_.err << "runtime down for " << int(down) << " s, still retrying\n";
            loss_.nextReport += 5.0;
        }
    }
    if (ev.recovered) {
        ++env_.stats.runtimeRecoveries;
        loss_.reported = false;
        loss_.resumeClock = true;
        env_.out << "runtime back: session recreated\n";
    }
    return true;
}

// The first frame after a recovery: how long after the last frame before the loss it is shown.
// The new instance's XrTime may count from another epoch (Monado's from its new service's start),
// so the gap is the host clock's (display times converted to CLOCK_MONOTONIC, else the time
// between the two frames' starts); in fixed steps (not real time) one frame period.
double Session::resumeGapSeconds() const {
    const double period = timing_.predictedDisplayPeriod > 0 ? double(timing_.predictedDisplayPeriod) * 1e-9
                                                             : 1.0 / std::max(1.0, env_.experiment->rateHz);
    if (fixedStepClock_) return period;
    const int64_t gapNs = timing_.hostTimeValid && lastFrame_.displayHostNs > 0
                              ? timing_.predictedDisplayHostNs - lastFrame_.displayHostNs
                              : core::monotonicNs() - lastFrame_.startNs;
    return std::max(period, core::nsToSeconds(gapNs));
}

// The session's events, then xrWaitFrame and xrBeginFrame: the frame's predicted display time.
Step Session::beginXrFrame(bool exitAsked, uint64_t& frame) {
    const xr::PollResult ev = xr_->pollEvents();
    if (ev.stateChanged) env_.out << "session: " << xr::stateName(ev.state) << '\n';
    if (!followLoss(ev)) return Step::Fail;
    if (ev.failed) {
        env_.err << "OpenXR: " << xr_->lastErrorMessage() << '\n';
        if (env_.stats.exitReason.empty() || exitAsked == false) env_.stats.exitReason = "error: runtime failed";
        return Step::Fail;
    }
    if (ev.exitRequested) {
        if (!exitAsked) env_.stats.exitReason = "runtime exit";
        return Step::Stop;
    }
    if (env_.parts.network.sync) env_.parts.network.sync->pump(0);
    if (!xr_->isRunning()) {
        if (onIdle) onIdle();
        std::this_thread::sleep_for(std::chrono::milliseconds(ev.lost ? 5 : 1));
        return Step::Again;
    }
    if (syncTargets && !syncTargets()) {
        env_.stats.exitReason = "error: render targets";
        return Step::Fail;
    }
    if (beforeWait && !beforeWait()) return Step::Fail;
    timing_ = xr_->waitFrame();
    ++env_.stats.framesWaited;
    if (!timing_.valid) return Step::Again;  // lost or stopping: the next pollEvents says which
    if (!xr_->beginFrame()) return Step::Again;
    if (loss_.downSinceNs) {
        loss_.downSinceNs.reset();
        loss_.nextReport = 0.0;
    }
    // XrTime has its own epoch on some runtimes (Monado's counts from instance start): only the
    // display time converted to this host's CLOCK_MONOTONIC compares with the bind sampling.
    if (loss_.resumeClock) clock_->resumeAfter(resumeGapSeconds());
    loss_.resumeClock = false;
    lastFrame_ = {core::monotonicNs(), timing_.hostTimeValid ? timing_.predictedDisplayHostNs : 0};
    clock_->displayFrame(frame, timing_.predictedDisplayTimeSeconds,
                         timing_.hostTimeValid ? timing_.predictedDisplayHostNs : 0);
    poseToDisplayMissing_ = fixedStepClock_
                                ? "the simulated runtime runs in fixed steps (--headless without --realtime): "
                                  "its display times are not real time"
                            : timing_.hostTimeValid ? nullptr
                                                    : timing_.hostTimeMissing;
    if (clock_->recordedOver()) {  // a replay past its last recorded frame: nothing more to evaluate
        xr_->endFrame(nullptr);
        return Step::Again;
    }
    clock_->takeRecorded(frame);
    return Step::Frame;
}

// Without OpenXR (a server with no headset user): fixed ticks at the experiment's rate, paced
// in real time; in lockstep a tick waits until the pump has every client's rig for it.
Step Session::beginTick(uint64_t& frame) {
    if (env_.parts.input.offline) return tickNow(frame);  // as fast as the graph runs
    const int64_t deadline = clock_->tickDueNs(frame);
    if (FrameSync* pump = env_.parts.network.sync) {
        pump->pump(deadline);
        if (!pump->readyFor(frame)) {
            pump->pump(core::monotonicNs() + 2'000'000);
            if (onIdle) onIdle();
            return interrupted() ? Step::Again : (pump->readyFor(frame) ? tickNow(frame) : Step::Again);
        }
    } else {
        const int64_t wait = deadline - core::monotonicNs();
        if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    }
    return tickNow(frame);
}

Step Session::tickNow(uint64_t& frame) {
    clock_->tickFrame(frame);
    if (clock_->recordedOver()) return Step::Stop;
    ++env_.stats.ticks;
    clock_->takeRecorded(frame);
    return Step::Frame;
}

}  // namespace posesynth::app
