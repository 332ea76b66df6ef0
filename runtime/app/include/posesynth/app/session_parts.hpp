#pragma once
// The seams of the frame loop (runtime/app/src/run.cpp; its parts in runtime/app/src/loop/).
// One frame reads as named steps:
//   poll the session -> sample every user's rig source -> apply parameter changes due ->
//   evaluate the graph -> hand the Poses to the sinks -> pose the avatars -> render.
// A user's rig comes from a RigSource made by the factory registered for the user's source kind
// (headset, clip, remote, ...; RigSourceRegistry); the frame's Poses go to PoseSinks (recorder, network broadcast).
// `posesynth run` uses the built-in parts; `posesynth serve` and `join` add theirs through
// SessionParts, so the network is one more source, one more sink and a few hooks (NetworkParts),
// not branches in the loop.

#include "posesynth/app/panel.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/config/rig_source_kinds.hpp"
#include "posesynth/core/parameters.hpp"
#include "posesynth/core/rig_source.hpp"

#include <nlohmann/json.hpp>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::xr {
class Context;
struct FrameTiming;
}  // namespace posesynth::xr

namespace posesynth::app {

struct StudySession;  // `posesynth study`'s protocol, plan and data folder (src/study_session.hpp)

// What a source factory may use. The headset source reads the frame the loop is on.
struct RigSourceContext {
    const config::Experiment* experiment = nullptr;
    xr::Context* xr = nullptr;                // null when the run has no OpenXR session
    const xr::FrameTiming* timing = nullptr;  // the frame being sampled (valid during sample())
};

using RigSourceFactory =
    std::function<core::Result<std::unique_ptr<core::RigSource>>(const config::UserSpec&, RigSourceContext&)>;

// Rig source kinds (the names experiment files write: source = "clip") -> factories. builtin()
// holds every rig source of the app, listed once in rig_sources.cpp (docs/architecture.md, "How to
// add a rig source"), and the kinds converter plugins add (config::pluginRigSource, looked up
// when a user is made, so a plugin the experiment file loads later counts too); a command adds or
// replaces factories for its own kinds (serve: "remote"), which win over a plugin's.
class RigSourceRegistry {
public:
    static RigSourceRegistry builtin();
    // Makes sure experiment files may name every built-in kind (config::RigSourceKinds::global()):
    // called before an experiment is loaded. Idempotent.
    static void registerKinds();

    // A new kind with its factory; the kind joins config::RigSourceKinds::global() if it is not there.
    void add(const config::RigSourceKind& kind, RigSourceFactory factory);
    // A factory for a kind experiment files know already.
    void add(std::string_view kind, RigSourceFactory factory) { factories_[std::string(kind)] = std::move(factory); }
    void add(config::UserSpec::Source kind, RigSourceFactory factory) {
        add(std::string_view(config::sourceName(kind)), std::move(factory));
    }
    // The same factory for every kind experiment files know (a replay's recorded rigs and
    // evaluate's clips stand in for whatever source a user has; for a user without either, the
    // factory of an offline kind is builtin()'s, see worksOffline).
    void setForEveryKind(const RigSourceFactory& factory);
    bool has(std::string_view kind) const;
    // Whether a kind works offline (config::RigSourceKind::offline, said where it is registered):
    // evaluate and offline replays drive a user of such a kind with its builtin() source.
    static bool worksOffline(std::string_view kind);
    // Offline (evaluate, offline replays): the user's builtin() source if its kind works offline,
    // else a null result (the user stays at rest). Made once per user, when the session starts.
    static core::Result<std::unique_ptr<core::RigSource>> createOffline(const config::UserSpec& user,
                                                                        RigSourceContext& context);
    // Null result (no error) for a user whose kind has no factory here (e.g. "none").
    core::Result<std::unique_ptr<core::RigSource>> create(const config::UserSpec& user,
                                                          RigSourceContext& context) const;

private:
    std::map<std::string, RigSourceFactory, std::less<>> factories_;
    bool plugins_ = false;  // builtin(): also the kinds of loaded plugins
};

class ClipUser;
// The rig source of a user replaying a motion-capture clip (what source = "clip" makes).
std::unique_ptr<core::RigSource> clipRigSource(ClipUser user);

// One frame's result, as the sinks see it.
struct FrameOutput {
    const core::Graph* graph = nullptr;
    core::EvalContext context;
    int64_t displayTimeNs = 0;  // when the frame is shown (host monotonic ns); 0 = unknown
    int64_t oldestRigNs = 0;    // host time of the oldest rig sample that fed it; 0 = unknown
    double graphMs = 0.0;       // this frame's parameter changes and graph evaluation, ms
};

class PoseSink {
public:
    virtual ~PoseSink() = default;
    // Called on the frame thread after every evaluation. Allocates nothing in steady state.
    virtual void consume(const FrameOutput& frame) = 0;
};

// Sees every rig sample the frame loop takes (recorder, control API's bind-loss notices).
class RigObserver {
public:
    virtual ~RigObserver() = default;
    // Called on the frame thread right after user `user` (in feed order; `name` its user name)
    // was sampled for `request.frame`. Allocates nothing in steady state.
    virtual void observeRig(const core::SampleRequest& request, size_t user, std::string_view name,
                            const core::RigSample& sample) = 0;
};

// The network's hooks into the frame loop, one interface per concern; a networked command
// (serve, join) implements those it needs and names them in NetworkParts.

// The pace and the end of the frames, from outside the loop.
class FrameSync {
public:
    virtual ~FrameSync() = default;
    // Before the rigs are sampled: receive what arrived. May block until `deadlineNs` (host
    // monotonic) when the run has no display clock of its own (a server's tick loop).
    virtual void pump(int64_t deadlineNs) = 0;
    // Lockstep: true when every input for `frame` is there and the frame may be evaluated.
    virtual bool readyFor(uint64_t /*frame*/) { return true; }
    // The loop is ending (the runtime is winding the session down): stop waiting for frames.
    virtual void stopping() {}
    // Ask the loop to stop (e.g. the server went away for good); with the reason.
    virtual bool wantsExit(std::string& /*reason*/) { return false; }
};

// The frame's Poses from elsewhere: the client replaces the graph's evaluation with the Poses it
// received. True = handled.
class PoseSupplier {
public:
    virtual ~PoseSupplier() = default;
    virtual bool fillPoses(core::Graph& graph, const core::SampleRequest& request) = 0;
};

// Avatars of a Pose the session hides (a remote user away with on_leave = "hide").
class PoseVisibility {
public:
    virtual ~PoseVisibility() = default;
    virtual bool poseHidden(size_t pose) const = 0;
};

// Lines for the printed summary and members of the JSON summary's "network" object.
class SessionReport {
public:
    virtual ~SessionReport() = default;
    virtual void summarize(std::ostream& out, nlohmann::json& network) = 0;
};

// One frame of a recorded clock (frames.csv): its number and the experiment time it was evaluated at.
struct ClockFrame {
    uint64_t frame = 0;
    double timeSeconds = 0.0;
};

// What the session runs and where it came from.
struct SessionInput {
    std::unique_ptr<config::Experiment> experiment;  // given (a client's scene); else loaded from the file
    // Recordings (--record DIR): the text of `experiment` when it was given (else the file is
    // read), what made the session, and the recording a replay comes from.
    std::string experimentText;
    std::string command = "run";
    std::string replayOf;
    // A replay's clock: the i-th evaluated frame takes the number and experiment time of clock[i]
    // instead of the run's own, so that converters which depend on time (delays in ms, smoothing,
    // keyframes) see the recorded clock, whatever pace this run has; the run ends after the last
    // one (frames the runtime still begins while the session winds down are ended empty).
    std::vector<ClockFrame> clock;
    bool needsXr = true;  // false: a server with no headset user ticks on its own clock
    // Offline (`evaluate`, `replay --csv`): no runtime, no graphics, no study tools, no pacing:
    // frame n is at n / rateHz exactly (or the recorded clock), as fast as the graph runs. The
    // loop prints nothing of its own; the command reports through its sinks. Errors still go out.
    bool offline = false;
    double rateHz = 0.0;  // the tick rate; 0 = the experiment's rate_hz
};

// What a networked session (serve, join) adds; every member may be left empty.
struct NetworkParts {
    FrameSync* sync = nullptr;
    PoseSupplier* poses = nullptr;
    PoseVisibility* visibility = nullptr;
    SessionReport* report = nullptr;
    // The local headset user's rig, each frame, for a client that sends it to the server.
    std::function<void(const core::RigSample&, uint64_t frame)> localRig;
    // Set by the frame loop while the control API runs: a network client joined or left (the
    // API's client_joined / client_left notifications). Call it from the frame thread.
    std::function<void(bool joined, const std::string& user)> clientEvent;
};

// The control panel of the desktop window.
struct PanelParts {
    // The connected clients of a multi-user session (unset: single-user, no clients section).
    PanelClientsFn clients;
    // Tests: drives the panel with a pointer and reads the window back.
    PanelProbe* probe = nullptr;
};

// Everything a command adds to the built-in frame loop.
struct SessionParts {
    SessionInput input;
    RigSourceRegistry sources = RigSourceRegistry::builtin();  // the users' rigs
    std::vector<RigObserver*> rigObservers;                    // see every rig sample
    std::vector<PoseSink*> sinks;                              // take every frame's Poses
    // Called once the graph exists (the parameter path can be wired to the network, a replay's changes submitted).
    std::function<void(core::Graph&, core::ParameterPath&)> onGraph;
    NetworkParts network;
    PanelParts panel;
    StudySession* study = nullptr;  // `posesynth study`: the protocol the frame loop runs (ends the run when done)
    // The command's own end condition, checked before every frame (an output that failed).
    std::function<bool()> stop;
};

}  // namespace posesynth::app
