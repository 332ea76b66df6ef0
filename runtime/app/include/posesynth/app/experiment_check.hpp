#pragma once
// What `posesynth validate` checks beyond the experiment file itself: it loads every file the
// experiment refers to the way `posesynth run` would (user clips, the headset user's
// headless_motion, avatar models with their bone_map) and checks the [xr] tracker roles, so that
// validate reports exactly what run would fail on (errors) or fall back on (warnings), at the
// line and column of the field.
#include "posesynth/config/experiment.hpp"

#include <vector>

namespace posesynth::app {

std::vector<config::Diagnostic> checkReferencedFiles(const config::Experiment& experiment);

// The warning for an avatar model that `run` would replace by the mannequin.
std::string avatarFallbackMessage(const std::string& loadError, const std::string& pose);

}  // namespace posesynth::app
