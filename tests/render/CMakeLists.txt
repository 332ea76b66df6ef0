# tests of render/: CPU-only camera maths, headless pixel tests on lavapipe (validation layer on,
# zero errors required), a window test under xvfb-run, and the benchmarks posesynth_render_bench and
# posesynth_panel_bench.
find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

if(NOT TARGET posesynth::render)
  return()
endif()

add_executable(posesynth_render_unit_tests test_camera.cpp test_headset_panel_hit.cpp)
target_link_libraries(posesynth_render_unit_tests PRIVATE posesynth::render GTest::gtest_main posesynth_warnings)
gtest_discover_tests(posesynth_render_unit_tests TEST_PREFIX "render_" DISCOVERY_TIMEOUT 60)

# Vulkan on lavapipe: Mesa and the loader keep allocations alive at exit, hence the label "gpu".
# lsan_driver_suppressions.cpp: LeakSanitizer suppressions for the driver stack (sanitizer build),
# built into the test binaries.
set(_render_env "VK_ICD_FILENAMES=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")
add_executable(posesynth_render_tests test_render_pixels.cpp test_render_api.cpp test_render_alloc.cpp test_render_golden.cpp
               test_render_move.cpp test_render_panel.cpp
               lsan_driver_suppressions.cpp ${PROJECT_SOURCE_DIR}/tests/support/allocation_counter.cpp)
target_link_libraries(posesynth_render_tests PRIVATE posesynth::render GTest::gtest_main ${CMAKE_DL_LIBS} posesynth_warnings)
target_compile_options(posesynth_render_tests PRIVATE -Wno-missing-field-initializers)
target_compile_definitions(posesynth_render_tests PRIVATE POSESYNTH_RENDER_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden")
gtest_discover_tests(posesynth_render_tests TEST_PREFIX "render_" DISCOVERY_TIMEOUT 60
                     PROPERTIES LABELS gpu ENVIRONMENT "${_render_env}")

add_executable(posesynth_render_window_tests test_render_window.cpp lsan_driver_suppressions.cpp)
target_link_libraries(posesynth_render_window_tests PRIVATE posesynth::render GTest::gtest_main ${CMAKE_DL_LIBS} posesynth_warnings)
add_test(NAME render_window_under_xvfb
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_under_xvfb.sh $<TARGET_FILE:posesynth_render_window_tests>)
set_tests_properties(render_window_under_xvfb PROPERTIES LABELS gpu SKIP_RETURN_CODE 77 ENVIRONMENT "${_render_env}")

if(POSESYNTH_BENCHMARKS)
  add_executable(posesynth_render_bench bench_render.cpp)
  target_link_libraries(posesynth_render_bench PRIVATE posesynth::render posesynth_warnings)
  set_target_properties(posesynth_render_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  # The headset panel's frame-time cost (off / steady / changing content).
  add_executable(posesynth_panel_bench bench_panel.cpp)
  target_link_libraries(posesynth_panel_bench PRIVATE posesynth::render posesynth_warnings)
  target_compile_options(posesynth_panel_bench PRIVATE -Wno-missing-field-initializers)
  set_target_properties(posesynth_panel_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()
