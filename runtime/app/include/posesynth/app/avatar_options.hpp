#pragma once
// How an [[avatars]] entry's model file is loaded: its layout, bone_map, scale, facing, rotation
// and position (config::AvatarSpec) as avatars::LoadOptions. One function, so that `run` draws
// exactly the model that `validate` checked.
#include "posesynth/avatars/gltf.hpp"
#include "posesynth/config/experiment.hpp"

namespace posesynth::app {

avatars::LoadOptions avatarLoadOptions(const config::AvatarSpec& spec, core::LayoutPtr layout);

}  // namespace posesynth::app
