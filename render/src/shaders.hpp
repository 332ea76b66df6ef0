#pragma once
// The renderer's SPIR-V, compiled from render/shaders/ at build time and embedded.

#include <cstdint>
#include <span>

namespace posesynth::render::shaders {

std::span<const uint32_t> skinnedVert();
std::span<const uint32_t> skinnedFrag();
std::span<const uint32_t> floorVert();
std::span<const uint32_t> floorFrag();
std::span<const uint32_t> mirrorVert();
std::span<const uint32_t> mirrorFrag();
std::span<const uint32_t> panelVert();
std::span<const uint32_t> panelFrag();

}  // namespace posesynth::render::shaders
