# Builds tests/plugins/out_of_tree as a plugin author would, with find_package(posesynth) against
# PACKAGE_DIR (a build folder, or an install prefix's lib/cmake/posesynth), then loads it into
# POSESYNTH and evaluates an experiment that uses its type.
# cmake -DSOURCE=... -DWORK=... -DPACKAGE_DIR=... -DPOSESYNTH=... -DCXX=... [-DINSTALL_FROM=build dir] -P build_out_of_tree.cmake
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
if(INSTALL_FROM)
  execute_process(COMMAND ${CMAKE_COMMAND} --install ${INSTALL_FROM} --prefix ${WORK}/prefix --component plugin_sdk
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "cmake --install failed (${rc}):\n${out}\n${err}")
  endif()
  set(PACKAGE_DIR ${WORK}/prefix/lib/cmake/posesynth)
  if(NOT EXISTS ${PACKAGE_DIR}/posesynthConfig.cmake)
    message(FATAL_ERROR "the install has no ${PACKAGE_DIR}/posesynthConfig.cmake")
  endif()
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/build -Dposesynth_DIR=${PACKAGE_DIR}
                        -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_BUILD_TYPE=RelWithDebInfo
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring the plugin with find_package(posesynth) failed (${rc}):\n${out}\n${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK}/build RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building the plugin failed (${rc}):\n${out}\n${err}")
endif()
configure_file(${SOURCE}/lab_raise.toml ${WORK}/build/lab_raise.toml COPYONLY)
execute_process(COMMAND ${POSESYNTH} converters --plugin ${WORK}/build/liblab_raise.so
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0 OR NOT out MATCHES "lab_raise +lab plugin: the input Pose, lifted")
  message(FATAL_ERROR "posesynth converters --plugin did not list lab_raise (${rc}):\n${out}\n${err}")
endif()
execute_process(COMMAND ${POSESYNTH} evaluate ${WORK}/build/lab_raise.toml --frames 2 --poses lifted --csv ${WORK}/lifted.csv
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "evaluate with the plugin failed (${rc}):\n${out}\n${err}")
endif()
file(STRINGS ${WORK}/lifted.csv anchor REGEX "^0,.*,lifted,@anchor,")
if(NOT anchor MATCHES ",0\\.250*(,|$)")
  message(FATAL_ERROR "the plugin's Pose is not lifted by 0.25 m: ${anchor}")
endif()
message(STATUS "out-of-tree plugin built against ${PACKAGE_DIR} and evaluated")
