#include "posesynth/app/clip_user.hpp"

#include "posesynth/ik/full_body.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace posesynth::app {

core::Result<ClipUser> ClipUser::load(const std::string& path, const ClipUserOptions& options) {
    if (!ik::trackerSetFromPoints(options.points))
        return core::Status::error(path + ": " + std::to_string(options.points) + " tracked points asked for; 3, 4, 5, 6 or 7 are possible");
    auto prepared = avatars::loadAndPrepare(path);
    if (!prepared) return core::Status::error(prepared.message());
    if (prepared->frameCount == 0 || !(prepared->frameTime > 0.0))
        return core::Status::error(path + ": the clip has no motion frames");
    ClipUser user;
    user.clip_ = std::move(prepared.value());
    user.options_ = options;
    user.bones_.resize(user.clip_.layout->jointCount());
    return user;
}

void ClipUser::sample(double t, core::Rig& rig) {
    double clipTime = t + options_.startSeconds;
    const double duration = durationSeconds();
    if (options_.loop && duration > 0.0) clipTime = std::fmod(std::max(0.0, clipTime), duration);
    const size_t frame = std::min(clip_.frameCount - 1, static_cast<size_t>(std::max(0.0, clipTime) / clip_.frameTime));
    avatars::groundTruthBones(clip_, frame, scratch_, bones_);
    if (options_.yawDegrees != 0.0f || options_.offset != core::Vec3(0.0f)) {
        const core::Transform place{options_.offset,
                                    glm::angleAxis(glm::radians(options_.yawDegrees), core::Vec3(0.0f, 1.0f, 0.0f))};
        for (core::Transform& b : bones_) b = place * b;
    }
    ik::devicesFromBones(*clip_.layout, bones_, ik::DeviceOffsets{}, ik::trackerSetFromPoints(options_.points).value_or(ik::TrackerSet::ThreePoint), t, rig);
}

std::optional<core::Result<ClipUser>> ClipUser::forUser(const config::UserSpec& u) {
    if (u.source == config::UserSpec::Source::Clip)
        return load(u.clip, {u.points, u.loop, u.startSeconds, u.offset, u.yawDegrees});
    if (u.source == config::UserSpec::Source::Headset && std::filesystem::path(u.headlessMotion).extension() == ".bvh")
        return load(u.headlessMotion, ClipUserOptions{});
    return std::nullopt;
}

std::string ClipUser::describe() const {
    return clip_.name + " (" + std::to_string(clip_.frameCount) + " frames, " + std::to_string(options_.points) +
           "-point; " + clip_.units.how + ")";
}

}  // namespace posesynth::app
