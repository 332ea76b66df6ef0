// `posesynth run`, `serve`, `join`, `replay` and `evaluate`: one frame loop over small parts
// (runtime/app/src/loop/*.hpp, each says what it owns). The Runner builds the parts the command's
// SessionParts ask for, runs the loop and ends the session; the loop itself owns nothing but the
// frame counter. Offline (SessionInput::offline: evaluate, replay --csv) it builds only the
// users and the outputs, and the clock ticks unpaced.
#include "posesynth/app/run.hpp"

#include "loop/outputs.hpp"
#include "loop/presenter.hpp"
#include "loop/run_env.hpp"
#include "loop/scene.hpp"
#include "loop/session.hpp"
#include "loop/study_runner.hpp"
#include "loop/study_tools.hpp"
#include "loop/users.hpp"
#include "posesynth/app/experiment_check.hpp"
#include "posesynth/core/clock.hpp"

#include <nlohmann/json.hpp>

#include <malloc.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>

namespace posesynth::app {

namespace {

const int64_t kProcessStartNs = core::monotonicNs();  // static init: close enough to exec

std::atomic<bool> gInterrupted{false};

extern "C" void onInterrupt(int) {
    gInterrupted.store(true);
}

class Runner {
public:
    Runner(const RunOptions& o, SessionParts& parts, std::ostream& out, std::ostream& err)
        : env_{o, parts, parts.input.offline ? quiet_ : out, err, {}, {}, {}, {}, {}} {}

    int run() {
        mallopt(M_TRIM_THRESHOLD, 1 << 30);  // lavapipe: keep glibc from returning per-frame memory
        int status = setUp();
        if (status == kExitOk) status = loop();
        finish(status);
        return outputs_.reportFailures(status);
    }

private:
    // ---- set-up: the parts this command's SessionParts ask for ------------------------------
    int setUp() {
        if (const int s = loadExperiment(); s != kExitOk) return s;
        if (env_.parts.input.offline) return setUpOffline();
        if (const int s = outputs_.check(); s != kExitOk) return s;
        if (const int s = tools_.prepareControl(); s != kExitOk) return s;
        env_.parameters = std::make_unique<core::ParameterPath>(env_.experiment->graph);
        if (env_.parts.onGraph) env_.parts.onGraph(env_.experiment->graph, *env_.parameters);
        session_.startClock();
        const bool useXr = session_.wantsXr();
        if (useXr)
            if (const int s = session_.chooseRuntime(); s != kExitOk) return s;
        if (const int s = users_.setUp(); s != kExitOk) return s;
        if (const int s = setUpGraphics(useXr); s != kExitOk) return s;
        if (render::Renderer* renderer = graphics_.renderer()) {
            if (const int s = scene_.setUp(*renderer); s != kExitOk) return s;
            graphics_.warmUp(session_.xr());
            if (const int s = spectator_.setUp(*renderer); s != kExitOk) return s;
            if (const int s = tools_.openWindow(*renderer); s != kExitOk) return s;
        }
        if (const int s = outputs_.setUpRecorder(); s != kExitOk) return s;
        if (const int s = tools_.setUp(users_, outputs_); s != kExitOk) return s;
        if (const int s = study_.setUp(users_, tools_.tools()); s != kExitOk) return s;
        tools_.showStudy(study_.view());
        for (PoseSink* sink : env_.parts.sinks) outputs_.addSink(sink);
        for (RigObserver* o : env_.parts.rigObservers) users_.addObserver(o);
        session_.onIdle = [this] { graphics_.pollWindow(); };
        session_.syncTargets = [this] { return presenter_.syncTargets(); };
        session_.beforeWait = [this] { return graphics_.waitForPreviousFrame(); };
        return kExitOk;
    }

    // Offline: the graph, its users and the command's sinks; nothing drawn, no runtime, no tools.
    int setUpOffline() {
        env_.parameters = std::make_unique<core::ParameterPath>(env_.experiment->graph);
        if (env_.parts.onGraph) env_.parts.onGraph(env_.experiment->graph, *env_.parameters);
        session_.startClock();
        if (const int s = users_.setUp(); s != kExitOk) return s;
        for (PoseSink* sink : env_.parts.sinks) outputs_.addSink(sink);
        for (RigObserver* o : env_.parts.rigObservers) users_.addObserver(o);
        return kExitOk;
    }

    int loadExperiment() {
        if (env_.parts.input.experiment) {
            env_.experiment = std::move(env_.parts.input.experiment);
        } else {
            auto loaded = loadExperimentFor(ExperimentCommand::Run, env_.options.file, env_.err);
            const size_t errors = printDiagnostics(loaded.diagnostics, env_.err);
            if (!loaded.ok()) {
                env_.err << env_.options.file << ": " << errors << " error(s); nothing run\n";
                return env_.fail("error: experiment file");
            }
            env_.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
        }
        env_.name = env_.experiment->name.empty() ? env_.options.file : env_.experiment->name;
        return kExitOk;
    }

    // With OpenXR: the runtime's Vulkan device and the session on it; without, a renderer only
    // when something is drawn (the window, captures).
    int setUpGraphics(bool useXr) {
        if (!useXr)
            return env_.options.window || !env_.options.captureDir.empty() ? graphics_.setUp(nullptr, nullptr)
                                                                           : kExitOk;
        if (const int s = session_.createXr(); s != kExitOk) return s;
        xr::Context& xr = *session_.xr();
        auto req = xr.vulkanRequirements();
        if (!req) {
            env_.err << "the runtime offers no Vulkan graphics binding: " << req.message() << '\n';
            return env_.fail("error: no Vulkan binding");
        }
        if (const int s = graphics_.setUp(&req.value(), &xr); s != kExitOk) return s;
        return session_.beginSession(graphics_.vulkan());
    }

    // ---- the frame loop ---------------------------------------------------------------------
    int loop() {
        ExitRequest exit;
        while (true) {
            const int64_t frameStart = core::monotonicNs();
            if (!exit.asked && stopWanted()) {
                exit.ask();
                if (FrameSync* sync = env_.parts.network.sync) sync->stopping();
                if (!session_.requestExit()) break;  // no running session to stop
            }
            if (exit.overdue(env_.err)) break;
            const Step step = session_.begin(exit.asked, frame_);  // events, xrWaitFrame + xrBeginFrame, or the tick
            if (step == Step::Again) continue;
            if (step == Step::Stop) break;
            if (step == Step::Fail) return kExitFailure;
            const FrameTime& now = session_.now();

            int64_t t0 = core::monotonicNs();
            users_.sample(now, session_.xr(),
                          session_.timing());  // the binds: right after the frame began, before the graph
            env_.stats.record(Stage::Xr, core::msSince(t0));
            users_.recordPoseToDisplay(now.displayTimeNs, session_.poseToDisplayMissing());
            spectator_.follow(now.experimentTime);

            t0 = core::monotonicNs();
            study_.step(now);  // a trial's condition is applied at its first frame, just below
            env_.parameters->applyDue(now.frame);
            evaluate(now);
            const double graphMs = core::msSince(t0);
            env_.stats.record(Stage::Graph, graphMs);
            outputs_.emit(now, users_.oldestRigNs(), graphMs);
            users_.reportCalibration();

            t0 = core::monotonicNs();
            if (render::Renderer* renderer = graphics_.renderer())
                scene_.pose(*renderer, env_.parts.network.visibility, now.experimentTime);
            env_.stats.record(Stage::Skinning, core::msSince(t0));

            if (const int status = presenter_.present(now); status != kExitOk) return status;
            ++frame_;
            const double frameMs = core::msSince(frameStart);
            env_.stats.record(Stage::Frame, frameMs);
            tools_.addFrameTime(frameMs);
        }
        return kExitOk;
    }

    // The graph, or (a client) the Poses the server sent for this frame.
    void evaluate(const FrameTime& now) {
        core::Graph& graph = env_.experiment->graph;
        if (PoseSupplier* poses = env_.parts.network.poses; poses && poses->fillPoses(graph, now.request())) return;
        graph.evaluate({now.experimentTime, now.frame});
    }

    // Whether the run should end, with the reason in the statistics.
    bool stopWanted() {
        std::string pumpReason;
        const bool pumpExit = env_.parts.network.sync && env_.parts.network.sync->wantsExit(pumpReason);
        const bool closed = tools_.windowClosed(graphics_.renderer());
        const bool commandStop = env_.parts.stop && env_.parts.stop();
        if (!(gInterrupted.load() || done() || closed || pumpExit || commandStop)) return false;
        env_.stats.exitReason = gInterrupted.load()        ? "interrupted"
                                : closed                   ? "window closed"
                                : pumpExit                 ? pumpReason
                                : study_.finished()        ? "study finished"
                                : commandStop              ? "output failed"
                                : env_.options.frames >= 0 ? "frames"
                                                           : "seconds";
        return true;
    }

    bool done() const {
        if (session_.recordedClockOver() || study_.finished()) return true;
        const RunOptions& o = env_.options;
        const uint64_t frames = session_.xr() ? env_.stats.framesSubmitted : frame_;
        if (o.frames >= 0 && int64_t(frames) >= o.frames) return true;
        if (o.seconds >= 0.0 && session_.now().experimentTime >= o.seconds) return true;
        return false;
    }

    // After the exit request the runtime has 5 s to end the session.
    struct ExitRequest {
        bool asked = false;
        int64_t atNs = 0;
        void ask() {
            asked = true;
            atNs = core::monotonicNs();
        }
        bool overdue(std::ostream& err) const {
            if (!asked || core::monotonicNs() - atNs <= 5 * core::kNsPerSecond) return false;
            err << "the runtime did not end the session within 5 s of the exit request; leaving\n";
            return true;
        }
    };

    // ---- the end ----------------------------------------------------------------------------
    void finish(int status) {
        graphics_.finish();
        if (env_.stats.exitReason.empty()) env_.stats.exitReason = status == kExitOk ? "done" : "error";
        // Offline the command reports; nothing else was set up. The experiment goes back to the
        // command: its sinks still refer to the graph.
        if (env_.parts.input.offline) {
            env_.parts.input.experiment = std::move(env_.experiment);
            return;
        }
        env_.out << "experiment: " << env_.name << '\n';
        printSummary(env_.stats, env_.out);
        nlohmann::json network = nlohmann::json::object();
        if (SessionReport* report = env_.parts.network.report) report->summarize(env_.out, network);
        outputs_.reportCaptures();
        graphics_.reportValidation();
        study_.finish(session_.now());
        tools_.finish();
        outputs_.closeRecorder();
        outputs_.writeSummaryFile(session_.runtime().name, network);
        // Tear down in dependency order: renderer and its images before the session that owns the
        // swapchains, the Vulkan device before the instance that made it.
        presenter_.release();
        graphics_.closeRenderer();
        session_.close();
        graphics_.close();
    }

    std::ostream quiet_{nullptr};  // offline: what the parts print goes nowhere (errors still do)
    RunEnv env_;
    Session session_{env_};
    Users users_{env_};
    Graphics graphics_{env_};
    Scene scene_{env_};
    Spectator spectator_{env_};
    Outputs outputs_{env_};
    StudyToolsPart tools_{env_, session_};
    StudyRunner study_{env_};
    Presenter presenter_{env_, session_, graphics_, spectator_, tools_, outputs_};
    uint64_t frame_ = 0;
};

}  // namespace

bool interrupted() {
    return gInterrupted.load();
}

double processMs() {
    return core::msSince(kProcessStartNs);
}

void installInterruptHandlers() {
    struct sigaction sa {};
    sa.sa_handler = onInterrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

void requestInterrupt() {
    gInterrupted.store(true);
}

int runExperiment(const RunOptions& options, std::ostream& out, std::ostream& err) {
    SessionParts parts;
    return runSession(options, parts, out, err);
}

int runSession(const RunOptions& options, SessionParts& parts, std::ostream& out, std::ostream& err) {
    // Line-buffered even into a pipe or file: a killed run keeps its log up to the last line.
    // Called before the session writes anything to stdout.
    // Offline commands keep their buffering and their default Ctrl-C (they have printed already).
    if (!parts.input.offline) {
        std::setvbuf(stdout, nullptr, _IOLBF, BUFSIZ);
        installInterruptHandlers();
    }
    gInterrupted.store(false);
    Runner runner(options, parts, out, err);
    return runner.run();
}

}  // namespace posesynth::app
