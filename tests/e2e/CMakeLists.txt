# `posesynth run` end to end: the binary, the Khronos loader, the simulated runtime and lavapipe.
# Label "gpu": Mesa and the loader keep allocations alive at exit (no leak checking there).
add_executable(posesynth_e2e_tests test_run_experiments.cpp)
target_link_libraries(posesynth_e2e_tests PRIVATE posesynth::render posesynth::core nlohmann_json::nlohmann_json
                      GTest::gtest_main posesynth_warnings)
add_dependencies(posesynth_e2e_tests posesynth posesynth_xr_sim)
target_compile_definitions(posesynth_e2e_tests PRIVATE
  POSESYNTH_BINARY="$<TARGET_FILE:posesynth>"
  POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  POSESYNTH_TEST_WORK_DIR="${CMAKE_CURRENT_BINARY_DIR}/work")
gtest_discover_tests(posesynth_e2e_tests TEST_PREFIX "e2e_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu TIMEOUT 600
                     ENVIRONMENT "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
