#pragma once
// Every OpenXR function the simulated runtime implements, with the extension that exposes it
// (Ext::Count: core 1.0). Declared from the headers' PFN types so that signatures cannot drift.

#include "runtime.hpp"

#include <type_traits>

#define POSESYNTH_SIM_FUNCTIONS(X)                          \
    X(xrGetInstanceProcAddr, Count)                         \
    X(xrEnumerateApiLayerProperties, Count)                 \
    X(xrEnumerateInstanceExtensionProperties, Count)        \
    X(xrCreateInstance, Count)                              \
    X(xrDestroyInstance, Count)                             \
    X(xrGetInstanceProperties, Count)                       \
    X(xrPollEvent, Count)                                   \
    X(xrResultToString, Count)                              \
    X(xrStructureTypeToString, Count)                       \
    X(xrGetSystem, Count)                                   \
    X(xrGetSystemProperties, Count)                         \
    X(xrEnumerateEnvironmentBlendModes, Count)              \
    X(xrCreateSession, Count)                               \
    X(xrDestroySession, Count)                              \
    X(xrEnumerateReferenceSpaces, Count)                    \
    X(xrCreateReferenceSpace, Count)                        \
    X(xrGetReferenceSpaceBoundsRect, Count)                 \
    X(xrCreateActionSpace, Count)                           \
    X(xrLocateSpace, Count)                                 \
    X(xrDestroySpace, Count)                                \
    X(xrEnumerateViewConfigurations, Count)                 \
    X(xrGetViewConfigurationProperties, Count)              \
    X(xrEnumerateViewConfigurationViews, Count)             \
    X(xrEnumerateSwapchainFormats, Count)                   \
    X(xrCreateSwapchain, Count)                             \
    X(xrDestroySwapchain, Count)                            \
    X(xrEnumerateSwapchainImages, Count)                    \
    X(xrAcquireSwapchainImage, Count)                       \
    X(xrWaitSwapchainImage, Count)                          \
    X(xrReleaseSwapchainImage, Count)                       \
    X(xrBeginSession, Count)                                \
    X(xrEndSession, Count)                                  \
    X(xrRequestExitSession, Count)                          \
    X(xrWaitFrame, Count)                                   \
    X(xrBeginFrame, Count)                                  \
    X(xrEndFrame, Count)                                    \
    X(xrLocateViews, Count)                                 \
    X(xrStringToPath, Count)                                \
    X(xrPathToString, Count)                                \
    X(xrCreateActionSet, Count)                             \
    X(xrDestroyActionSet, Count)                            \
    X(xrCreateAction, Count)                                \
    X(xrDestroyAction, Count)                               \
    X(xrSuggestInteractionProfileBindings, Count)           \
    X(xrAttachSessionActionSets, Count)                     \
    X(xrGetCurrentInteractionProfile, Count)                \
    X(xrGetActionStateBoolean, Count)                       \
    X(xrGetActionStateFloat, Count)                         \
    X(xrGetActionStateVector2f, Count)                      \
    X(xrGetActionStatePose, Count)                          \
    X(xrSyncActions, Count)                                 \
    X(xrEnumerateBoundSourcesForAction, Count)              \
    X(xrGetInputSourceLocalizedName, Count)                 \
    X(xrApplyHapticFeedback, Count)                         \
    X(xrStopHapticFeedback, Count)                          \
    X(xrGetVulkanInstanceExtensionsKHR, VulkanEnable)       \
    X(xrGetVulkanDeviceExtensionsKHR, VulkanEnable)         \
    X(xrGetVulkanGraphicsDeviceKHR, VulkanEnable)           \
    X(xrGetVulkanGraphicsRequirementsKHR, VulkanEnable)     \
    X(xrCreateVulkanInstanceKHR, VulkanEnable2)             \
    X(xrCreateVulkanDeviceKHR, VulkanEnable2)               \
    X(xrGetVulkanGraphicsDevice2KHR, VulkanEnable2)         \
    X(xrGetVulkanGraphicsRequirements2KHR, VulkanEnable2)   \
    X(xrConvertTimespecTimeToTimeKHR, ConvertTimespec)      \
    X(xrConvertTimeToTimespecTimeKHR, ConvertTimespec)      \
    X(xrCreateHandTrackerEXT, HandTracking)                 \
    X(xrDestroyHandTrackerEXT, HandTracking)                \
    X(xrLocateHandJointsEXT, HandTracking)                  \
    X(xrEnumerateViveTrackerPathsHTCX, ViveTracker)

namespace posesynth::xrsim {
#define POSESYNTH_SIM_DECLARE(name, ext) std::remove_pointer_t<PFN_##name> name;
POSESYNTH_SIM_FUNCTIONS(POSESYNTH_SIM_DECLARE)
#undef POSESYNTH_SIM_DECLARE

// Two-call idiom: writes count; copies when capacity suffices.
template <class T, class Fill>
XrResult twoCall(uint32_t capacity, uint32_t* countOut, T* out, uint32_t count, Fill fill) {
    if (!countOut) return XR_ERROR_VALIDATION_FAILURE;
    *countOut = count;
    if (capacity == 0) return XR_SUCCESS;
    if (capacity < count) return XR_ERROR_SIZE_INSUFFICIENT;
    if (!out) return XR_ERROR_VALIDATION_FAILURE;
    for (uint32_t i = 0; i < count; ++i) fill(out[i], i);
    return XR_SUCCESS;
}

XrResult copyString(const std::string& s, uint32_t capacity, uint32_t* countOut, char* buffer);

}  // namespace posesynth::xrsim
