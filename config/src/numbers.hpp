#pragma once
// The one range check behind every numeric field of an experiment file (the loader's own fields,
// the scene sections, converter factories) lives in tomlread, shared with the other TOML readers.
#include "posesynth/tomlread/reader.hpp"

namespace posesynth::config {

using tomlread::checkNumber;
using tomlread::checkVec3;
using tomlread::checkWhole;
using tomlread::formatNumber;
using tomlread::kMaxCoordinate;

}  // namespace posesynth::config
