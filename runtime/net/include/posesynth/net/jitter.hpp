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

}  // namespace posesynth::net
