#pragma once
// The scene bundle on the wire is deflated (zlib): a simulated headset's BVH clip is text and
// shrinks ~4x, so its join over a lossy link is that much shorter. "PSZ1", the inflated size
// (u32, little-endian), then the zlib stream. Internal to runtime/app.

#include "posesynth/core/result.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace posesynth::app {

std::vector<uint8_t> deflateBundle(std::span<const uint8_t> raw);
bool isDeflatedBundle(std::span<const uint8_t> bytes);
// The inflated bundle; an error naming what is wrong (never more than maxBytes).
core::Result<std::vector<uint8_t>> inflateBundle(std::span<const uint8_t> packed, size_t maxBytes);

}  // namespace posesynth::app
