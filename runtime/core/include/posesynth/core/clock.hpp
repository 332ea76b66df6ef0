#pragma once
// PoseSynth's one time base: the host's CLOCK_MONOTONIC in nanoseconds. Every host time stamp of
// the project (bind sampling, display times converted from XrTime, network clocks, the simulated
// runtime's clock, the keepalive thread) is on it, so that any two compare. Header-only and plain
// POSIX (no OpenXR): the xr library and the simulated runtime use it too.
//   monotonicNs()          now, on the time base
//   toTimespec/fromTimespec  the `timespec` form OpenXR's XR_KHR_convert_timespec_time speaks
//   nsToSeconds/nsToMs, msSince   conversions for reports and stage timings
//   FixedStepClock         frame n at origin + n * period: headless ticks and fixed-step runs
#include <cstdint>
#include <ctime>

namespace posesynth::core {

inline constexpr int64_t kNsPerSecond = 1'000'000'000;

inline constexpr int64_t fromTimespec(const timespec& ts) {
    return int64_t(ts.tv_sec) * kNsPerSecond + ts.tv_nsec;
}

inline timespec toTimespec(int64_t ns) {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(ns / kNsPerSecond);
    ts.tv_nsec = static_cast<long>(ns % kNsPerSecond);
    return ts;
}

// The host's monotonic clock now, in ns.
inline int64_t monotonicNs() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return fromTimespec(ts);
}

inline constexpr double nsToSeconds(int64_t ns) {
    return double(ns) * 1e-9;
}
inline constexpr double nsToMs(int64_t ns) {
    return double(ns) * 1e-6;
}
// Milliseconds from `startNs` (a monotonicNs() reading) to now.
inline double msSince(int64_t startNs) {
    return nsToMs(monotonicNs() - startNs);
}

// A clock that advances by one fixed period per frame. Frame n is due at origin + n * period (host
// ns, for pacing) and is at n * period of experiment time, whatever the pace it really ran at.
class FixedStepClock {
public:
    // The period of `rateHz` (truncated to whole ns); `rateHz` <= 0 takes `fallbackHz`.
    static constexpr int64_t periodOf(double rateHz, double fallbackHz = 90.0) {
        return int64_t(1e9 / (rateHz > 0.0 ? rateHz : fallbackHz));
    }

    explicit constexpr FixedStepClock(int64_t periodNs = periodOf(90.0)) : periodNs_(periodNs) {}

    constexpr int64_t periodNs() const { return periodNs_; }
    // The host time of frame 0; until start() is called, started() is false.
    void start(int64_t originNs) { originNs_ = originNs; }
    constexpr bool started() const { return originNs_ != 0; }
    constexpr int64_t originNs() const { return originNs_; }

    // When frame `frame` is due, on the host clock.
    constexpr int64_t dueNs(uint64_t frame) const { return originNs_ + int64_t(frame) * periodNs_; }
    // The experiment time of frame `frame` (s since frame 0).
    constexpr double seconds(uint64_t frame) const { return double(frame) * double(periodNs_) * 1e-9; }

private:
    int64_t periodNs_;
    int64_t originNs_ = 0;
};

}  // namespace posesynth::core
