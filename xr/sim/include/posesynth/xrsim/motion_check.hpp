#pragma once
// The simulated runtime's motion files as other modules may check them (posesynth validate and
// every command's experiment check), without the runtime's private headers.
#include "posesynth/tomlread/reader.hpp"

#include <string>
#include <string_view>

namespace posesynth::xrsim {

// Reads a scripted motion file's text (.toml, xr/sim/README.md) as the simulated runtime will.
// False when the runtime would not start with it; every problem is added to `diagnostics`, at
// its line and column of the motion file.
bool checkMotionToml(std::string_view text, const std::string& sourceName, tomlread::Diagnostics& diagnostics);

}  // namespace posesynth::xrsim
