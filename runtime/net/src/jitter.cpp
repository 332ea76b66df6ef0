#include "posesynth/net/jitter.hpp"

#include <algorithm>
#include <cmath>

namespace posesynth::net {

JitterEstimator::JitterEstimator(double intervalMs, JitterBufferBounds bounds)
    : intervalMs_(intervalMs), bounds_(bounds) {}

void JitterEstimator::arrival(int64_t arrivalNs, int64_t sendNs) {
    if (have_ && sendNs <= lastSendNs_) return;  // late or repeated: not a new interval
    if (have_) {
        const double d = std::abs(double(arrivalNs - lastArrivalNs_) - double(sendNs - lastSendNs_));
        deviationNs_ += (d - deviationNs_) / 16.0;
    }
    have_ = true;
    lastArrivalNs_ = arrivalNs;
    lastSendNs_ = sendNs;
}

void JitterEstimator::reset() {
    deviationNs_ = 0.0;
    have_ = false;
}

double JitterEstimator::minDepthMs() const {
    return std::min(bounds_.minIntervals * intervalMs_, bounds_.maxMs);
}
double JitterEstimator::maxDepthMs() const {
    return bounds_.maxMs;
}

double JitterEstimator::depthMs() const {
    return std::clamp(intervalMs_ + bounds_.k * deviationMs(), minDepthMs(), maxDepthMs());
}

void RigBufferEstimator::arrival(int64_t arrivalNs, int64_t sampleNs) {
    const double transit = double(arrivalNs - sampleNs);
    if (!have_) {
        transitNs_ = transit;
    } else {
        deviationNs_ += (std::abs(transit - lastTransitNs_) - deviationNs_) / 16.0;
        transitNs_ += (transit - transitNs_) / 16.0;
    }
    have_ = true;
    lastTransitNs_ = transit;
}

void RigBufferEstimator::reset() {
    have_ = false;
    transitNs_ = deviationNs_ = lastTransitNs_ = 0.0;
}

double RigBufferEstimator::holdMs() const {
    return std::clamp(bounds_.k * deviationMs(), 0.0, bounds_.maxMs);
}

double RigBufferEstimator::depthMs() const {
    return transitMs() + holdMs();
}

}  // namespace posesynth::net
