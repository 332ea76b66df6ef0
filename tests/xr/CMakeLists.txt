# tests of xr/sim (the simulated runtime through the real Khronos loader) and of the xr layer.
add_subdirectory(sim)
add_subdirectory(layer)

# Optional, by hand or on a lab machine: `posesynth run` on a real Monado whose monado-service is
# stopped (SIGTERM, then SIGKILL) and started again mid-run; and pose-to-display on Monado. Both
# skip (77) unless POSESYNTH_MONADO_SERVICE and POSESYNTH_MONADO_MANIFEST name a Monado build
# (docs in xr/README.md); monado_service.sh starts the service for both.
if(TARGET posesynth AND NOT POSESYNTH_SANITIZE)
  add_test(NAME xr_monado_service_restart
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/monado_restart.sh $<TARGET_FILE:posesynth>
                   ${PROJECT_SOURCE_DIR}/config/experiments/tracked_mirror.toml ${CMAKE_CURRENT_BINARY_DIR}/monado_restart)
  set_tests_properties(xr_monado_service_restart PROPERTIES LABELS "monado" SKIP_RETURN_CODE 77 TIMEOUT 240)
  # The same Monado, not stopped: pose-to-display against half the display period, reported
  # (benchmark-style line); asserts only that it is measured.
  add_test(NAME xr_monado_pacing
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/monado_pacing.sh $<TARGET_FILE:posesynth>
                   ${PROJECT_SOURCE_DIR}/config/experiments/coembodiment_weighted.toml ${CMAKE_CURRENT_BINARY_DIR}/monado_pacing)
  set_tests_properties(xr_monado_pacing PROPERTIES LABELS "monado" SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
