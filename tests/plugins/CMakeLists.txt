# Deliberately broken plugins for the load-error tests (tests/unit/config/test_plugins.cpp).
foreach(name wrong_abi_plugin taken_name_plugin no_entry_plugin)
  add_library(posesynth_test_${name} MODULE ${name}.cpp)
  target_link_libraries(posesynth_test_${name} PRIVATE posesynth::plugin_api posesynth_warnings)
  set_target_properties(posesynth_test_${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()
