# runtime/recording: the session recording format (columns), its files (plain or gzip CSV) and its
# reader (docs/recording.md). Depends on runtime/core only, so that both the app (replay, export)
# and the simulated OpenXR runtime (recorded motion) read recordings with this one reader; the
# writer lives in runtime/app.
find_package(ZLIB REQUIRED)  # .csv.gz recordings (Debian zlib1g-dev)
add_library(posesynth_recording STATIC src/recording.cpp src/data_file.cpp)
add_library(posesynth::recording ALIAS posesynth_recording)
target_include_directories(posesynth_recording PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_recording PUBLIC posesynth::core nlohmann_json::nlohmann_json PRIVATE ZLIB::ZLIB posesynth_warnings)
