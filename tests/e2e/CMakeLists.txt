# `posesynth run` end to end: the binary, the Khronos loader, the simulated runtime and lavapipe.
# Label "gpu": Mesa and the loader keep allocations alive at exit (no leak checking there).
add_executable(posesynth_e2e_tests test_run_experiments.cpp test_run_scene.cpp test_run_recovery.cpp)
target_link_libraries(posesynth_e2e_tests PRIVATE posesynth::app posesynth::render posesynth::avatars posesynth::core nlohmann_json::nlohmann_json
                      GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_e2e_tests posesynth posesynth_xr_sim)
target_compile_definitions(posesynth_e2e_tests PRIVATE
  POSESYNTH_BINARY="$<TARGET_FILE:posesynth>"
  POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  POSESYNTH_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work")
gtest_discover_tests(posesynth_e2e_tests TEST_PREFIX "e2e_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu TIMEOUT 600
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# The desktop spectator window (--window) in a real X server (Xvfb), end to end.
add_test(NAME e2e_run_with_window_under_xvfb
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/window_run.sh $<TARGET_FILE:posesynth>
                 ${PROJECT_SOURCE_DIR}/config/experiments/doppelgangers_ring.toml 30)
set_tests_properties(e2e_run_with_window_under_xvfb PROPERTIES LABELS gpu SKIP_RETURN_CODE 77 TIMEOUT 300
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
add_test(NAME e2e_run_with_eye_window_under_xvfb
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/window_run.sh $<TARGET_FILE:posesynth>
                 ${PROJECT_SOURCE_DIR}/config/experiments/tracked_mirror.toml 30 eye)
set_tests_properties(e2e_run_with_eye_window_under_xvfb PROPERTIES LABELS gpu SKIP_RETURN_CODE 77 TIMEOUT 300
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# The frame loop allocates nothing in steady state (in-process runs, counting operator new).
add_executable(posesynth_run_alloc_tests test_run_allocations.cpp ${PROJECT_SOURCE_DIR}/tests/support/allocation_counter.cpp
               ${PROJECT_SOURCE_DIR}/tests/support/sim_runtime_env.cpp)
target_link_libraries(posesynth_run_alloc_tests PRIVATE posesynth::app GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_run_alloc_tests posesynth_xr_sim)
target_compile_definitions(posesynth_run_alloc_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
gtest_discover_tests(posesynth_run_alloc_tests TEST_PREFIX "e2e_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu TIMEOUT 300
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# Session recordings through the binary: a headset session replayed bit for bit, a SIGKILLed run.
add_executable(posesynth_study_e2e_tests test_study_e2e.cpp)
target_link_libraries(posesynth_study_e2e_tests PRIVATE nlohmann_json::nlohmann_json GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_study_e2e_tests posesynth posesynth_xr_sim)
target_compile_definitions(posesynth_study_e2e_tests PRIVATE
  POSESYNTH_BINARY="$<TARGET_FILE:posesynth>"
  POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  POSESYNTH_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work")
gtest_discover_tests(posesynth_study_e2e_tests TEST_PREFIX "e2e_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu TIMEOUT 600
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# The control panel in the window (Dear ImGui), in-process under Xvfb: pointer events through the
# UI change the graph; the window shows panel and avatars; the eye images never show the panel.
add_executable(posesynth_panel_tests test_panel.cpp ${PROJECT_SOURCE_DIR}/tests/support/allocation_counter.cpp
               ${PROJECT_SOURCE_DIR}/tests/support/sim_runtime_env.cpp)
target_link_libraries(posesynth_panel_tests PRIVATE posesynth::app posesynth::render posesynth_imgui GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_panel_tests posesynth_xr_sim)
target_compile_definitions(posesynth_panel_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           POSESYNTH_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work"
                           POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
add_test(NAME e2e_panel_under_xvfb
         COMMAND ${PROJECT_SOURCE_DIR}/tests/render/run_under_xvfb.sh $<TARGET_FILE:posesynth_panel_tests>)
set_tests_properties(e2e_panel_under_xvfb PROPERTIES LABELS gpu SKIP_RETURN_CODE 77 TIMEOUT 300
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

# `posesynth study` through the binary: a scripted 2x3x2 study for participants 1-6 (each Latin-square
# row once), a SIGKILLed run finished by --resume, and the folder's refusals.
add_executable(posesynth_study_runner_tests test_study_runner.cpp)
target_link_libraries(posesynth_study_runner_tests PRIVATE posesynth::render nlohmann_json::nlohmann_json GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_study_runner_tests posesynth posesynth_xr_sim)
target_compile_definitions(posesynth_study_runner_tests PRIVATE
  POSESYNTH_BINARY="$<TARGET_FILE:posesynth>"
  POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  POSESYNTH_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work")
gtest_discover_tests(posesynth_study_runner_tests TEST_PREFIX "e2e_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu TIMEOUT 600
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
