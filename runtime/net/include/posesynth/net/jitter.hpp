#pragma once
// The client's jitter buffer depth (docs/network.md, "Jitter buffer"): how far behind the
// server's clock a client shows the frames it receives. It follows the measured jitter of the
// frames' arrivals: depth = one send interval + k x the mean deviation of the inter-arrival
// times from the send intervals (RFC 3550's estimator: each new deviation moves the mean by
// 1/16 of the difference), within [min, max]. Pure: arrival and send times are given, so the
// estimator is deterministic and tested with synthetic times.
#include <cstdint>

namespace posesynth::net {

struct JitterBufferBounds {
    double k = 3.0;             // deviations added to the interval
    double minIntervals = 1.0;  // the least depth, in send intervals
    double maxMs = 150.0;       // the most depth
};

class JitterEstimator {
public:
    explicit JitterEstimator(double intervalMs = 1000.0 / 90.0, JitterBufferBounds bounds = {});
    // A frame sent at `sendNs` (the sender's clock) arrived at `arrivalNs` (the receiver's). Only
    // frames newer than every earlier one count (a late, reordered frame is no new interval).
    void arrival(int64_t arrivalNs, int64_t sendNs);
    void setInterval(double intervalMs) { intervalMs_ = intervalMs; }
    void reset();

    double deviationMs() const { return deviationNs_ * 1e-6; }
    double intervalMs() const { return intervalMs_; }
    double minDepthMs() const;
    double maxDepthMs() const;
    double depthMs() const;
    const JitterBufferBounds& bounds() const { return bounds_; }

private:
    double intervalMs_;
    JitterBufferBounds bounds_;
    double deviationNs_ = 0.0;
    bool have_ = false;
    int64_t lastArrivalNs_ = 0;
    int64_t lastSendNs_ = 0;
};

// The rig buffer of a local self view (docs/network.md, "Self view"): a partner's rigs, forwarded
// by the server as they arrive, are used without interpolation, each frame the newest one sampled
// at least `depth` before the frame (on the server's clock). No send interval is held back, only
// what the link needs: depth = the rigs' mean transit (arrival - sample: the trips through the
// server and the clock estimate's error; each arrival moves it by 1/16) + k x the mean deviation
// of successive transits (RFC 3550, as JitterEstimator, over the rigs in arrival order, reordered
// ones included), that hold within [0, maxMs]. k = 1.5: the mean + 1.5 mean deviations is about
// the 95th percentile of the transit for uniform or normal jitter (the mean deviation of two
// draws is a third of a uniform's width, 1.13 sigma of a normal). On a clean link the hold is ~0:
// the newest rig that has arrived. Pure, like JitterEstimator.
struct RigBufferBounds {
    double k = 1.5;        // mean deviations held on top of the mean transit
    double maxMs = 150.0;  // the most hold
};

class RigBufferEstimator {
public:
    explicit RigBufferEstimator(RigBufferBounds bounds = {}) : bounds_(bounds) {}
    // A rig sampled at `sampleNs` arrived at `arrivalNs` (both on one clock). Every arrival counts,
    // a late (reordered) one too: its transit is the link's. Pass each rig once (ClientRelay drops
    // a copy of a rig it holds).
    void arrival(int64_t arrivalNs, int64_t sampleNs);
    void reset();

    bool measured() const { return have_; }
    double transitMs() const { return transitNs_ * 1e-6; }
    double deviationMs() const { return deviationNs_ * 1e-6; }
    double holdMs() const;   // k x deviation, within [0, maxMs]
    double depthMs() const;  // transit + hold: how old (sample -> now) a rig must be to be used
    const RigBufferBounds& bounds() const { return bounds_; }

private:
    RigBufferBounds bounds_;
    bool have_ = false;
    double transitNs_ = 0.0;
    double deviationNs_ = 0.0;
    double lastTransitNs_ = 0.0;
};

}  // namespace posesynth::net
