# Deliberately broken plugins for the load-error tests (tests/unit/config/test_plugins.cpp,
# test_plugin_rig_sources*.cpp); live_rig_source_plugin is a fine one whose kind is not offline.
foreach(name wrong_abi_plugin taken_name_plugin no_entry_plugin bad_rig_source_plugin live_rig_source_plugin
         abi4_rig_source_plugin)
  add_library(posesynth_test_${name} MODULE ${name}.cpp)
  target_link_libraries(posesynth_test_${name} PRIVATE posesynth::plugin_api posesynth_warnings)
  set_target_properties(posesynth_test_${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()

# The plugin SDK as a plugin author uses it: tests/plugins/out_of_tree is its own CMake project,
# built with find_package(posesynth) against this build folder and against a fresh install of the
# plugin_sdk component, then loaded by posesynth (converters --plugin, evaluate).
foreach(kind build_tree install)
  set(_posesynth_sdk_args -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree -DWORK=${CMAKE_CURRENT_BINARY_DIR}/out_of_tree_${kind}
                          -DPOSESYNTH=$<TARGET_FILE:posesynth> -DCXX=${CMAKE_CXX_COMPILER})
  if(kind STREQUAL "install")
    list(APPEND _posesynth_sdk_args -DINSTALL_FROM=${PROJECT_BINARY_DIR})
  else()
    list(APPEND _posesynth_sdk_args -DPACKAGE_DIR=${PROJECT_BINARY_DIR})
  endif()
  add_test(NAME plugin_sdk_out_of_tree_${kind}
           COMMAND ${CMAKE_COMMAND} ${_posesynth_sdk_args} -P ${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree/build_out_of_tree.cmake)
  set_tests_properties(plugin_sdk_out_of_tree_${kind} PROPERTIES TIMEOUT 300 LABELS plugin_sdk)
endforeach()
