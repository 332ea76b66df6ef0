# tests of xr/sim: motion/settings directly, and the runtime through the Khronos loader.
if(TARGET posesynth_xr_sim)
  # The Khronos loader (Debian 1.0.20, not ours) keeps allocations from xrCreateInstance: suppressed
  # for LeakSanitizer in the sanitizer build, nothing else is.
  set(_xr_sim_lsan "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")
  add_executable(posesynth_xr_sim_motion_tests test_sim_motion.cpp test_sim_recorded_motion.cpp)
  target_link_libraries(posesynth_xr_sim_motion_tests PRIVATE posesynth_xr_sim_motion posesynth::recording GTest::gtest_main
    posesynth_warnings)
  gtest_discover_tests(posesynth_xr_sim_motion_tests TEST_PREFIX "xr_sim_" DISCOVERY_TIMEOUT 60)

  add_executable(posesynth_xr_sim_tests test_sim_runtime.cpp ${PROJECT_SOURCE_DIR}/tests/support/allocation_counter.cpp)
  target_include_directories(posesynth_xr_sim_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
  target_link_libraries(posesynth_xr_sim_tests PRIVATE OpenXR::openxr_loader OpenXR::headers GTest::gtest_main posesynth_warnings)
  target_compile_options(posesynth_xr_sim_tests PRIVATE -Wno-missing-field-initializers)  # {XR_TYPE_...} idiom
  target_compile_definitions(posesynth_xr_sim_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
  add_dependencies(posesynth_xr_sim_tests posesynth_xr_sim)
  gtest_discover_tests(posesynth_xr_sim_tests TEST_PREFIX "xr_sim_" DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "xr" TIMEOUT 60 ENVIRONMENT "${_xr_sim_lsan}")

  # Vulkan on lavapipe through XR_KHR_vulkan_enable2 (Mesa leaks under LSan: label gpu).
  add_executable(posesynth_xr_sim_vulkan_tests test_sim_vulkan.cpp)
  target_link_libraries(posesynth_xr_sim_vulkan_tests PRIVATE OpenXR::openxr_loader OpenXR::headers Vulkan::Vulkan PNG::PNG
    GTest::gtest_main posesynth_warnings)
  target_compile_options(posesynth_xr_sim_vulkan_tests PRIVATE -Wno-missing-field-initializers)
  target_compile_definitions(posesynth_xr_sim_vulkan_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
  add_dependencies(posesynth_xr_sim_vulkan_tests posesynth_xr_sim)
  gtest_discover_tests(posesynth_xr_sim_vulkan_tests TEST_PREFIX "xr_sim_" DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS gpu TIMEOUT 60 ENVIRONMENT "${_xr_sim_lsan}")

  if(POSESYNTH_BENCHMARKS)
    find_package(benchmark CONFIG REQUIRED)
    add_executable(posesynth_xr_sim_bench bench_sim.cpp)
    target_link_libraries(posesynth_xr_sim_bench PRIVATE OpenXR::openxr_loader OpenXR::headers benchmark::benchmark posesynth_warnings)
    target_compile_options(posesynth_xr_sim_bench PRIVATE -Wno-missing-field-initializers)
    target_compile_definitions(posesynth_xr_sim_bench PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
    add_dependencies(posesynth_xr_sim_bench posesynth_xr_sim)
  endif()

  # hello_xr (libopenxr-utils) renders against the runtime and exits when asked. Not in sanitizer
  # builds: an ASan-built runtime cannot be loaded into the uninstrumented hello_xr.
  find_program(POSESYNTH_HELLO_XR hello_xr)
  if(POSESYNTH_HELLO_XR AND NOT POSESYNTH_SANITIZE)
    add_executable(posesynth_png_not_blank png_not_blank.cpp)
    target_link_libraries(posesynth_png_not_blank PRIVATE posesynth::render posesynth_warnings)
    foreach(_graphics Vulkan2 Vulkan)
      string(TOLOWER ${_graphics} _name)
      add_test(NAME xr_sim_hello_xr_${_name}
               COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hello_xr.sh ${POSESYNTH_HELLO_XR} ${POSESYNTH_SIM_MANIFEST}
                       ${CMAKE_CURRENT_BINARY_DIR}/hello_xr_${_name} ${_graphics} $<TARGET_FILE:posesynth_png_not_blank>)
      set_tests_properties(xr_sim_hello_xr_${_name} PROPERTIES LABELS "xr;gpu" TIMEOUT 150)
    endforeach()
  endif()
endif()
