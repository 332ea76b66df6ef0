#pragma once
// Every Vulkan call that returns a VkResult goes through PS_VK_CHECK: a failure (negative
// result) returns a Status naming the call, the result and file:line from the enclosing
// function (which returns core::Status or core::Result<T>). Success costs one compare.

#include "posesynth/core/result.hpp"

#include <vulkan/vulkan.h>

namespace posesynth::render::detail {

const char* vkResultName(VkResult result);
// Cold path: builds the message (allocates only on failure).
core::Status vkFailure(const char* call, VkResult result, const char* file, int line);

}  // namespace posesynth::render::detail

#define PS_VK_CHECK(call)                                                                          \
    do {                                                                                           \
        const VkResult ps_vk_result_ = (call);                                                     \
        if (ps_vk_result_ < 0) [[unlikely]]                                                        \
            return ::posesynth::render::detail::vkFailure(#call, ps_vk_result_, __FILE__, __LINE__); \
    } while (0)

// For Status-returning helpers: propagate a failed Status.
#define PS_TRY(expr)                                   \
    do {                                               \
        ::posesynth::core::Status ps_try_ = (expr);    \
        if (!ps_try_.isOk()) [[unlikely]]              \
            return ps_try_;                            \
    } while (0)
