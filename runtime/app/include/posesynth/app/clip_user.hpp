#pragma once
// A user whose rig is replayed from a motion-capture clip (BVH): the devices the performer would
// have worn (HMD, grips; with 4 to 7 points also waist, foot and chest trackers: ik::trackerSetFromPoints), placed by an offset and a yaw. Used
// by `posesynth evaluate --rig` and by [users.NAME] source = "clip" in `posesynth run`.
#include "posesynth/avatars/bvh_humanoid.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/rig.hpp"
#include "posesynth/core/result.hpp"

#include <optional>
#include <string>
#include <vector>

namespace posesynth::app {

struct ClipUserOptions {
    int points = 3;             // 3 (HMD, grips), 4 (+ waist), 5 (+ feet), 6 (+ waist and feet) or 7 (+ chest)
    bool loop = true;           // wrap at the clip's end (else hold its last frame)
    double startSeconds = 0.0;  // clip time at experiment time 0
    core::Vec3 offset{0.0f};    // where the performer stands, added after the yaw
    float yawDegrees = 0.0f;    // about +Y, around the world origin
    // Placement of the start (replaces offset and yaw when either is set): the start's floor
    // point (below the hips at startSeconds) goes to startPosition, its heading to
    // startHeadingDegrees (0 faces +Z, 90 faces +X); an unset one keeps the captured value.
    std::optional<core::Vec3> startPosition = std::nullopt;
    std::optional<float> startHeadingDegrees = std::nullopt;
    int skipFrames = -1;  // avatars::PrepareOptions::skipFrames: -1 detects a rest-pose first frame
};

// Where a clip user starts: the floor point below the hips and the hips' heading (degrees about
// +Y, 0 = facing +Z, 90 = facing +X), at clip time startSeconds.
struct StartAnchor {
    core::Vec3 position{0.0f};
    float headingDegrees = 0.0f;
};

class ClipUser {
public:
    static core::Result<ClipUser> load(const std::string& path, const ClipUserOptions& options);
    // The recording an experiment's user replays: a source = "clip" user's clip with its
    // placement, or a headset user's .bvh headless_motion as it is (what the simulated headset
    // shows). Null when the user has neither.
    static std::optional<core::Result<ClipUser>> forUser(const config::UserSpec& user);
    // A clip user's options from its [users.NAME] table (its placement included; align_to must
    // have been resolved into position and heading: resolveUserPlacements).
    static ClipUserOptions optionsFor(const config::UserSpec& user);

    // The devices at experiment time `t` seconds (rig.sampleTime = t). Allocates nothing.
    void sample(double t, core::Rig& rig);

    const avatars::PreparedClip& clip() const { return clip_; }
    double durationSeconds() const { return double(clip_.frameCount) * clip_.frameTime; }
    // One line for logs: clip name, frames, points, units, skipped frames.
    std::string describe() const;
    // The start as captured (the clip's own frame) and as placed in the experiment's world.
    const StartAnchor& capturedStart() const { return captured_; }
    StartAnchor start() const;

private:
    ClipUser() = default;
    StartAnchor startAt(double clipTime);
    size_t frameAt(double clipTime) const;
    static core::Transform placement(const StartAnchor& captured, const ClipUserOptions& options);

    StartAnchor captured_;
    core::Transform place_;  // world from clip: offset/yaw, or the start's placement
    avatars::PreparedClip clip_;
    ClipUserOptions options_;
    avatars::FrameScratch scratch_;
    std::vector<core::Transform> bones_;
};

}  // namespace posesynth::app
