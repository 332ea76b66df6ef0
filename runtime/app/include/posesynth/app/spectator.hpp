#pragma once
// The spectator camera of `[scene] spectator_follow = "A"`: it keeps the configured position and
// target as offsets from user A's anchor, so that a user who stands elsewhere in the room (another
// runtime's origin, a recording with an offset) stays in view instead of the camera ending up
// inside the body.
//
// The anchor is the floor point below the user's head (the rig's HMD with y = 0), not the body
// Pose of an ik converter: every tracked user has an HMD, whatever converters the experiment uses.
// The offsets are in world axes, not turned with the head, so the camera does not swing whenever
// the user looks around; it follows the anchor with a short exponential smoothing (head bob and
// tracking jitter do not shake the view). Until the HMD is first located the camera is where the
// file puts it (anchor at the origin); while it is lost the last anchor is kept.
#include "posesynth/core/math.hpp"
#include "posesynth/core/rig.hpp"

namespace posesynth::app {

class SpectatorFollow {
public:
    // position/target: [scene] spectator_position / spectator_target; smoothing: the time constant
    // in seconds (0: no smoothing).
    SpectatorFollow(const core::Vec3& position, const core::Vec3& target, double smoothingSeconds = 0.2);

    // Advances to time `t` (seconds, any monotonic clock) with the followed user's rig. No allocation.
    void update(const core::Rig& rig, double t);

    const core::Vec3& anchor() const { return anchor_; }
    core::Vec3 position() const { return anchor_ + position_; }
    core::Vec3 target() const { return anchor_ + target_; }

private:
    core::Vec3 position_, target_;
    double smoothing_;
    core::Vec3 anchor_{0.0f};
    bool located_ = false;
    double lastTime_ = 0.0;
};

// The scene mirror of `[scene] mirror = { follow = "A", center = ..., normal = ... }`: its centre
// keeps the configured offset from user A's anchor (the same anchor and smoothing as the spectator
// camera's), its normal (the side it shows) stays as configured, so it stays in front of the user
// at its configured distance and heading wherever the runtime or a recording puts them. It does
// not turn with the user's head.
class MirrorFollow {
public:
    explicit MirrorFollow(const core::Vec3& center, double smoothingSeconds = 0.2)
        : anchor_(center, center, smoothingSeconds) {}
    void update(const core::Rig& rig, double t) { anchor_.update(rig, t); }
    core::Vec3 center() const { return anchor_.position(); }
    const core::Vec3& anchor() const { return anchor_.anchor(); }

private:
    SpectatorFollow anchor_;
};

}  // namespace posesynth::app
