# runtime/core: Pose, layouts, math, the Converter interface, built-in converters, the graph.
# Depends on GLM only.
add_library(posesynth_core STATIC
  src/math.cpp
  src/slerp4.cpp
  src/pose_layout.cpp
  src/pose.cpp
  src/converter.cpp
  src/mixer.cpp
  src/remappers.cpp
  src/graph.cpp
  src/rig.cpp
  src/file_read.cpp
  src/parameters.cpp
)
add_library(posesynth::core ALIAS posesynth_core)
target_include_directories(posesynth_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_core PUBLIC glm::glm PRIVATE posesynth_warnings)
