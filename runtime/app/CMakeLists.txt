# runtime/app: the posesynth executable, the composition root. The command logic is a library so
# tests can drive it in-process.
find_package(ZLIB REQUIRED)  # the scene bundle is deflated on the wire (Debian zlib1g-dev)
# Every rig source is one file in src/rig_sources/ (and one line in src/rig_sources.cpp).
file(GLOB posesynth_rig_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/rig_sources/*.cpp)
add_library(posesynth_app STATIC ${posesynth_rig_sources} src/cli.cpp src/runtime_choice.cpp src/evaluate.cpp src/experiment_check.cpp src/avatar_options.cpp src/user_placement.cpp src/output_file.cpp src/pose_csv.cpp src/clip_user.cpp
            src/frame_stats.cpp src/spectator.cpp src/rig_sources.cpp src/scene_bundle.cpp src/sim_motion_file.cpp src/bundle_deflate.cpp src/join_cache.cpp src/net_commands.cpp src/net_client_view.cpp src/net_client_pump.cpp src/run.cpp
            src/recording.cpp src/control.cpp src/control_serve.cpp src/control_json.cpp src/study.cpp src/replay.cpp src/panel.cpp
            src/loop/session.cpp src/loop/users.cpp src/loop/scene.cpp src/loop/outputs.cpp src/loop/study_tools.cpp
            src/loop/presenter.cpp src/export.cpp src/export_bvh.cpp src/export_bids.cpp
            src/study_command.cpp src/study_files.cpp src/loop/study_runner.cpp src/panel_study.cpp src/export_bids_trials.cpp)
add_library(posesynth::app ALIAS posesynth_app)
target_include_directories(posesynth_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posesynth_app PUBLIC posesynth::config posesynth::core posesynth::recording
                      "$<LINK_LIBRARY:WHOLE_ARCHIVE,posesynth::ik_converter>" PRIVATE posesynth_imgui posesynth::net posesynth::avatars posesynth::ik posesynth::xr posesynth::render posesynth_xr_sim_motion CLI11::CLI11 nlohmann_json::nlohmann_json ZLIB::ZLIB posesynth_warnings)
target_compile_definitions(posesynth_app PRIVATE POSESYNTH_VERSION="${PROJECT_VERSION}")

add_executable(posesynth src/main.cpp)
target_link_libraries(posesynth PRIVATE posesynth_app posesynth_warnings)
set_target_properties(posesynth PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
# Converter plugins ([plugins] / --plugin) resolve their core and config symbols in this executable.
posesynth_enable_plugins(posesynth)
install(TARGETS posesynth RUNTIME DESTINATION bin)
