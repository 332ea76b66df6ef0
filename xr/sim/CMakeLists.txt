# xr/sim: the simulated-device OpenXR runtime (a shared library + manifest JSON), loaded by the
# Khronos loader through XR_RUNTIME_JSON. See README.md.

# Motion sources and settings: plain core types, no OpenXR (also used directly by the tests).
# Motion and settings files are read with tomlread, like experiment files.
# include/posesynth/xrsim is the public part (what the app's experiment check reads); src/ stays
# visible to the tests of the runtime.
add_library(posesynth_xr_sim_motion STATIC src/motion.cpp src/recorded_motion.cpp src/settings.cpp src/motion_check.cpp
            src/instance_settings.cpp)
target_include_directories(posesynth_xr_sim_motion PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posesynth_xr_sim_motion
  PUBLIC posesynth::core posesynth::tomlread
  PRIVATE posesynth::avatars posesynth::ik posesynth::recording OpenXR::headers ${CMAKE_DL_LIBS} posesynth_warnings)

add_library(posesynth_xr_sim SHARED
  src/instance.cpp
  src/app_settings.cpp
  src/session.cpp
  src/actions.cpp
  src/vulkan.cpp
  src/pacing.cpp
)
# Vulkan headers only: the runtime calls Vulkan through the app's vkGetInstanceProcAddr.
get_target_property(_posesynth_vk_includes Vulkan::Vulkan INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(posesynth_xr_sim SYSTEM PRIVATE ${_posesynth_vk_includes})
target_link_libraries(posesynth_xr_sim PRIVATE posesynth_xr_sim_motion OpenXR::headers PNG::PNG ${CMAKE_DL_LIBS}
  Threads::Threads posesynth_warnings)
# OpenXR structs are filled the C way ({XR_TYPE_...} then fields), which -Wextra would flag.
target_compile_options(posesynth_xr_sim PRIVATE -Wno-missing-field-initializers)
set_target_properties(posesynth_xr_sim PROPERTIES
  OUTPUT_NAME posesynth_xr_sim
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
# Export only the loader negotiation entry and the settings channel (posesynth_sim_register_settings,
# posesynth_sim_unregister_settings: include/posesynth/xrsim/instance_settings.hpp); nodelete keeps process-wide state (the recovery timer
# after an injected instance loss) when the loader unloads the runtime.
target_link_options(posesynth_xr_sim PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/src/exports.map -Wl,-z,nodelete -Wl,--no-undefined)
set_property(TARGET posesynth_xr_sim APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/exports.map)

set(POSESYNTH_SIM_MANIFEST ${CMAKE_CURRENT_BINARY_DIR}/posesynth_sim.json CACHE INTERNAL "Manifest of the simulated OpenXR runtime")
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/posesynth_sim.json
"{
    \"file_format_version\": \"1.0.0\",
    \"runtime\": {
        \"name\": \"PoseSynth simulated runtime\",
        \"library_path\": \"./libposesynth_xr_sim.so\"
    }
}
")

install(TARGETS posesynth_xr_sim LIBRARY DESTINATION share/openxr/1)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/posesynth_sim.json DESTINATION share/openxr/1)
