#include "posesynth/app/clip_user.hpp"

#include "posesynth/ik/full_body.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace posesynth::app {

namespace {

// Degrees about +Y in (-180, 180]: 0 faces +Z, 90 faces +X.
float headingOf(const core::Vec3& forward) {
    const float h = glm::degrees(std::atan2(forward.x, forward.z));
    return h <= -179.995f ? h + 360.0f : h;
}

}  // namespace

core::Result<ClipUser> ClipUser::load(const std::string& path, const ClipUserOptions& options) {
    if (!ik::trackerSetFromPoints(options.points))
        return core::Status::error(path + ": " + std::to_string(options.points) + " tracked points asked for; 3, 4, 5, 6 or 7 are possible");
    avatars::PrepareOptions prepare;
    prepare.skipFrames = options.skipFrames;
    auto prepared = avatars::loadAndPrepare(path, prepare);
    if (!prepared) return core::Status::error(prepared.message());
    if (prepared->frameCount == 0 || !(prepared->frameTime > 0.0))
        return core::Status::error(path + ": the clip has no motion frames");
    ClipUser user;
    user.clip_ = std::move(prepared.value());
    user.options_ = options;
    user.bones_.resize(user.clip_.layout->jointCount());
    user.captured_ = user.startAt(options.startSeconds);
    user.place_ = placement(user.captured_, options);
    return user;
}

StartAnchor ClipUser::startAt(double clipTime) {
    const size_t frame = frameAt(clipTime);
    avatars::groundTruthBones(clip_, frame, scratch_, bones_);
    const auto hips = clip_.layout->findJoint("Hips");
    const core::Transform h = hips ? bones_[*hips] : core::Transform{};
    const core::Vec3 forward = h.rotation * core::Vec3(0.0f, 0.0f, 1.0f);  // rest-aligned: the body faces +Z at rest
    StartAnchor a;
    a.position = {h.position.x, 0.0f, h.position.z};
    a.headingDegrees = headingOf(forward);
    return a;
}

size_t ClipUser::frameAt(double clipTime) const {
    const double duration = durationSeconds();
    if (options_.loop && duration > 0.0) clipTime = std::fmod(std::max(0.0, clipTime), duration);
    return std::min(clip_.frameCount - 1, static_cast<size_t>(std::max(0.0, clipTime) / clip_.frameTime));
}

core::Transform ClipUser::placement(const StartAnchor& captured, const ClipUserOptions& o) {
    const core::Vec3 up{0.0f, 1.0f, 0.0f};
    if (!o.startPosition && !o.startHeadingDegrees) return {o.offset, glm::angleAxis(glm::radians(o.yawDegrees), up)};
    const core::Vec3 target = o.startPosition.value_or(captured.position);
    const float turn = o.startHeadingDegrees ? *o.startHeadingDegrees - captured.headingDegrees : 0.0f;
    const core::Transform toOrigin{-captured.position, core::kIdentityQuat};
    const core::Transform turnAndPlace{target, glm::angleAxis(glm::radians(turn), up)};
    return turnAndPlace * toOrigin;
}

StartAnchor ClipUser::start() const {
    StartAnchor a;
    a.position = core::transformPoint(place_, captured_.position);
    const core::Vec3 forward = place_.rotation * core::Vec3(std::sin(glm::radians(captured_.headingDegrees)), 0.0f,
                                                            std::cos(glm::radians(captured_.headingDegrees)));
    a.headingDegrees = headingOf(forward);
    return a;
}

void ClipUser::sample(double t, core::Rig& rig) {
    avatars::groundTruthBones(clip_, frameAt(t + options_.startSeconds), scratch_, bones_);
    if (place_.position != core::Vec3(0.0f) || place_.rotation != core::kIdentityQuat)
        for (core::Transform& b : bones_) b = place_ * b;
    ik::devicesFromBones(*clip_.layout, bones_, ik::DeviceOffsets{}, ik::trackerSetFromPoints(options_.points).value_or(ik::TrackerSet::ThreePoint), t, rig);
}

std::optional<core::Result<ClipUser>> ClipUser::forUser(const config::UserSpec& u) {
    if (u.source == config::UserSpec::Source::Clip) return load(u.clip, optionsFor(u));
    if (u.source == config::UserSpec::Source::Headset && std::filesystem::path(u.headlessMotion).extension() == ".bvh")
        return load(u.headlessMotion, ClipUserOptions{});
    return std::nullopt;
}

ClipUserOptions ClipUser::optionsFor(const config::UserSpec& u) {
    ClipUserOptions o;
    o.points = u.points;
    o.loop = u.loop;
    o.startSeconds = u.startSeconds;
    o.offset = u.offset;
    o.yawDegrees = u.yawDegrees;
    o.startPosition = u.position;
    o.startHeadingDegrees = u.headingDegrees;
    o.skipFrames = u.skipFrames;
    return o;
}

std::string ClipUser::describe() const {
    std::string skipped;
    if (clip_.skippedFrames > 0)
        skipped = "; first " + std::to_string(clip_.skippedFrames) + " frame(s) skipped: " + clip_.skippedWhy;
    return clip_.name + " (" + std::to_string(clip_.frameCount) + " frames, " + std::to_string(options_.points) +
           "-point; " + clip_.units.how + skipped + ")";
}

}  // namespace posesynth::app
