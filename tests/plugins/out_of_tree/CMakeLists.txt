# A converter plugin's own project, outside the PoseSynth tree (docs/converters.md, "Plugins"):
#   cmake -S . -B build -Dposesynth_DIR=<PoseSynth build folder, or PREFIX/lib/cmake/posesynth>
cmake_minimum_required(VERSION 3.25)
project(lab_plugin LANGUAGES CXX)

find_package(posesynth 0.1 CONFIG REQUIRED)  # posesynth::plugin_api, posesynth_add_plugin()
posesynth_add_plugin(lab_raise lab_raise.cpp)
