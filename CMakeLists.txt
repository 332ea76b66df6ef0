cmake_minimum_required(VERSION 3.25)
project(PoseSynth VERSION 0.1.0 DESCRIPTION "OpenXR application runtime for avatar-embodiment research" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Static module libraries are also linked into the simulated OpenXR runtime (a shared library).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(POSESYNTH_WERROR "Treat warnings in project code as errors" OFF)
option(POSESYNTH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(POSESYNTH_BENCHMARKS "Build the Google Benchmark programs" ON)

# Warning flags for project code only (third-party headers come in as SYSTEM includes).
add_library(posesynth_warnings INTERFACE)
target_compile_options(posesynth_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(POSESYNTH_WERROR)
  target_compile_options(posesynth_warnings INTERFACE -Werror)
endif()

if(POSESYNTH_SANITIZE)
  # GCC's "undefined" leaves out float-cast-overflow: a double too large for the integer or float
  # it is converted to (e.g. a version of 1e308) would go unnoticed without it.
  add_compile_options(-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow)
endif()

find_package(glm CONFIG REQUIRED)
find_package(tomlplusplus CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenXR CONFIG REQUIRED)   # OpenXR::openxr_loader, OpenXR::headers (Debian 1.0.20)
find_package(Vulkan REQUIRED)          # Vulkan::Vulkan, Vulkan::glslangValidator
find_package(TinyGLTF CONFIG REQUIRED) # TinyGLTF::TinyGLTF (shared library on Debian)
find_package(glfw3 CONFIG REQUIRED)    # glfw
find_package(PNG REQUIRED)             # PNG::PNG
find_package(nlohmann_json CONFIG REQUIRED)  # nlohmann_json::nlohmann_json
# Dear ImGui (Debian libimgui-dev 1.86): one static library with the GLFW and Vulkan backends and
# no CMake package, imported by hand. It needs stb_truetype/stb_rect_pack from libstb; link order
# imgui, then Vulkan, GLFW, stb.
find_path(POSESYNTH_IMGUI_INCLUDE_DIR imgui.h PATH_SUFFIXES imgui REQUIRED)
find_library(POSESYNTH_IMGUI_LIBRARY NAMES libimgui.a imgui REQUIRED)
find_library(POSESYNTH_STB_LIBRARY NAMES stb REQUIRED)
add_library(posesynth_imgui INTERFACE IMPORTED)
set_target_properties(posesynth_imgui PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "${POSESYNTH_IMGUI_INCLUDE_DIR};${POSESYNTH_IMGUI_INCLUDE_DIR}/backends"
  INTERFACE_LINK_LIBRARIES "${POSESYNTH_IMGUI_LIBRARY};Vulkan::Vulkan;glfw;${POSESYNTH_STB_LIBRARY}")

# Module DAG (docs/architecture.md): core <- {ik, avatars, net, recording, tomlread} <- {config, xr, xr/sim, render} <- runtime/app;
# ik's converter factory (runtime/ik/converter, posesynth::ik_converter) <- {ik, config}, linked whole by runtime/app.
# Nothing links upward.
add_subdirectory(runtime/core)
add_subdirectory(avatars)
add_subdirectory(runtime/ik)
add_subdirectory(runtime/net)  # the multi-user wire format (core only)
add_subdirectory(runtime/recording)  # the session recording format and reader (core only)
add_subdirectory(config/tomlread)  # TOML reading shared by config and xr/sim (core only)
add_subdirectory(config)
add_subdirectory(xr)       # the application side of OpenXR, and xr/sim (the simulated runtime)
add_subdirectory(render)   # the Vulkan renderer
add_subdirectory(runtime/app)

enable_testing()
add_subdirectory(tests)
