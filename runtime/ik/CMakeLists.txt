# runtime/ik: full-body IK PoseMapper (rig -> humanoid Pose). Depends on core.
add_library(posesynth_ik STATIC src/full_body.cpp src/ik_mapper.cpp)
add_library(posesynth::ik ALIAS posesynth_ik)
target_include_directories(posesynth_ik PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_ik PUBLIC posesynth::core PRIVATE posesynth_warnings)
