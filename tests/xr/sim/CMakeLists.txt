# tests of xr/sim: motion/settings directly, and the runtime through the Khronos loader.
if(TARGET posesynth_xr_sim)
  add_executable(posesynth_xr_sim_motion_tests test_sim_motion.cpp)
  target_link_libraries(posesynth_xr_sim_motion_tests PRIVATE posesynth_xr_sim_motion GTest::gtest_main posesynth_warnings)
  gtest_discover_tests(posesynth_xr_sim_motion_tests TEST_PREFIX "xr_sim_" DISCOVERY_TIMEOUT 60)

  add_executable(posesynth_xr_sim_tests test_sim_runtime.cpp)
  target_link_libraries(posesynth_xr_sim_tests PRIVATE OpenXR::openxr_loader OpenXR::headers GTest::gtest_main posesynth_warnings)
  target_compile_options(posesynth_xr_sim_tests PRIVATE -Wno-missing-field-initializers)  # {XR_TYPE_...} idiom
  target_compile_definitions(posesynth_xr_sim_tests PRIVATE POSESYNTH_SIM_MANIFEST_PATH="${POSESYNTH_SIM_MANIFEST}")
  add_dependencies(posesynth_xr_sim_tests posesynth_xr_sim)
  gtest_discover_tests(posesynth_xr_sim_tests TEST_PREFIX "xr_sim_" DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "xr" TIMEOUT 60)
endif()
