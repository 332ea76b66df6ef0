# The example converter plugin and two experiments that use it (its converters; its rig source),
# all placed in <build>/plugins/ so that the experiments' relative [plugins] path finds the library.
add_library(posesynth_example_plugin MODULE example_plugin.cpp example_circle.cpp)
target_link_libraries(posesynth_example_plugin PRIVATE posesynth::plugin_api posesynth_warnings)
set_target_properties(posesynth_example_plugin PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/plugins)
configure_file(example_plugin.toml ${PROJECT_BINARY_DIR}/plugins/example_plugin.toml COPYONLY)
configure_file(example_circle.toml ${PROJECT_BINARY_DIR}/plugins/example_circle.toml COPYONLY)
# Installed where posesynth looks for a plugin named by its bare file name (docs/converters.md).
install(TARGETS posesynth_example_plugin LIBRARY DESTINATION lib/posesynth/plugins)
