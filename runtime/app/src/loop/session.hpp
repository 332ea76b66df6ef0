#pragma once
// The session and its runtime: which OpenXR runtime runs it (or none: a server's tick clock), the
// XR session and its state changes, recovery from a lost runtime, and the clocks that stamp each
// frame (FrameClock). begin() is the first step of every frame: it ends with the frame's time
// known and, with a runtime, xrWaitFrame and xrBeginFrame done; end() hands an empty frame back.
#include "loop/frame_clock.hpp"
#include "loop/run_env.hpp"
#include "posesynth/xr/context.hpp"
#include "posesynth/xr/runtimes.hpp"
#include "posesynth/xrsim/instance_settings.hpp"

#include <functional>
#include <memory>
#include <optional>

namespace posesynth::render {
class Context;
}

namespace posesynth::app {

enum class Step { Frame, Again, Stop, Fail };

class Session {
public:
    explicit Session(RunEnv& env) : env_(env) {}

    // Whether this run needs OpenXR (a headset user, or a command that asks for it).
    bool wantsXr() const;
    // The runtime: --runtime, the file's [xr] runtime, "sim" when headless, else the active one.
    int chooseRuntime();
    // The OpenXR instance and system; what the runtime cannot give is said once.
    int createXr();
    // After Vulkan exists on the runtime's device: xrBeginSession.
    int beginSession(const render::Context& vulkan);
    void startClock();  // once the experiment is loaded

    // Called while the session is not running (the window stays responsive).
    std::function<void()> onIdle;
    // Called before xrWaitFrame: the swapchains' render targets are current. False = fail.
    std::function<bool()> syncTargets;
    // Called right before xrWaitFrame: work that does not need the binds (the GPU finishing the
    // previous frame), so that they are sampled as late as the frame allows. False = fail.
    std::function<bool()> beforeWait;

    // The session's events and the frame's start: xrWaitFrame + xrBeginFrame, or the next tick.
    // `frame` is the loop's counter; a replay's recorded clock replaces it.
    Step begin(bool exitAsked, uint64_t& frame);
    // Asks the runtime to end the session; false when there is no running session to stop.
    bool requestExit() { return xr_ && xr_->requestExit(); }

    xr::Context* xr() const { return xr_.get(); }
    const xr::FrameTiming& timing() const { return timing_; }
    const FrameTime& now() const { return clock_->now(); }
    bool recordedClockOver() const { return clock_ && clock_->recordedOver(); }
    const xr::RuntimeInfo& runtime() const { return runtime_; }
    // Why this frame's pose-to-display cannot be measured; null when it can.
    const char* poseToDisplayMissing() const { return poseToDisplayMissing_; }
    const char* stateName() const { return xr_ ? xr::stateName(xr_->state()) : "tick clock"; }
    void close() { xr_.reset(); }

private:
    Step beginXrFrame(bool exitAsked, uint64_t& frame);
    bool followLoss(const xr::PollResult& ev);  // false: down too long, give up
    double resumeGapSeconds() const;            // the experiment time between the frames around a recovery
    Step beginTick(uint64_t& frame);
    Step tickNow(uint64_t& frame);

    RunEnv& env_;
    xr::RuntimeInfo runtime_;
    xrsim::InstanceSettings simSettings_;  // named by the instance's engine name: outlives xr_ (declared before it)
    std::unique_ptr<xr::Context> xr_;
    xr::FrameTiming timing_;
    std::optional<FrameClock> clock_;
    bool fixedStepClock_ = false;  // our simulated runtime in fixed steps: XrTime is not real time
    const char* poseToDisplayMissing_ = nullptr;
    struct Loss {
        bool reported = false;
        std::optional<int64_t> downSinceNs;  // runtime lost, no frame since
        double nextReport = 0.0;             // seconds of downtime of the next "still down" line
        bool resumeClock = false;            // recovered: the next frame continues the experiment clock
    } loss_;
    struct LastFrame {
        int64_t startNs = 0;        // CLOCK_MONOTONIC when the frame began
        int64_t displayHostNs = 0;  // its display time on CLOCK_MONOTONIC; 0 = unknown
    } lastFrame_;
};

}  // namespace posesynth::app
