# runtime/ik: full-body IK PoseMapper (rig -> humanoid Pose). Depends on core.
add_library(posesynth_ik STATIC src/full_body.cpp src/ik_mapper.cpp)
add_library(posesynth::ik ALIAS posesynth_ik)
target_include_directories(posesynth_ik PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_ik PUBLIC posesynth::core PRIVATE posesynth_warnings)

# The ik converter's experiment-file side (converter/ik_converter.cpp): its factory, registered
# with config's converter registry by a static initialiser, so that config does not link ik.
# Programs that load experiments link it whole (nothing refers to it by name):
#   target_link_libraries(T PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,posesynth::ik_converter>")
add_library(posesynth_ik_converter STATIC converter/ik_converter.cpp)
add_library(posesynth::ik_converter ALIAS posesynth_ik_converter)
target_link_libraries(posesynth_ik_converter PUBLIC posesynth::ik posesynth::config PRIVATE posesynth_warnings)
