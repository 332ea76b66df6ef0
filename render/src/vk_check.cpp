#include "vk_check.hpp"

#include <cstring>
#include <string>

namespace posesynth::render::detail {

const char* vkResultName(VkResult result) {
    switch (result) {
#define PS_CASE(x) \
    case x:        \
        return #x;
        PS_CASE(VK_SUCCESS)
        PS_CASE(VK_NOT_READY)
        PS_CASE(VK_TIMEOUT)
        PS_CASE(VK_EVENT_SET)
        PS_CASE(VK_EVENT_RESET)
        PS_CASE(VK_INCOMPLETE)
        PS_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
        PS_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        PS_CASE(VK_ERROR_INITIALIZATION_FAILED)
        PS_CASE(VK_ERROR_DEVICE_LOST)
        PS_CASE(VK_ERROR_MEMORY_MAP_FAILED)
        PS_CASE(VK_ERROR_LAYER_NOT_PRESENT)
        PS_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
        PS_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
        PS_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
        PS_CASE(VK_ERROR_TOO_MANY_OBJECTS)
        PS_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
        PS_CASE(VK_ERROR_FRAGMENTED_POOL)
        PS_CASE(VK_ERROR_UNKNOWN)
        PS_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
        PS_CASE(VK_ERROR_INVALID_EXTERNAL_HANDLE)
        PS_CASE(VK_ERROR_FRAGMENTATION)
        PS_CASE(VK_ERROR_SURFACE_LOST_KHR)
        PS_CASE(VK_ERROR_NATIVE_WINDOW_IN_USE_KHR)
        PS_CASE(VK_SUBOPTIMAL_KHR)
        PS_CASE(VK_ERROR_OUT_OF_DATE_KHR)
        PS_CASE(VK_ERROR_VALIDATION_FAILED_EXT)
#undef PS_CASE
        default:
            return "VkResult(?)";
    }
}

core::Status vkFailure(const char* call, VkResult result, const char* file, int line) {
    const char* base = std::strrchr(file, '/');
    std::string message = std::string(call) + " failed: " + vkResultName(result) + " (" +
                          std::to_string(static_cast<int>(result)) + ") at " + (base ? base + 1 : file) + ":" +
                          std::to_string(line);
    return core::Status::error(std::move(message));
}

}  // namespace posesynth::render::detail
