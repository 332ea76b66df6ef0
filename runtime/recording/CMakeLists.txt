# runtime/recording: the session recording format (columns) and its reader (docs/recording.md).
# Depends on runtime/core only, so that both the app (replay) and the simulated OpenXR runtime
# (recorded motion) read recordings with this one reader; the writer lives in runtime/app.
add_library(posesynth_recording STATIC src/recording.cpp)
add_library(posesynth::recording ALIAS posesynth_recording)
target_include_directories(posesynth_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_recording PUBLIC posesynth::core nlohmann_json::nlohmann_json PRIVATE posesynth_warnings)
