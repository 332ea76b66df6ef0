# xr/: OpenXR application side (binds, runtime choice, session lifecycle). Owned by the xr work.
# The simulated runtime comes first so that POSESYNTH_SIM_MANIFEST is known below.
add_subdirectory(sim)

find_package(nlohmann_json CONFIG REQUIRED)

add_library(posesynth_xr STATIC
  src/runtimes.cpp
  src/check.cpp
  src/context.cpp
  src/context_instance.cpp
  src/context_actions.cpp
  src/context_graphics.cpp
  src/context_session.cpp
  src/context_frame.cpp
  src/bindings.cpp
)
add_library(posesynth::xr ALIAS posesynth_xr)
target_include_directories(posesynth_xr PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Vulkan types cross the graphics seam (VkImage, VkInstance, ...); the loader is needed at run time
# for vkGetInstanceProcAddr (XR_KHR_vulkan_enable2) and the v1 instance/device creation.
target_link_libraries(posesynth_xr
  PUBLIC posesynth::core Vulkan::Vulkan
  PRIVATE OpenXR::openxr_loader OpenXR::headers nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS} posesynth_warnings)

# The simulated runtime's manifest in the build tree: found by `--runtime sim` without install.
if(NOT POSESYNTH_SIM_MANIFEST)
  set(_posesynth_sim_manifest "${PROJECT_BINARY_DIR}/xr/sim/posesynth_sim.json")
else()
  set(_posesynth_sim_manifest "${POSESYNTH_SIM_MANIFEST}")
endif()
set_source_files_properties(src/runtimes.cpp PROPERTIES
  COMPILE_DEFINITIONS "POSESYNTH_SIM_MANIFEST_BUILD=\"${_posesynth_sim_manifest}\"")
