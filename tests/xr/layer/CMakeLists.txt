# Tests of the xr layer (xr/): runtime discovery and view maths without a runtime, then the whole
# lifecycle through the real Khronos loader against the simulated runtime (xr/sim).
find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

if(NOT TARGET posesynth::xr)
  return()
endif()

if(POSESYNTH_SIM_MANIFEST)
  set(_xr_layer_sim_manifest "${POSESYNTH_SIM_MANIFEST}")
else()
  set(_xr_layer_sim_manifest "${PROJECT_BINARY_DIR}/xr/sim/posesynth_sim.json")
endif()

# No loader, no runtime: runs anywhere (also under ASan/LSan). The body-site tests also read the
# simulated runtime's device names (posesynth_xr_sim_motion: plain core types).
add_executable(posesynth_xr_layer_unit_tests test_runtimes.cpp test_body_sites.cpp)
target_link_libraries(posesynth_xr_layer_unit_tests PRIVATE posesynth::xr posesynth_xr_sim_motion GTest::gtest_main posesynth_warnings)
target_compile_definitions(posesynth_xr_layer_unit_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${_xr_layer_sim_manifest}")
gtest_discover_tests(posesynth_xr_layer_unit_tests TEST_PREFIX "xr_layer_" DISCOVERY_TIMEOUT 60)

# Through the loader against xr/sim: headless sessions (binds, validity, exit, loss, unavailable).
# The Khronos loader 1.0.20 keeps allocations alive at exit: LeakSanitizer is told to ignore those
# (lsan.supp), so these run cleanly in the sanitizer pass too. The Vulkan session on lavapipe
# (Mesa keeps allocations too) carries the label "gpu".
if(TARGET posesynth_xr_sim)
  add_executable(posesynth_xr_layer_sim_tests test_session.cpp test_instance_settings.cpp sim_fixture.cpp alloc_attribution.cpp)
  target_link_libraries(posesynth_xr_layer_sim_tests PRIVATE posesynth::xr posesynth_xr_sim_motion GTest::gtest_main ${CMAKE_DL_LIBS} posesynth_warnings)
  target_compile_definitions(posesynth_xr_layer_sim_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${_xr_layer_sim_manifest}")
  add_dependencies(posesynth_xr_layer_sim_tests posesynth_xr_sim)
  gtest_discover_tests(posesynth_xr_layer_sim_tests TEST_PREFIX "xr_layer_" DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS xr TIMEOUT 60
                       ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")

  add_executable(posesynth_xr_layer_vulkan_tests test_vulkan.cpp sim_fixture.cpp)
  target_link_libraries(posesynth_xr_layer_vulkan_tests PRIVATE posesynth::xr Vulkan::Vulkan PNG::PNG GTest::gtest_main posesynth_warnings)
  target_compile_definitions(posesynth_xr_layer_vulkan_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${_xr_layer_sim_manifest}")
  add_dependencies(posesynth_xr_layer_vulkan_tests posesynth_xr_sim)
  gtest_discover_tests(posesynth_xr_layer_vulkan_tests TEST_PREFIX "xr_layer_" DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS gpu TIMEOUT 60)
endif()

# Per-frame cost of the layer through the loader against xr/sim (a bench tool, not a test).
if(POSESYNTH_BENCHMARKS AND TARGET posesynth_xr_sim)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(posesynth_xr_bench bench_xr_frame.cpp)
  target_link_libraries(posesynth_xr_bench PRIVATE posesynth::xr benchmark::benchmark posesynth_warnings)
  target_compile_definitions(posesynth_xr_bench PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${_xr_layer_sim_manifest}")
  add_dependencies(posesynth_xr_bench posesynth_xr_sim)
  set_target_properties(posesynth_xr_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()
