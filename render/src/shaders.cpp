#include "shaders.hpp"

namespace posesynth::render::shaders {
namespace {
#include "skinned_vert.inc"
#include "skinned_frag.inc"
#include "floor_vert.inc"
#include "floor_frag.inc"
#include "mirror_vert.inc"
#include "mirror_frag.inc"
#include "panel_vert.inc"
#include "panel_frag.inc"
}  // namespace

std::span<const uint32_t> skinnedVert() { return kSkinnedVertSpv; }
std::span<const uint32_t> skinnedFrag() { return kSkinnedFragSpv; }
std::span<const uint32_t> floorVert() { return kFloorVertSpv; }
std::span<const uint32_t> floorFrag() { return kFloorFragSpv; }
std::span<const uint32_t> mirrorVert() { return kMirrorVertSpv; }
std::span<const uint32_t> mirrorFrag() { return kMirrorFragSpv; }
std::span<const uint32_t> panelVert() { return kPanelVertSpv; }
std::span<const uint32_t> panelFrag() { return kPanelFragSpv; }

}  // namespace posesynth::render::shaders
