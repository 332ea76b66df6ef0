#pragma once
// A VkPipelineCache kept in a file between runs (RendererOptions::pipelineCacheFile).

#include "posesynth/core/result.hpp"

#include <vulkan/vulkan.h>

#include <string>

namespace posesynth::render {

// The cache with the file's data when it was made by this driver and device (its header says so),
// else empty; `loaded` says which. VK_NULL_HANDLE only if the driver cannot make a cache at all.
VkPipelineCache loadPipelineCache(VkDevice device, const VkPhysicalDeviceProperties& props, const std::string& file,
                                  bool& loaded);
// Writes the cache's data to `file` (through a temporary file renamed over it); nothing for an empty name.
core::Status savePipelineCache(VkDevice device, VkPipelineCache cache, const std::string& file);

}  // namespace posesynth::render
