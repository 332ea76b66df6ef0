# config/: experiment files (TOML via toml++) -> plain structs -> core::Graph. Depends on core.
add_library(posesynth_config STATIC
  src/converter_spec.cpp
  src/experiment.cpp
  src/builtin_converters.cpp
  src/scene_sections.cpp
  src/plugin.cpp
)
add_library(posesynth::config ALIAS posesynth_config)
target_include_directories(posesynth_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_config PUBLIC posesynth::core posesynth::tomlread PRIVATE posesynth::ik tomlplusplus::tomlplusplus posesynth_warnings ${CMAKE_DL_LIBS})

# Converter plugins (plugin.hpp, docs/converters.md "Plugins"). A plugin is a MODULE library built
# against the headers of core and config and linked with none of PoseSynth's libraries: what it
# calls (Converter, ConverterSpec, the registrar) is resolved at load time in the program that
# loads it. posesynth_plugin_api carries the include paths; posesynth_enable_plugins(TARGET) makes
# an executable export every symbol of core and config for its plugins.
add_library(posesynth_plugin_api INTERFACE)
add_library(posesynth::plugin_api ALIAS posesynth_plugin_api)
target_include_directories(posesynth_plugin_api INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                          ${CMAKE_CURRENT_SOURCE_DIR}/tomlread/include
                                                          ${PROJECT_SOURCE_DIR}/runtime/core/include)
target_link_libraries(posesynth_plugin_api INTERFACE glm::glm)

function(posesynth_enable_plugins target)
  set_target_properties(${target} PROPERTIES ENABLE_EXPORTS ON)
  # Whole archives: a plugin may call a core or config function this program itself never uses.
  target_link_options(${target} PRIVATE "LINKER:--whole-archive" "$<TARGET_FILE:posesynth_core>"
                      "$<TARGET_FILE:posesynth_config>" "$<TARGET_FILE:posesynth_tomlread>" "LINKER:--no-whole-archive")
endfunction()

# Headers for plugins built outside this tree (cmake --install): core, tomlread and config.
install(DIRECTORY include/ tomlread/include/ ${PROJECT_SOURCE_DIR}/runtime/core/include/ DESTINATION include)

# The example plugin (config/plugins/example).
add_subdirectory(plugins/example)
