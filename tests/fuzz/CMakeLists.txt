# The fuzzing harness (issue 12): a seeded mutation loop over the experiment loader, the BVH
# parser, the glTF/VRM loader and the runtime-manifest reader, run for a bounded time in every
# build (CI runs it under ASan + UBSan too). Fails on an escaped exception, a crash, a sanitizer
# report or a hang; corpus/<target>/ holds the inputs that found bugs, replayed first every run.
set(POSESYNTH_FUZZ_SECONDS 12 CACHE STRING "seconds of mutations per fuzz target")

add_executable(posesynth_fuzz fuzz_inputs.cpp)
target_link_libraries(posesynth_fuzz PRIVATE posesynth::config posesynth::avatars posesynth::xr posesynth_warnings
                      "$<LINK_LIBRARY:WHOLE_ARCHIVE,posesynth::ik_converter>")

foreach(target experiment bvh gltf manifest)
  add_test(NAME fuzz_${target}
    COMMAND posesynth_fuzz --target ${target} --seconds ${POSESYNTH_FUZZ_SECONDS} --seed 12
            --corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target} --source ${PROJECT_SOURCE_DIR}
            --out ${CMAKE_CURRENT_BINARY_DIR}/failures)
  set_tests_properties(fuzz_${target} PROPERTIES LABELS fuzz TIMEOUT 300)
endforeach()
