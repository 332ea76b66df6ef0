#include "recorded_motion.hpp"

#include "motion.hpp"
#include "posesynth/recording/recording.hpp"

#include <filesystem>
#include <optional>

namespace posesynth::xrsim {

namespace {

// Each recorded sample is held for 1 µs either side of its time: a run that samples at the
// recorded times (fixed steps at the recorded rate) gets the recorded values exactly, whatever
// rounding its own clock has; between samples (another clock) the motion is interpolated.
constexpr double kHold = 1e-6;
// Before the first frame the head stands at the floor origin facing -Z, so that LOCAL and
// LOCAL_FLOOR (the head at the instance's start) coincide with STAGE, which is the recording's
// floor-level frame: the rig poses come back in the frame they were recorded in.
constexpr double kPreRoll = 1e-3;

std::optional<core::BindPoint> deviceOfBind(core::BindPoint b) {
    if (core::bodySite(b).hasOwnDevice()) return b;
    return std::nullopt;  // the aims have no device: the runtime derives them from the grips
}

}  // namespace

bool isRecordedMotion(const std::string& motion) {
    return recording::namesRecording(motion);
}

core::Result<MotionSource> MotionSource::loadRecording(const std::string& motion) {
    const recording::RecordingRef ref = recording::parseRecordingRef(motion);
    auto read = recording::readRecording(ref.dir);
    if (!read) return core::Result<MotionSource>::failure(read.message());
    const recording::Recording& rec = read.value();
    auto user = recording::chooseUser(rec, ref.user);
    if (!user) return core::Result<MotionSource>::failure(user.message());
    const size_t u = user.value();

    std::array<std::optional<core::BindPoint>, core::kBindPointCount> deviceOf{};
    for (size_t b = 1; b < core::kBindPointCount; ++b) deviceOf[b] = deviceOfBind(static_cast<core::BindPoint>(b));
    // The trackers the user had (the others stay absent, as a scripted file without them).
    std::array<bool, core::kBindPointCount> seen{};
    for (const core::BodySite& site : core::kBodySites)
        seen[static_cast<size_t>(site.point)] = site.hasOwnDevice() && !site.isTracker();
    for (const recording::RecordedRig& r : rec.rigs)
        for (size_t b = 1; r.user == u && b < core::kBindPointCount; ++b)
            if (const auto d = deviceOf[b])
                seen[static_cast<size_t>(*d)] = seen[static_cast<size_t>(*d)] || r.sample.rig.points[b].tracked ||
                                                r.sample.rig.points[b].positionValid;
    std::array<std::vector<PoseKey>, core::kBindPointCount> tracks;
    std::array<std::vector<InputKey>, 2> inputs;
    std::array<std::vector<CurlKey>, 2> hands;
    double origin = 0.0;
    bool first = true;
    size_t fi = 0;
    for (const recording::RecordedRig& r : rec.rigs) {
        if (r.user != u) continue;
        while (fi < rec.frames.size() && rec.frames[fi].frame < r.frame) ++fi;
        if (fi == rec.frames.size()) break;
        if (rec.frames[fi].frame != r.frame) continue;
        if (first) origin = rec.frames[fi].timeSeconds;
        const double t = rec.frames[fi].timeSeconds - origin;
        const core::Rig& rig = r.sample.rig;
        for (size_t b = 1; b < core::kBindPointCount; ++b) {
            const auto d = deviceOf[b];
            if (!d || !seen[static_cast<size_t>(*d)]) continue;
            const core::TrackedPose& p = rig.points[b];
            auto& keys = tracks[static_cast<size_t>(*d)];
            if (first && *d == core::BindPoint::Head)
                keys.push_back({t - kPreRoll, {{0.0f, p.pose.position.y, 0.0f}, core::kIdentityQuat}, true});
            keys.push_back({t - kHold, p.pose, p.tracked});
            keys.push_back({t + kHold, p.pose, p.tracked});
        }
        for (int h = 0; h < 2; ++h) {
            const core::ControllerInput& c = rig.controllers[size_t(h)];
            InputSample in;
            in.trigger = c.trigger;
            in.squeeze = c.grip;
            in.thumbstickX = c.thumbstickX;
            in.thumbstickY = c.thumbstickY;
            // The primary/secondary buttons of either hand, whichever names the profile gives them.
            in.a = in.x = c.primaryButton;
            in.b = in.y = c.secondaryButton;
            inputs[size_t(h)].push_back({t - kHold, in});
            inputs[size_t(h)].push_back({t + kHold, in});
            const core::HandJoints& hand = rig.hands[size_t(h)];
            if (!hand.valid) continue;
            // The runtime's scripted hands are joint positions in the grip frame.
            const core::Transform toGrip =
                core::inverse(rig[h == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand].pose);
            CurlKey k;
            for (size_t j = 0; j < kHandJointCount; ++j) k.joints[j] = (toGrip * hand.joints[j]).position;
            k.t = t - kHold;
            hands[size_t(h)].push_back(k);
            k.t = t + kHold;
            hands[size_t(h)].push_back(k);
        }
        first = false;
    }
    if (first)
        return core::Result<MotionSource>::failure((std::filesystem::path(ref.dir) / "rigs.csv").string() +
                                                   ": no rig sample of user '" + rec.users[u] + "' in a whole frame");

    MotionSource m;
    for (size_t d = 0; d < core::kBindPointCount; ++d)
        if (seen[d]) m.setTrack(static_cast<core::BindPoint>(d), std::move(tracks[d]));
    for (size_t h = 0; h < 2; ++h) {
        m.inputs_[h] = std::move(inputs[h]);
        m.explicitJoints_[h] = !hands[h].empty();
        m.curls_[h] = std::move(hands[h]);
    }
    m.updateDuration();
    m.description_ = "user " + rec.users[u] + " of the recording " + ref.dir;
    return m;
}

}  // namespace posesynth::xrsim
