# config/: experiment files (TOML via toml++) -> plain structs -> core::Graph. Depends on core.
add_library(posesynth_config STATIC
  src/converter_spec.cpp
  src/experiment.cpp
  src/builtin_converters.cpp
  src/scene_sections.cpp
  src/rig_source_kinds.cpp
  src/plugin.cpp
  src/study.cpp
  src/study_order.cpp
)
add_library(posesynth::config ALIAS posesynth_config)
target_include_directories(posesynth_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_config PUBLIC posesynth::core posesynth::tomlread PRIVATE tomlplusplus::tomlplusplus posesynth_warnings ${CMAKE_DL_LIBS})

# Converter plugins (plugin.hpp, docs/converters.md "Plugins"). A plugin is a MODULE library built
# against the headers of core and config and linked with none of PoseSynth's libraries: what it
# calls (Converter, ConverterSpec, the registrar) is resolved at load time in the program that
# loads it. posesynth_plugin_api carries the include paths; posesynth_enable_plugins(TARGET) makes
# an executable export every symbol of core and config for its plugins.
add_library(posesynth_plugin_api INTERFACE)
add_library(posesynth::plugin_api ALIAS posesynth_plugin_api)
target_include_directories(posesynth_plugin_api INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                          $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/tomlread/include>
                                                          $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/runtime/core/include>
                                                          $<INSTALL_INTERFACE:include>)
target_link_libraries(posesynth_plugin_api INTERFACE glm::glm)
target_compile_features(posesynth_plugin_api INTERFACE cxx_std_20)
set_target_properties(posesynth_plugin_api PROPERTIES EXPORT_NAME plugin_api)

function(posesynth_enable_plugins target)
  set_target_properties(${target} PROPERTIES ENABLE_EXPORTS ON)
  # Whole archives: a plugin may call a core or config function this program itself never uses.
  target_link_options(${target} PRIVATE "LINKER:--whole-archive" "$<TARGET_FILE:posesynth_core>"
                      "$<TARGET_FILE:posesynth_config>" "$<TARGET_FILE:posesynth_tomlread>" "LINKER:--no-whole-archive")
endfunction()

# The plugin SDK for plugins built outside this tree: the core, tomlread and config headers and a
# CMake package, posesynthConfig.cmake (find_package(posesynth) -> posesynth::plugin_api and
# posesynth_add_plugin()). Two copies: one in the build folder (-Dposesynth_DIR=<build>) and one
# installed (cmake --install build --prefix P, then -Dposesynth_DIR=P/lib/cmake/posesynth or
# CMAKE_PREFIX_PATH=P). tests/plugins/out_of_tree builds a plugin against both.
include(CMakePackageConfigHelpers)
file(STRINGS include/posesynth/config/plugin.hpp _posesynth_abi REGEX "^#define POSESYNTH_PLUGIN_ABI_VERSION")
string(REGEX REPLACE ".* ([0-9]+)u?$" "\\1" POSESYNTH_PLUGIN_ABI_VERSION "${_posesynth_abi}")
install(DIRECTORY include/ tomlread/include/ ${PROJECT_SOURCE_DIR}/runtime/core/include/ DESTINATION include COMPONENT plugin_sdk)
install(TARGETS posesynth_plugin_api EXPORT posesynthTargets COMPONENT plugin_sdk)
install(EXPORT posesynthTargets NAMESPACE posesynth:: DESTINATION lib/cmake/posesynth COMPONENT plugin_sdk)
export(EXPORT posesynthTargets NAMESPACE posesynth:: FILE ${PROJECT_BINARY_DIR}/posesynthTargets.cmake)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/posesynthConfigVersion.cmake COMPATIBILITY SameMinorVersion)
# Installed: the executable under the prefix.
set(POSESYNTH_EXECUTABLE_PATH bin/posesynth)
configure_package_config_file(cmake/posesynthConfig.cmake.in ${PROJECT_BINARY_DIR}/install-config/posesynthConfig.cmake
                              INSTALL_DESTINATION lib/cmake/posesynth PATH_VARS POSESYNTH_EXECUTABLE_PATH)
install(FILES ${PROJECT_BINARY_DIR}/install-config/posesynthConfig.cmake ${PROJECT_BINARY_DIR}/posesynthConfigVersion.cmake
        DESTINATION lib/cmake/posesynth COMPONENT plugin_sdk)
# Build tree: the executable in <build>/bin.
set(POSESYNTH_EXECUTABLE_PATH ${PROJECT_BINARY_DIR}/bin/posesynth)
configure_package_config_file(cmake/posesynthConfig.cmake.in ${PROJECT_BINARY_DIR}/posesynthConfig.cmake
                              INSTALL_DESTINATION ${PROJECT_BINARY_DIR} PATH_VARS POSESYNTH_EXECUTABLE_PATH
                              INSTALL_PREFIX ${PROJECT_BINARY_DIR})

# The example plugin (config/plugins/example).
add_subdirectory(plugins/example)
