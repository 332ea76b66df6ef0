# config/tomlread: reading PoseSynth's TOML files (diagnostics with file:line:column, the opaque
# Node, the number / vector / rotation checks). Core and toml++ only, so that both config
# (experiment files) and xr/sim (motion files) read TOML the same way.
add_library(posesynth_tomlread STATIC src/reader.cpp)
add_library(posesynth::tomlread ALIAS posesynth_tomlread)
target_include_directories(posesynth_tomlread PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_tomlread PUBLIC posesynth::core PRIVATE tomlplusplus::tomlplusplus posesynth_warnings)
