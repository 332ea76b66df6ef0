#include "posesynth/app/spectator.hpp"

#include <cmath>

namespace posesynth::app {

SpectatorFollow::SpectatorFollow(const core::Vec3& position, const core::Vec3& target, double smoothingSeconds)
    : position_(position), target_(target), smoothing_(smoothingSeconds > 0.0 ? smoothingSeconds : 0.0) {}

void SpectatorFollow::update(const core::Rig& rig, double t) {
    const core::TrackedPose& head = rig[core::BindPoint::Head];
    const double dt = located_ ? t - lastTime_ : 0.0;
    lastTime_ = t;
    if (!head.positionValid) return;
    const core::Vec3 p = head.pose.position;
    if (!std::isfinite(p.x) || !std::isfinite(p.z)) return;
    const core::Vec3 floorPoint(p.x, 0.0f, p.z);
    if (!located_ || smoothing_ <= 0.0) {
        anchor_ = floorPoint;  // the first fix is taken as it is: no glide in from the origin
        located_ = true;
        return;
    }
    const float alpha = dt > 0.0 ? static_cast<float>(1.0 - std::exp(-dt / smoothing_)) : 0.0f;
    anchor_ += (floorPoint - anchor_) * alpha;
}

}  // namespace posesynth::app
