#pragma once
// The one experiment check that every command loads an experiment through (run, evaluate,
// validate, serve, join for the bundle it receives, replay; run's study tools use run's). Beyond
// the experiment file itself it loads every file the experiment refers to the way `posesynth run`
// would (user clips, the headset user's headless_motion, avatar models with their bone_map, scale
// and placement) and checks the [xr] tracker roles, so that every command refuses exactly what run
// would fail on (errors) and reports what it would fall back on (warnings), at the line and column
// of the field. A command skips only what it does not use, and says so (skippedChecks). It also
// resolves the clip users' align_to into a start position and heading.
#include "posesynth/config/experiment.hpp"

#include <ostream>
#include <string>
#include <vector>

namespace posesynth::app {

enum class ExperimentCommand { Run = 1, Evaluate, Validate, Serve, Join, Replay };
const char* commandName(ExperimentCommand command);

// What a command does not check because it does not use it; empty when it checks everything.
//   run:      avatar models up front (it loads each when it sets up the scene and reports a
//             fallback there, so a model is not read twice; no note is printed)
//   evaluate: avatar models (it draws nothing; a model run cannot load only falls back to the mannequin)
//   replay:   user clips and headless_motion (the rigs come from the recording)
//   join:     user clips, headless_motion and [xr] tracker roles (the server's; the bundle holds the scene)
std::string skippedChecks(ExperimentCommand command);

// loadExperimentFile + the checks of `command` (their diagnostics merged in file order) + the
// placement of clip users. When the experiment has something the command skips, one line saying
// so goes to `notes` ("evaluate: not checked: avatar models (...)").
config::LoadResult loadExperimentFor(ExperimentCommand command, const std::string& path, std::ostream& notes);
// The same for a text (a recording's stored experiment), named `sourceName` in messages.
config::LoadResult loadExperimentTextFor(ExperimentCommand command, std::string_view text,
                                         const std::string& sourceName, std::ostream& notes);
// The checks alone, for an experiment loaded another way (join's scene bundle): the diagnostics.
std::vector<config::Diagnostic> checkExperimentFor(ExperimentCommand command, config::Experiment& experiment,
                                                   std::ostream& notes);

// join: the checks of the scene bundle it received (its avatar models, as cached); prints the
// diagnostics to `err`, false when there is an error.
bool checkJoinedScene(config::Experiment& scene, std::ostream& err);

// Prints each diagnostic as file:line:column (one a line) to `err`; returns how many are errors.
size_t printDiagnostics(const std::vector<config::Diagnostic>& diagnostics, std::ostream& err);

// Every check (what validate runs); kept for the tests and tools that call it directly.
std::vector<config::Diagnostic> checkReferencedFiles(const config::Experiment& experiment);

// Clip users with align_to get the position and heading of the named user's start (after that
// user's own placement). Errors (a clip that cannot be loaded) go to `out`.
void resolveUserPlacements(config::Experiment& experiment, std::vector<config::Diagnostic>& out);

// One line per user: its source and, for clip users, where it starts (x, z in metres, heading in
// degrees) and how that was decided. Clip users must be loadable (validate prints it when ok).
void describeUserStarts(const config::Experiment& experiment, std::ostream& out);

// The warning for an avatar model that `run` would replace by the mannequin.
std::string avatarFallbackMessage(const std::string& loadError, const std::string& pose);

}  // namespace posesynth::app
