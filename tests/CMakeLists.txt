find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Unit tests of runtime/core: Pose math, layouts, converters, graph, zero-allocation frames.
add_executable(posesynth_core_tests
  unit/core/test_math.cpp
  unit/core/test_layout.cpp
  unit/core/test_mixer.cpp
  unit/core/test_remappers.cpp
  unit/core/test_graph.cpp
  unit/core/test_allocations.cpp
  unit/core/test_file_read.cpp
  unit/core/test_parameters.cpp
  unit/core/test_clock.cpp
  unit/core/test_slerp4.cpp
  support/allocation_counter.cpp
  support/every_converter_graph.cpp
)
target_link_libraries(posesynth_core_tests PRIVATE posesynth::core GTest::gtest_main posesynth_warnings)
gtest_discover_tests(posesynth_core_tests DISCOVERY_TIMEOUT 60)

# Unit tests of runtime/net: bit packing, quantisation bounds, every message, the Pose frame codec,
# truncations and a bounded seeded mutation fuzz of the decoders.
add_executable(posesynth_net_tests
  unit/net/test_bitstream.cpp
  unit/net/test_quantise.cpp
  unit/net/test_messages.cpp
  unit/net/test_pose_codec.cpp
  unit/net/test_pose_codec_mix.cpp
  unit/net/test_fuzz.cpp
  unit/net/test_jitter.cpp
  unit/net/test_rig_short.cpp
  unit/net/test_rig_relay.cpp
  unit/net/test_scene_file_lists.cpp
  support/allocation_counter.cpp
)
target_link_libraries(posesynth_net_tests PRIVATE posesynth::net GTest::gtest_main posesynth_warnings)
gtest_discover_tests(posesynth_net_tests DISCOVERY_TIMEOUT 60)

# Optional coverage-guided fuzzing of the net decoders with libFuzzer (clang only; the net sources
# are compiled into the target so that they carry the fuzzer's instrumentation):
#   CXX=clang++ cmake -S . -B build-clang && cmake --build build-clang --target posesynth_net_fuzzer
#   build-clang/tests/posesynth_net_fuzzer -max_total_time=300
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(net_dir ${PROJECT_SOURCE_DIR}/runtime/net)
  add_executable(posesynth_net_fuzzer fuzz/fuzz_net_decoders.cpp ${net_dir}/src/bitstream.cpp
                 ${net_dir}/src/quantise.cpp ${net_dir}/src/messages.cpp ${net_dir}/src/messages_rig.cpp
                 ${net_dir}/src/messages_session.cpp ${net_dir}/src/messages_relay.cpp ${net_dir}/src/pose_codec.cpp)
  target_include_directories(posesynth_net_fuzzer PRIVATE ${net_dir}/include)
  target_link_libraries(posesynth_net_fuzzer PRIVATE posesynth::core posesynth_warnings)
  target_compile_options(posesynth_net_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(posesynth_net_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
endif()

# runtime/net's sessions over loopback in one process: lockstep equivalence, faults, a lossy relay.
add_executable(posesynth_net_session_tests net/test_session.cpp net/test_self_view.cpp net/lossy_relay.cpp)
target_link_libraries(posesynth_net_session_tests PRIVATE posesynth::net posesynth::app posesynth::config posesynth::avatars PkgConfig::ENET
                      GTest::gtest_main posesynth_warnings)
target_compile_definitions(posesynth_net_session_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Real-time tests (a lossy link, eight clients): run alone, not beside a lavapipe test.
gtest_discover_tests(posesynth_net_session_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS net RUN_SERIAL TRUE)
# runtime/net under stray traffic and faults: floods, a client coming back, lockstep losing a client, lossy joins.
add_executable(posesynth_net_fault_tests net/test_stray_traffic.cpp net/test_faults.cpp net/lossy_relay.cpp
               net/test_scene_motion.cpp net/test_scene_files.cpp
               net/test_rejoin.cpp net/test_faulty_server.cpp)
target_link_libraries(posesynth_net_fault_tests PRIVATE posesynth::net posesynth::app posesynth::config posesynth::avatars PkgConfig::ENET
                      posesynth_xr_sim_motion GTest::gtest_main posesynth_warnings)
target_compile_definitions(posesynth_net_fault_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(posesynth_net_fault_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS net RUN_SERIAL TRUE)
# The lossy relay as a process, between real serve and join processes (net/serve_join_lossy.sh).
add_executable(posesynth_net_relay net/relay_main.cpp net/lossy_relay.cpp)
target_link_libraries(posesynth_net_relay PRIVATE posesynth::net posesynth_warnings)
# What a real session's messages weigh on the wire, by message type (docs/network.md, "Pose frames").
add_executable(posesynth_net_sizes bench/net_sizes_main.cpp)
target_link_libraries(posesynth_net_sizes PRIVATE posesynth::net posesynth_warnings)
# Stray traffic at a real server as a process (net/serve_join_lossy.sh flood).
add_executable(posesynth_net_flood net/flood_main.cpp)
target_link_libraries(posesynth_net_flood PRIVATE posesynth::net posesynth::config PkgConfig::ENET GTest::gtest
                      posesynth_warnings)
target_compile_definitions(posesynth_net_flood PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The session benchmark (a report): server CPU per tick with 8 clients, rig-to-display latency.
add_executable(posesynth_net_session_bench net/bench_session.cpp net/lossy_relay.cpp)
target_link_libraries(posesynth_net_session_bench PRIVATE posesynth::net posesynth::app posesynth::config posesynth::avatars
                      PkgConfig::ENET posesynth_warnings)

# The parameter path under a 30 s stream of changes (a report): memory, applied log, applyDue cost.
add_executable(posesynth_parameter_bench bench/bench_parameters.cpp)
target_link_libraries(posesynth_parameter_bench PRIVATE posesynth::core posesynth_warnings)

# Unit tests of config/ and the app: experiment files, diagnostics, every example experiment, the CLI.
add_executable(posesynth_config_tests
  unit/config/test_experiment_file.cpp
  unit/config/test_examples.cpp
  unit/config/test_user_converter.cpp
  unit/config/test_cli.cpp
  unit/config/test_scene_sections.cpp
  unit/config/test_registry.cpp
  unit/config/test_plugins.cpp
  unit/config/test_plugin_rig_sources.cpp
  unit/config/test_plugin_rig_sources_offline.cpp
  support/every_converter_graph.cpp
  unit/config/test_bad_input.cpp
  unit/config/test_cli_bad_input.cpp
  unit/config/test_placement.cpp
  unit/config/test_study.cpp
  support/allocation_counter.cpp
  unit/app/test_frame_stats.cpp
  unit/app/test_clip_user.cpp
  unit/app/test_spectator.cpp
  unit/app/test_scene_bundle_views.cpp
  unit/app/test_recording.cpp
  unit/app/test_recording_gz.cpp
  unit/app/test_export.cpp
  unit/app/test_control.cpp
  unit/app/test_control_limits.cpp
  unit/app/test_net_wire_sizes.cpp
  unit/app/test_panel_widgets.cpp
  unit/app/test_panel_layout.cpp
  unit/app/test_values_as_set.cpp
  unit/app/test_rig_source_registry.cpp
  unit/app/test_runtime_choice.cpp
)
target_include_directories(posesynth_config_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(posesynth_config_tests PRIVATE posesynth::config posesynth::app posesynth::avatars posesynth::ik posesynth::net posesynth_imgui nlohmann_json::nlohmann_json GTest::gtest_main posesynth_warnings)
target_compile_definitions(posesynth_config_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  POSESYNTH_EXAMPLE_PLUGIN="$<TARGET_FILE:posesynth_example_plugin>"
  POSESYNTH_EXAMPLE_PLUGIN_EXPERIMENT="${PROJECT_BINARY_DIR}/plugins/example_plugin.toml"
  POSESYNTH_EXAMPLE_CIRCLE_EXPERIMENT="${PROJECT_BINARY_DIR}/plugins/example_circle.toml"
  POSESYNTH_TEST_PLUGIN_DIR="${CMAKE_CURRENT_BINARY_DIR}/plugins"
  POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
# The plugin tests load plugins into this binary (and the CLI tests run `posesynth` in-process).
posesynth_enable_plugins(posesynth_config_tests)
add_subdirectory(plugins)
add_dependencies(posesynth_config_tests posesynth_example_plugin posesynth_test_wrong_abi_plugin
                 posesynth_test_taken_name_plugin posesynth_test_no_entry_plugin posesynth_test_bad_rig_source_plugin
                 posesynth_test_live_rig_source_plugin posesynth_test_abi4_rig_source_plugin)
gtest_discover_tests(posesynth_config_tests DISCOVERY_TIMEOUT 60)

add_executable(posesynth_avatars_tests unit/avatars/test_bvh.cpp)
target_link_libraries(posesynth_avatars_tests PRIVATE posesynth::avatars GTest::gtest_main posesynth_warnings)
gtest_discover_tests(posesynth_avatars_tests DISCOVERY_TIMEOUT 60)

# Full-body IK.
add_executable(posesynth_ik_tests unit/ik/test_full_body.cpp support/allocation_counter.cpp)
target_link_libraries(posesynth_ik_tests PRIVATE posesynth::ik GTest::gtest_main posesynth_warnings)
gtest_discover_tests(posesynth_ik_tests DISCOVERY_TIMEOUT 60)

# The README's first command, end to end: the default experiment evaluated to CSV by the binary.
add_test(NAME cli_default_experiment_writes_csv
  COMMAND ${CMAKE_COMMAND} -DPOSESYNTH=$<TARGET_FILE:posesynth> -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/cli_default -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/default_experiment.cmake)

# Issue 20: a control API token file that is not there fails `posesynth run` before OpenXR is set up
# (the runtime named here does not exist either: checked later, it would be the error reported).
add_test(NAME cli_control_token_checked_before_the_runtime
  COMMAND ${CMAKE_COMMAND} "-DCOMMAND=$<TARGET_FILE:posesynth>;run;${PROJECT_SOURCE_DIR}/config/experiments/tracked_mirror.toml;--runtime;${CMAKE_CURRENT_BINARY_DIR}/no_such_runtime.json;--control-port;0;--control-token;${CMAKE_CURRENT_BINARY_DIR}/no_such_token.txt"
          -DEXPECT_EXIT=1 "-DEXPECT_OUTPUT=control API: [^ ]*no_such_token.txt: cannot read the token file" -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/expect_exit.cmake)

# The module rules of docs/design.md §3 on every #include of the tree, and a self-test that plants
# violations in a scratch tree to show the check catches each kind.
add_test(NAME module_rules COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-module-rules.sh ${PROJECT_SOURCE_DIR})
add_test(NAME module_rules_selftest
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/module_rules_selftest.sh ${PROJECT_SOURCE_DIR}/scripts/check-module-rules.sh
          ${CMAKE_CURRENT_BINARY_DIR}/module_rules_selftest)

# The environment is changed only at start-up: no setenv & co. in non-test code but main()'s one
# XR_RUNTIME_JSON line (the simulated runtime's settings travel by a registered token); and a
# self-test that plants violations (the run-time setenv library code once had among them).
add_test(NAME no_setenv_in_non_test_code COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/no_setenv.sh ${PROJECT_SOURCE_DIR})
add_test(NAME no_setenv_selftest
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/no_setenv_selftest.sh ${CMAKE_CURRENT_SOURCE_DIR}/cli/no_setenv.sh
          ${CMAKE_CURRENT_BINARY_DIR}/no_setenv_selftest)

# Code sizes (no function over 120 lines, no file over 800, outside tests), with the allow-list
# scripts/size-allowlist.txt; and a self-test that plants each kind of finding.
add_test(NAME code_sizes COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-sizes.sh ${PROJECT_SOURCE_DIR})
add_test(NAME code_sizes_selftest
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/size_check_selftest.sh ${PROJECT_SOURCE_DIR}/scripts/check-sizes.sh
          ${CMAKE_CURRENT_BINARY_DIR}/size_check_selftest)

if(POSESYNTH_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(posesynth_bench bench/bench_core.cpp bench/bench_ik.cpp)
  target_link_libraries(posesynth_bench PRIVATE posesynth::config posesynth::ik posesynth::core benchmark::benchmark posesynth_warnings
                        "$<LINK_LIBRARY:WHOLE_ARCHIVE,posesynth::ik_converter>")
  target_compile_definitions(posesynth_bench PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # The per-frame cost of a session recording at 3 users.
  add_executable(posesynth_study_bench bench/bench_study.cpp)
  target_link_libraries(posesynth_study_bench PRIVATE posesynth::app posesynth::avatars posesynth::config benchmark::benchmark posesynth_warnings)

  # runtime/net on the default experiment's motion: bytes per Pose and per rig message, encode and
  # decode time per Pose (prints a size summary first).
  add_executable(posesynth_net_bench bench/bench_net.cpp)
  target_link_libraries(posesynth_net_bench PRIVATE posesynth::net posesynth::app posesynth::config posesynth::avatars benchmark::benchmark posesynth_warnings)
  target_compile_definitions(posesynth_net_bench PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# IK accuracy against motion capture (tests/ik_bench): BVH -> humanoid mapping, device poses and
# metrics (posesynth_ik_eval), the bench tool posesynth_ik_accuracy, and the mapping's unit tests.
# Guarded: runtime/ik may not be part of the build yet.
if(TARGET posesynth::ik)
  add_library(posesynth_ik_eval STATIC ik_bench/mocap_eval.cpp)
  target_include_directories(posesynth_ik_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/ik_bench)
  target_link_libraries(posesynth_ik_eval PUBLIC posesynth::avatars posesynth::core posesynth::ik PRIVATE posesynth_warnings)

  add_executable(posesynth_ik_accuracy ik_bench/main.cpp)
  target_link_libraries(posesynth_ik_accuracy PRIVATE posesynth_ik_eval posesynth_warnings)
  set_target_properties(posesynth_ik_accuracy PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

  # Issue 12: a run whose only clip is skipped measured nothing and must not exit 0.
  add_test(NAME ik_accuracy_fails_when_every_clip_is_skipped
    COMMAND ${CMAKE_COMMAND} "-DCOMMAND=$<TARGET_FILE:posesynth_ik_accuracy>;${CMAKE_CURRENT_SOURCE_DIR}/cli/unmappable.bvh"
            -DEXPECT_EXIT=1 "-DEXPECT_OUTPUT=no clip could be evaluated" -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/expect_exit.cmake)

  add_executable(posesynth_ik_eval_tests unit/ik/test_bvh_mapping.cpp unit/ik/test_ik_accuracy.cpp)
  target_link_libraries(posesynth_ik_eval_tests PRIVATE posesynth_ik_eval GTest::gtest_main posesynth_warnings)
  gtest_discover_tests(posesynth_ik_eval_tests DISCOVERY_TIMEOUT 60)
endif()

# OpenXR: the simulated runtime through the real loader, and the xr layer (tests/xr).
add_subdirectory(xr)
# Vulkan renderer on lavapipe (tests/render).
add_subdirectory(render)
# avatars/: glTF/VRM, procedural avatars, retargeting (tests/avatars).
add_subdirectory(avatars)
# `posesynth run` end to end on the simulated runtime and lavapipe (tests/e2e).
add_subdirectory(e2e)
# Seeded mutation fuzzing of the input loaders, bounded in time (tests/fuzz).
add_subdirectory(fuzz)

# posesynth serve and join as processes: lockstep reproducibility and the command-line faults.
add_test(NAME net_serve_join_end_to_end
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/net/serve_join.sh $<TARGET_FILE:posesynth> ${PROJECT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/net_serve_join 7431)
set_tests_properties(net_serve_join_end_to_end PROPERTIES LABELS gpu TIMEOUT 400
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# Real serve and join processes through the lossy relay: lossy and bursty joins (and the cached
# rejoin), an outage, a server restart, lockstep losing a client, a flood during a join.
# `ctest -L net_lossy` runs them; they render on lavapipe, so they are gpu tests too.
set(net_lossy_cases "join_10_30:join 0.1 30" "join_20_60:join 0.2 60" "join_bursts:join 0.1 30 bursts"
                    "outage:outage" "restart:restart" "lockstep:lockstep" "flood:flood" "cache:cache")
set(net_lossy_port 7450)
foreach(entry IN LISTS net_lossy_cases)
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 name)
  list(GET parts 1 args)
  separate_arguments(args)
  add_test(NAME net_lossy_${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/net/serve_join_lossy.sh $<TARGET_FILE:posesynth>
                   $<TARGET_FILE:posesynth_net_relay> $<TARGET_FILE:posesynth_net_flood> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/net_lossy_${name} ${net_lossy_port} ${args})
  set_tests_properties(net_lossy_${name} PROPERTIES LABELS "net_lossy;gpu" TIMEOUT 300 RUN_SERIAL TRUE
                       ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
  math(EXPR net_lossy_port "${net_lossy_port} + 3")
endforeach()
# Joins in a row through one relay (the same client at one address and port): one attempt each;
# a cached scene file damaged between two joins, fetched again within the second.
foreach(entry IN ITEMS "rejoin:7700" "damaged:7704")
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 name)
  list(GET parts 1 port)
  add_test(NAME net_lossy_${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/net/serve_join_lossy.sh $<TARGET_FILE:posesynth>
                   $<TARGET_FILE:posesynth_net_relay> $<TARGET_FILE:posesynth_net_flood> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/net_lossy_${name} ${port} ${name})
  set_tests_properties(net_lossy_${name} PROPERTIES LABELS "net_lossy;gpu" TIMEOUT 300 RUN_SERIAL TRUE
                       ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
endforeach()
