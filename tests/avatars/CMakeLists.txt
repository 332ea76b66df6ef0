# tests of avatars/: glTF/VRM loading, procedural avatars, posing. CTest names start with avatars_.
add_executable(posesynth_avatars_model_tests
  test_procedural.cpp
  test_poser.cpp
  test_gltf.cpp
  test_gltf_errors.cpp
  ../support/allocation_counter.cpp
)
target_link_libraries(posesynth_avatars_model_tests PRIVATE posesynth::avatars nlohmann_json::nlohmann_json GTest::gtest_main posesynth_warnings)
target_compile_definitions(posesynth_avatars_model_tests PRIVATE POSESYNTH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(posesynth_avatars_model_tests TEST_PREFIX avatars_ DISCOVERY_TIMEOUT 60)

if(POSESYNTH_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_executable(posesynth_avatars_bench bench_avatars.cpp)
  target_link_libraries(posesynth_avatars_bench PRIVATE posesynth::avatars benchmark::benchmark GTest::gtest posesynth_warnings)
endif()
