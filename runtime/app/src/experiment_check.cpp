#include "posesynth/app/experiment_check.hpp"

#include "posesynth/app/clip_user.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/core/file_read.hpp"
#include "posesynth/recording/recording.hpp"
#include "posesynth/xr/binds.hpp"

#include "motion.hpp"  // xr/sim: the motion file reader the simulated runtime uses

#include <cctype>
#include <filesystem>

namespace posesynth::app {

std::string avatarFallbackMessage(const std::string& loadError, const std::string& pose) {
    return loadError + "; the avatar of Pose '" + pose + "' falls back to the mannequin";
}

namespace {

using config::Diagnostic;

void add(std::vector<Diagnostic>& out, Diagnostic::Severity severity, const config::SourceLocation& where,
         std::string message, std::string hint = {}) {
    out.push_back({severity, where, std::move(message), std::move(hint)});
}

std::string lowerExtension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

// A scripted motion file is read as the simulated runtime will read it; its diagnostics (at its
// own lines) come with one at the headless_motion field that names it.
void checkMotionFile(const std::string& text, const config::UserSpec& u, const std::string& who,
                     std::vector<Diagnostic>& out) {
    config::Diagnostics motion;
    if (xrsim::MotionSource::parseToml(text, u.headlessMotion, motion)) return;
    add(out, Diagnostic::Severity::Error, u.headlessMotionWhere,
        who + ": headless_motion: " + std::to_string(motion.errorCount()) + " error(s) in " + u.headlessMotion,
        "the simulated runtime would not start with it; each error is listed at its line of the motion file");
    out.insert(out.end(), motion.all().begin(), motion.all().end());
}

void checkUsers(const config::Experiment& e, std::vector<Diagnostic>& out) {
    constexpr auto kError = Diagnostic::Severity::Error;
    for (const config::UserSpec& u : e.users) {
        const std::string who = "user '" + u.name + "'";
        if (u.source == config::UserSpec::Source::Clip && !u.clip.empty()) {
            auto clip = ClipUser::load(u.clip, {u.points, u.loop, u.startSeconds, u.offset, u.yawDegrees});
            if (!clip)
                add(out, kError, u.clipWhere, who + ": clip: " + clip.message(),
                    "clip = \"a BVH file\", relative to the experiment file");
        }
        if (u.source == config::UserSpec::Source::Headset && !u.headlessMotion.empty()) {
            // What the simulated runtime loads in headless runs: a BVH clip, a scripted .toml or a
            // session recording's user (DIR or DIR#USER).
            const std::string ext = lowerExtension(u.headlessMotion);
            if (recording::namesRecording(u.headlessMotion)) {
                const recording::RecordingRef ref = recording::parseRecordingRef(u.headlessMotion);
                auto rec = recording::readRecording(ref.dir);
                auto user = rec ? recording::chooseUser(rec.value(), ref.user) : core::Result<size_t>(rec.status());
                if (!user) add(out, kError, u.headlessMotionWhere, who + ": headless_motion: " + user.message());
            } else if (ext == ".bvh") {
                auto clip = ClipUser::load(u.headlessMotion, ClipUserOptions{});
                if (!clip) add(out, kError, u.headlessMotionWhere, who + ": headless_motion: " + clip.message());
            } else if (ext == ".toml") {
                auto text = core::readFileBounded(u.headlessMotion, core::kMaxExperimentBytes, "motion file");
                if (!text)
                    add(out, kError, u.headlessMotionWhere, who + ": headless_motion: " + text.message());
                else if (text.value().empty())
                    add(out, kError, u.headlessMotionWhere,
                        who + ": headless_motion: " + u.headlessMotion + ": empty file");
                else
                    checkMotionFile(text.value(), u, who, out);
            } else {
                add(out, kError, u.headlessMotionWhere,
                    who + ": headless_motion: " + u.headlessMotion +
                        ": unknown motion file type (expected .toml or .bvh, or a recording folder)");
            }
        }
    }
}

void checkAvatars(const config::Experiment& e, std::vector<Diagnostic>& out) {
    constexpr auto kWarning = Diagnostic::Severity::Warning;
    for (const config::AvatarSpec& spec : e.avatars) {
        if (spec.model == "mannequin" || spec.modelPath.empty()) continue;
        const auto pose = e.graph.findPose(spec.pose);
        if (!pose) continue;
        avatars::LoadOptions lo;
        lo.layout = e.graph.pose(*pose).layout;
        for (const auto& [joint, node] : spec.boneMap) lo.jointOverrides[joint] = node;
        auto model = avatars::loadAvatar(spec.modelPath, lo);
        if (!model) {
            // A bone_map entry the model cannot honour is reported where that entry is written.
            config::SourceLocation where = spec.modelWhere;
            for (const auto& [joint, at] : spec.boneMapWhere)
                if (model.message().find("joint override '" + joint + "'") != std::string::npos) where = at;
            add(out, kWarning, where, avatarFallbackMessage(model.message(), spec.pose),
                "run uses the mannequin instead; fix the model or its bone_map");
            continue;
        }
        for (const std::string& w : model->warnings)
            add(out, kWarning, spec.modelWhere, "avatar of Pose '" + spec.pose + "': " + w);
    }
}

void checkTrackerRoles(const config::Experiment& e, std::vector<Diagnostic>& out) {
    std::string roles;
    for (size_t r = 0; r < xr::kTrackerRoleCount; ++r)
        roles += std::string(r ? ", " : "") + std::string(xr::trackerRoleName(static_cast<xr::TrackerRole>(r)));
    for (const auto& [role, bind] : e.xr.trackerBinds) {
        if (xr::trackerRoleFromName(role)) continue;
        const auto at = e.xr.trackerBindWhere.find(role);
        add(out, Diagnostic::Severity::Error, at != e.xr.trackerBindWhere.end() ? at->second : e.xr.trackerBindsWhere,
            "[xr] tracker_binds: unknown tracker role '" + role + "'", "roles: " + roles);
    }
}

}  // namespace

std::vector<Diagnostic> checkReferencedFiles(const config::Experiment& experiment) {
    std::vector<Diagnostic> out;
    checkUsers(experiment, out);
    checkAvatars(experiment, out);
    checkTrackerRoles(experiment, out);
    return out;
}

}  // namespace posesynth::app
