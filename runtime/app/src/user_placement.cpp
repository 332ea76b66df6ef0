// Placing clip users (align_to resolved into a start position and heading) and printing where
// every user starts (posesynth validate).
#include "posesynth/app/user_placement.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/experiment_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

namespace posesynth::app {

namespace {

config::UserSpec* findUser(config::Experiment& e, const std::string& name) {
    for (config::UserSpec& u : e.users)
        if (u.name == name) return &u;
    return nullptr;
}

std::string fixed(double v, int decimals) {
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v);
    return buffer;
}

class PlacedSource final : public core::RigSource {
public:
    PlacedSource(std::unique_ptr<core::RigSource> inner, const core::Transform& placement)
        : inner_(std::move(inner)), placement_(placement) {}
    std::string_view kind() const override { return inner_->kind(); }
    std::string describe() const override {
        const float heading = glm::degrees(2.0f * std::atan2(placement_.rotation.y, placement_.rotation.w)) + 180.0f;
        return inner_->describe() + ", its floor space placed at x " + fixed(placement_.position.x, 3) + ", z " +
               fixed(placement_.position.z, 3) + " m, forward heading " + fixed(std::remainder(heading, 360.0f), 1) +
               " deg";
    }
    bool sample(const core::SampleRequest& request, core::RigSample& out) override {
        if (!inner_->sample(request, out)) return false;
        placeRig(placement_, out.rig);
        return true;
    }

private:
    std::unique_ptr<core::RigSource> inner_;
    core::Transform placement_;
};

bool isPlaced(const config::UserSpec& u) {
    return u.source == config::UserSpec::Source::Headset && (u.position || u.headingDegrees);
}

}  // namespace

core::Transform floorPlacement(const config::UserSpec& u) {
    core::Transform t;
    if (!isPlaced(u)) return t;
    if (u.position) t.position = *u.position;
    if (u.headingDegrees)
        t.rotation = glm::angleAxis(glm::radians(*u.headingDegrees - 180.0f), core::Vec3(0.0f, 1.0f, 0.0f));
    return t;
}

core::Transform headsetPlacement(const config::Experiment& e) {
    for (const config::UserSpec& u : e.users)
        if (u.source == config::UserSpec::Source::Headset) return floorPlacement(u);
    return {};
}

void placeRig(const core::Transform& placement, core::Rig& rig) {
    for (core::TrackedPose& p : rig.points) p.pose = placement * p.pose;
    for (core::HandJoints& hand : rig.hands)
        for (core::Transform& j : hand.joints) j = placement * j;
}

std::unique_ptr<core::RigSource> placedSource(const config::UserSpec& u, std::unique_ptr<core::RigSource> source) {
    // Only the live headset: a replay's sources hand back the recorded (already placed) devices.
    if (!source || !isPlaced(u) || source->kind() != "headset") return source;
    return std::make_unique<PlacedSource>(std::move(source), floorPlacement(u));
}

void resolveUserPlacements(config::Experiment& e, std::vector<config::Diagnostic>& out) {
    // Chains (C onto B onto A) resolve in as many passes as they are long; the loader refused cycles.
    std::vector<std::string> pending;
    for (const config::UserSpec& u : e.users)
        if (u.source != config::UserSpec::Source::None && !u.alignTo.empty()) pending.push_back(u.name);
    for (size_t pass = 0; pass <= e.users.size() && !pending.empty(); ++pass) {
        std::vector<std::string> still;
        for (const std::string& name : pending) {
            config::UserSpec& u = *findUser(e, name);
            const config::UserSpec* target = findUser(e, u.alignTo);
            if (!target || target->source != config::UserSpec::Source::Clip) continue;  // the loader reported it
            if (std::find(pending.begin(), pending.end(), target->name) != pending.end() &&
                !(target->position || target->headingDegrees)) {
                still.push_back(name);  // its target is placed in a later pass
                continue;
            }
            auto clip = ClipUser::load(target->clip, ClipUser::optionsFor(*target));
            if (!clip) {
                out.push_back({config::Diagnostic::Severity::Error, u.alignToWhere,
                               "user '" + u.name + "': align_to: user '" + target->name + "': " + clip.message(), ""});
                continue;
            }
            const StartAnchor start = clip->start();
            u.position = start.position;
            u.headingDegrees = start.headingDegrees;
        }
        pending = std::move(still);
    }
}

void describeUserStarts(const config::Experiment& e, std::ostream& out) {
    for (const config::UserSpec& u : e.users) {
        out << "  user " << u.name << ": ";
        const bool remotePlaced = u.source == config::UserSpec::Source::Remote && (u.position || u.headingDegrees);
        if (isPlaced(u) || remotePlaced) {
            const core::Vec3 at = u.position.value_or(core::Vec3(0.0f));
            const float heading = u.headingDegrees ? *u.headingDegrees : 180.0f;
            out << sourceName(u.source) << ", its floor space placed at x " << fixed(at.x, 3) << ", z "
                << fixed(at.z, 3) << " m, forward heading " << fixed(heading, 1) << " deg ("
                << (u.alignTo.empty() ? "placed by position/heading" : "aligned to user " + u.alignTo)
                << (remotePlaced ? "; by its join client, eyes and devices" : "; the participant's eyes move with it")
                << ")\n";
            continue;
        }
        if (u.source != config::UserSpec::Source::Clip) {
            out << u.kindName();
            if (u.source == config::UserSpec::Source::Headset || u.source == config::UserSpec::Source::Remote)
                out << ", starts where the participant stands (the room's frame)";
            out << '\n';
            continue;
        }
        auto clip = ClipUser::load(u.clip, ClipUser::optionsFor(u));
        if (!clip) {
            out << "clip " << u.clip << ": " << clip.message() << '\n';
            continue;
        }
        const StartAnchor start = clip->start();
        out << "clip " << std::filesystem::path(u.clip).filename().string() << " starts at x "
            << fixed(start.position.x, 3) << ", z " << fixed(start.position.z, 3) << " m, heading "
            << fixed(start.headingDegrees, 1) << " deg (";
        if (!u.alignTo.empty())
            out << "aligned to user " << u.alignTo;
        else if (u.position || u.headingDegrees)
            out << "placed by position/heading";
        else if (u.offset != core::Vec3(0.0f) || u.yawDegrees != 0.0f)
            out << "as captured, moved by offset/yaw";
        else
            out << "as captured";
        const StartAnchor& captured = clip->capturedStart();
        out << "; captured at x " << fixed(captured.position.x, 3) << ", z " << fixed(captured.position.z, 3)
            << " m, heading " << fixed(captured.headingDegrees, 1) << " deg";
        if (clip->clip().skippedFrames > 0)
            out << "; first " << clip->clip().skippedFrames << " frame(s) skipped: " << clip->clip().skippedWhy;
        out << ")\n";
    }
}

}  // namespace posesynth::app
