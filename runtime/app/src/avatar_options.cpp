#include "posesynth/app/avatar_options.hpp"

namespace posesynth::app {

avatars::LoadOptions avatarLoadOptions(const config::AvatarSpec& spec, core::LayoutPtr layout) {
    avatars::LoadOptions lo;
    lo.layout = std::move(layout);
    for (const auto& [joint, node] : spec.boneMap) lo.jointOverrides[joint] = node;
    lo.scale = spec.scale;
    switch (spec.facing) {
        case config::AvatarSpec::Facing::Auto:
            lo.facing = avatars::ModelFacing::Auto;
            break;
        case config::AvatarSpec::Facing::PlusZ:
            lo.facing = avatars::ModelFacing::PlusZ;
            break;
        case config::AvatarSpec::Facing::MinusZ:
            lo.facing = avatars::ModelFacing::MinusZ;
            break;
    }
    lo.rotation = spec.rotation;
    lo.offset = spec.position;
    return lo;
}

}  // namespace posesynth::app
