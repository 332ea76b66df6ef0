# config/: experiment files (TOML via toml++) -> plain structs -> core::Graph. Depends on core.
add_library(posesynth_config STATIC
  src/node.cpp
  src/experiment.cpp
  src/builtin_converters.cpp
  src/scene_sections.cpp
)
add_library(posesynth::config ALIAS posesynth_config)
target_include_directories(posesynth_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_config PUBLIC posesynth::core PRIVATE posesynth::ik tomlplusplus::tomlplusplus posesynth_warnings)
