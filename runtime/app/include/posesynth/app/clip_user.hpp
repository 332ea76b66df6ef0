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
};

class ClipUser {
public:
    static core::Result<ClipUser> load(const std::string& path, const ClipUserOptions& options);
    // The recording an experiment's user replays: a source = "clip" user's clip with its
    // placement, or a headset user's .bvh headless_motion as it is (what the simulated headset
    // shows). Null when the user has neither.
    static std::optional<core::Result<ClipUser>> forUser(const config::UserSpec& user);

    // The devices at experiment time `t` seconds (rig.sampleTime = t). Allocates nothing.
    void sample(double t, core::Rig& rig);

    const avatars::PreparedClip& clip() const { return clip_; }
    double durationSeconds() const { return double(clip_.frameCount) * clip_.frameTime; }
    // One line for logs: clip name, frames, points, units.
    std::string describe() const;

private:
    ClipUser() = default;
    avatars::PreparedClip clip_;
    ClipUserOptions options_;
    avatars::FrameScratch scratch_;
    std::vector<core::Transform> bones_;
};

}  // namespace posesynth::app
