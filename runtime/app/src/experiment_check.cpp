#include "posesynth/app/experiment_check.hpp"
#include "posesynth/app/session_parts.hpp"

#include "posesynth/app/avatar_options.hpp"
#include "posesynth/app/clip_user.hpp"
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/config/plugin.hpp"
#include "posesynth/core/file_read.hpp"
#include "posesynth/recording/recording.hpp"
#include "posesynth/xr/binds.hpp"

#include "posesynth/xrsim/motion_check.hpp"  // the motion file reader the simulated runtime uses

#include <algorithm>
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
    if (xrsim::checkMotionToml(text, u.headlessMotion, motion)) return;
    add(out, Diagnostic::Severity::Error, u.headlessMotionWhere,
        who + ": headless_motion: " + std::to_string(motion.errorCount()) + " error(s) in " + u.headlessMotion,
        "the simulated runtime would not start with it; each error is listed at its line of the motion file");
    out.insert(out.end(), motion.all().begin(), motion.all().end());
}

void checkUsers(const config::Experiment& e, std::vector<Diagnostic>& out) {
    // (a remote user's headless_motion is its client's: `join` reads it there)
    constexpr auto kError = Diagnostic::Severity::Error;
    for (const config::UserSpec& u : e.users) {
        const std::string who = "user '" + u.name + "'";
        if (u.source == config::UserSpec::Source::Clip && !u.clip.empty()) {
            auto clip = ClipUser::load(u.clip, ClipUser::optionsFor(u));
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

// The keys of every user whose kind a plugin added, by the kind's own check (PluginRigSourceCheck):
// each problem at the line of the key it names (the user's table for none), so a bad value is
// refused here, not when the session starts. Pure and cheap: every command but join runs it.
void checkRigSourceKeys(const config::Experiment& e, std::vector<Diagnostic>& out) {
    for (const config::UserSpec& u : e.users) {
        if (u.source != config::UserSpec::Source::Registered) continue;
        const config::PluginRigSource* plugin = config::pluginRigSource(u.kindName());
        if (!plugin || !plugin->check) continue;
        for (const config::RigSourceKeyError& k : plugin->check(u)) {
            const auto at = u.sourceOptionsWhere.find(k.key);
            add(out, Diagnostic::Severity::Error, at != u.sourceOptionsWhere.end() ? at->second : u.where,
                "user '" + u.name + "': " + k.message,
                "source = \"" + plugin->kind.name + "\" is a rig source kind of plugin " + plugin->origin);
        }
    }
}

void checkAvatars(const config::Experiment& e, std::vector<Diagnostic>& out) {
    constexpr auto kWarning = Diagnostic::Severity::Warning;
    for (const config::AvatarSpec& spec : e.avatars) {
        if (spec.model == "mannequin" || spec.modelPath.empty()) continue;
        const auto pose = e.graph.findPose(spec.pose);
        if (!pose) continue;
        auto model = avatars::loadAvatar(spec.modelPath, avatarLoadOptions(spec, e.graph.pose(*pose).layout));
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

struct Skips {
    bool avatarModels = false;
    bool userFiles = false;  // clips and headless_motion
    bool trackerRoles = false;
    bool checkedLater = false;  // the command checks the skipped part itself where it uses it: no note
};

Skips skipsOf(ExperimentCommand command) {
    switch (command) {
        case ExperimentCommand::Run:
            return {true, false, false, true};
        case ExperimentCommand::Evaluate:
            return {true, false, false};
        case ExperimentCommand::Replay:
            return {false, true, false};
        case ExperimentCommand::Join:
            return {false, true, true};
        default:
            return {};
    }
}

bool hasAvatarModels(const config::Experiment& e) {
    return std::any_of(e.avatars.begin(), e.avatars.end(),
                       [](const config::AvatarSpec& a) { return a.model != "mannequin"; });
}

bool hasUserFiles(const config::Experiment& e) {
    return std::any_of(e.users.begin(), e.users.end(),
                       [](const config::UserSpec& u) { return !u.clip.empty() || !u.headlessMotion.empty(); });
}

void sortByPlace(std::vector<Diagnostic>& diagnostics) {
    std::stable_sort(diagnostics.begin(), diagnostics.end(), [](const Diagnostic& a, const Diagnostic& b) {
        return std::pair(a.where.line, a.where.column) < std::pair(b.where.line, b.where.column);
    });
}

config::LoadResult checked(ExperimentCommand command, config::LoadResult loaded, std::ostream& notes) {
    if (!loaded.ok()) return loaded;
    for (Diagnostic& d : checkExperimentFor(command, *loaded.experiment, notes))
        loaded.diagnostics.push_back(std::move(d));
    sortByPlace(loaded.diagnostics);
    if (std::any_of(loaded.diagnostics.begin(), loaded.diagnostics.end(),
                    [](const Diagnostic& d) { return d.severity == Diagnostic::Severity::Error; }))
        loaded.experiment.reset();
    return loaded;
}

}  // namespace

const char* commandName(ExperimentCommand command) {
    switch (command) {
        case ExperimentCommand::Run:
            return "run";
        case ExperimentCommand::Evaluate:
            return "evaluate";
        case ExperimentCommand::Validate:
            return "validate";
        case ExperimentCommand::Serve:
            return "serve";
        case ExperimentCommand::Join:
            return "join";
        case ExperimentCommand::Replay:
            return "replay";
    }
    return "?";
}

std::string skippedChecks(ExperimentCommand command) {
    switch (command) {
        case ExperimentCommand::Run:
            return "avatar models up front (run loads each when it sets up the scene and reports a fallback to the "
                   "mannequin there)";
        case ExperimentCommand::Evaluate:
            return "avatar models (evaluate draws nothing; a model that run cannot load only falls back to the "
                   "mannequin)";
        case ExperimentCommand::Replay:
            return "user clips and headless_motion (replay takes the rigs from the recording)";
        case ExperimentCommand::Join:
            return "user clips, headless_motion and [xr] tracker roles (the server's: the bundle holds the scene)";
        default:
            return {};
    }
}

std::vector<Diagnostic> checkExperimentFor(ExperimentCommand command, config::Experiment& experiment,
                                           std::ostream& notes) {
    const Skips skip = skipsOf(command);
    std::vector<Diagnostic> out;
    if (command != ExperimentCommand::Join) checkRigSourceKeys(experiment, out);  // (join: the server's)
    if (!skip.userFiles) checkUsers(experiment, out);
    if (!skip.avatarModels) checkAvatars(experiment, out);
    if (!skip.trackerRoles) checkTrackerRoles(experiment, out);
    const bool skipsSomething = (skip.avatarModels && hasAvatarModels(experiment)) ||
                                (skip.userFiles && hasUserFiles(experiment)) ||
                                (skip.trackerRoles && !experiment.xr.trackerBinds.empty());
    if (skipsSomething && !skip.checkedLater)
        notes << commandName(command) << ": not checked: " << skippedChecks(command)
              << "; posesynth validate checks them\n";
    const bool usable = std::none_of(out.begin(), out.end(),
                                     [](const Diagnostic& d) { return d.severity == Diagnostic::Severity::Error; });
    if (!skip.userFiles && usable) resolveUserPlacements(experiment, out);
    return out;
}

config::LoadResult loadExperimentFor(ExperimentCommand command, const std::string& path, std::ostream& notes) {
    RigSourceRegistry::registerKinds();  // the app's rig source kinds, before the file names one
    return checked(command, config::loadExperimentFile(path), notes);
}

config::LoadResult loadExperimentTextFor(ExperimentCommand command, std::string_view text,
                                         const std::string& sourceName, std::ostream& notes) {
    RigSourceRegistry::registerKinds();
    return checked(command, config::loadExperimentString(text, sourceName), notes);
}

size_t printDiagnostics(const std::vector<Diagnostic>& diagnostics, std::ostream& err) {
    size_t errors = 0;
    for (const Diagnostic& d : diagnostics) {
        err << d.format() << '\n';
        errors += d.severity == Diagnostic::Severity::Error ? 1 : 0;
    }
    return errors;
}

bool checkJoinedScene(config::Experiment& scene, std::ostream& err) {
    const size_t errors = printDiagnostics(checkExperimentFor(ExperimentCommand::Join, scene, err), err);
    if (errors > 0) err << "join: the scene from the server has " << errors << " error(s); not joined\n";
    return errors == 0;
}

std::vector<Diagnostic> checkReferencedFiles(const config::Experiment& experiment) {
    std::vector<Diagnostic> out;
    checkRigSourceKeys(experiment, out);
    checkUsers(experiment, out);
    checkAvatars(experiment, out);
    checkTrackerRoles(experiment, out);
    return out;
}

}  // namespace posesynth::app
