#pragma once
// CPU images read back from the renderer, and PNG output.

#include "posesynth/core/result.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace posesynth::render {

// RGBA8, rows top to bottom, no padding.
struct RgbaImage {
    uint32_t width = 0;
    uint32_t height = 0;
    std::vector<uint8_t> rgba;

    const uint8_t* pixel(uint32_t x, uint32_t y) const { return rgba.data() + (size_t(y) * width + x) * 4; }
};

core::Status writePng(const std::string& path, const RgbaImage& image);
core::Result<RgbaImage> readPng(const std::string& path);

}  // namespace posesynth::render
