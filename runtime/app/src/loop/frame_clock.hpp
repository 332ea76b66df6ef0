#pragma once
// The run's clocks: which frame is being made and at what experiment time. With a runtime, the
// experiment time is the predicted display time since the first frame's (continued across a
// runtime recovery, whose new instance may count from another epoch: resumeAfter); without one
// (a server with no headset user) fixed ticks at the experiment's rate, or offline (evaluate,
// replay --csv) tick n at exactly n / rate, unpaced; and a replay's recorded clock
// (SessionInput::clock) overrides them, frame by frame. Owns nothing else.
#include "loop/run_env.hpp"
#include "posesynth/core/clock.hpp"

#include <vector>

namespace posesynth::app {

class FrameClock {
public:
    // `exactRate`: tick n is at n / rateHz seconds exactly (the offline commands' time), else at
    // n whole periods of the fixed-step clock.
    FrameClock(const std::vector<ClockFrame>& recorded, double rateHz, bool exactRate = false)
        : recorded_(recorded), tick_(core::FixedStepClock::periodOf(rateHz)), exactRate_(exactRate ? rateHz : 0.0) {}

    // A runtime's frame: shown at `displaySeconds` (its clock) and `displayHostNs` (0 = unknown).
    void displayFrame(uint64_t frame, double displaySeconds, int64_t displayHostNs) {
        if (!originSet_) {
            originSeconds_ = displaySeconds;
            originSet_ = true;
        } else if (resumeGap_ >= 0.0) {
            // A new instance: its clock has a new epoch (Monado's restarts with its service).
            originSeconds_ = displaySeconds - (now_.experimentTime + resumeGap_);
        }
        resumeGap_ = -1.0;
        now_ = {frame, displaySeconds - originSeconds_, displayHostNs};
    }
    // After a recovery from a lost runtime the new XrInstance's display times may count from
    // another epoch: the next displayFrame continues the experiment time `gapSeconds` (> 0) after
    // the last frame's instead of taking the new clock's difference (which can be negative).
    void resumeAfter(double gapSeconds) { resumeGap_ = gapSeconds > 0.0 ? gapSeconds : 0.0; }

    // Without a runtime: when tick `frame` is due (host ns); the first call starts the tick clock.
    int64_t tickDueNs(uint64_t frame) {
        if (!tick_.started()) tick_.start(core::monotonicNs());
        return tick_.dueNs(frame);
    }
    void tickFrame(uint64_t frame) {
        const double seconds = exactRate_ > 0.0 ? double(frame) / exactRate_ : tick_.seconds(frame);
        now_ = {frame, seconds, core::monotonicNs()};
    }

    // A replay past its last recorded frame: nothing more to evaluate.
    bool recordedOver() const { return !recorded_.empty() && next_ >= recorded_.size(); }
    // This frame is evaluated as the next recorded one: its number replaces the loop's.
    void takeRecorded(uint64_t& frame) {
        if (recorded_.empty()) return;
        frame = now_.frame = recorded_[next_].frame;
        now_.experimentTime = recorded_[next_].timeSeconds;
        ++next_;
    }

    const FrameTime& now() const { return now_; }

private:
    const std::vector<ClockFrame>& recorded_;
    size_t next_ = 0;
    core::FixedStepClock tick_;
    double exactRate_ = 0.0;
    double originSeconds_ = 0.0;
    bool originSet_ = false;
    double resumeGap_ = -1.0;  // >= 0: resumeAfter() pending
    FrameTime now_;
};

}  // namespace posesynth::app
