// A VkPipelineCache kept in a file between runs (RendererOptions::pipelineCacheFile).
#include "pipeline_cache.hpp"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <unistd.h>

namespace posesynth::render {

namespace {

// The header every implementation writes first (VkPipelineCacheHeaderVersionOne): data made by
// another driver or device is not offered to this one.
bool headerMatches(const std::vector<char>& data, const VkPhysicalDeviceProperties& props) {
    VkPipelineCacheHeaderVersionOne h{};
    if (data.size() < sizeof h) return false;
    std::memcpy(&h, data.data(), sizeof h);
    return h.headerSize >= sizeof h && h.headerVersion == VK_PIPELINE_CACHE_HEADER_VERSION_ONE &&
           h.vendorID == props.vendorID && h.deviceID == props.deviceID &&
           std::memcmp(h.pipelineCacheUUID, props.pipelineCacheUUID, VK_UUID_SIZE) == 0;
}

}  // namespace

VkPipelineCache loadPipelineCache(VkDevice device, const VkPhysicalDeviceProperties& props, const std::string& file,
                                  bool& loaded) {
    loaded = false;
    std::vector<char> data;
    if (!file.empty()) {
        std::ifstream in(file, std::ios::binary);
        if (in) data.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
        if (!headerMatches(data, props)) data.clear();  // missing, damaged or another device's: start empty
    }
    VkPipelineCacheCreateInfo info{VK_STRUCTURE_TYPE_PIPELINE_CACHE_CREATE_INFO};
    info.initialDataSize = data.size();
    info.pInitialData = data.empty() ? nullptr : data.data();
    VkPipelineCache cache = VK_NULL_HANDLE;
    if (vkCreatePipelineCache(device, &info, nullptr, &cache) != VK_SUCCESS) {
        info.initialDataSize = 0;  // the driver refused the data: an empty cache still works
        info.pInitialData = nullptr;
        if (vkCreatePipelineCache(device, &info, nullptr, &cache) != VK_SUCCESS) return VK_NULL_HANDLE;
        return cache;
    }
    loaded = !data.empty();
    return cache;
}

core::Status savePipelineCache(VkDevice device, VkPipelineCache cache, const std::string& file) {
    if (file.empty() || cache == VK_NULL_HANDLE) return core::Status::ok();
    size_t size = 0;
    if (vkGetPipelineCacheData(device, cache, &size, nullptr) != VK_SUCCESS || size == 0) return core::Status::ok();
    std::vector<char> data(size);
    if (vkGetPipelineCacheData(device, cache, &size, data.data()) != VK_SUCCESS) return core::Status::ok();
    std::error_code ec;
    const std::filesystem::path path(file);
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
    // Written beside and renamed over: a run that dies mid-write leaves the old file whole.
    // The temporary name is this process's own: runs that end together do not write one file.
    const std::string tmp = file + "." + std::to_string(::getpid()) + ".tmp";
    {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        out.write(data.data(), static_cast<std::streamsize>(size));
        if (!out) {
            std::filesystem::remove(tmp, ec);
            return core::Status::error(file + ": cannot write the pipeline cache");
        }
    }
    std::filesystem::rename(tmp, file, ec);
    if (ec) return core::Status::error(file + ": cannot write the pipeline cache: " + ec.message());
    return core::Status::ok();
}

}  // namespace posesynth::render
