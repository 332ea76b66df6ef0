# render/: the Vulkan renderer (docs in render/README.md). Depends on core and the CPU avatar
# asset types; never sees OpenXR types.

# Shaders: GLSL -> SPIR-V at build time (glslangValidator), then embedded as C++ arrays.
set(render_shaders skinned.vert skinned.frag floor.vert floor.frag mirror.vert mirror.frag panel.vert panel.frag)
set(render_shader_dir ${CMAKE_CURRENT_BINARY_DIR}/shaders)
set(render_shader_headers)
foreach(shader IN LISTS render_shaders)
  string(REPLACE "." "_" stem ${shader})
  # kSkinnedVertSpv from skinned.vert
  string(REPLACE "_" ";" parts ${stem})
  set(symbol "k")
  foreach(part IN LISTS parts)
    string(SUBSTRING ${part} 0 1 first)
    string(TOUPPER ${first} first)
    string(SUBSTRING ${part} 1 -1 rest)
    string(APPEND symbol ${first}${rest})
  endforeach()
  string(APPEND symbol "Spv")
  set(spv ${render_shader_dir}/${stem}.spv)
  set(inc ${render_shader_dir}/${stem}.inc)
  add_custom_command(
    OUTPUT ${inc}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${render_shader_dir}
    COMMAND Vulkan::glslangValidator -V --target-env vulkan1.3 -o ${spv} ${CMAKE_CURRENT_SOURCE_DIR}/shaders/${shader}
    COMMAND ${CMAKE_COMMAND} -DINPUT=${spv} -DOUTPUT=${inc} -DNAME=${symbol} -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_spirv.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/${shader} ${CMAKE_CURRENT_SOURCE_DIR}/shaders/common.glsl
            ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_spirv.cmake
    COMMENT "glslangValidator ${shader} -> ${stem}.inc"
    VERBATIM)
  list(APPEND render_shader_headers ${inc})
endforeach()
add_custom_target(posesynth_render_shaders DEPENDS ${render_shader_headers})

add_library(posesynth_render STATIC
  src/vk_check.cpp
  src/context.cpp
  src/camera.cpp
  src/image_io.cpp
  src/shaders.cpp
  src/renderer.cpp
  src/renderer_scene.cpp
  src/renderer_frame.cpp
  src/renderer_window.cpp
  src/renderer_rebuild.cpp
  src/renderer_warmup.cpp
  src/pipeline_cache.cpp
  src/renderer_ui.cpp
  src/renderer_panel.cpp
  src/headset_panel.cpp
  src/headset_panel_raster.cpp
  ${render_shader_headers}
)
add_library(posesynth::render ALIAS posesynth_render)
add_dependencies(posesynth_render posesynth_render_shaders)
target_include_directories(posesynth_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                           PRIVATE ${render_shader_dir} ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posesynth_render
  PUBLIC posesynth::core posesynth::avatars Vulkan::Vulkan
  PRIVATE posesynth_imgui glfw PNG::PNG posesynth_warnings)
# Vulkan structs are initialised as `VkFooInfo info{VK_STRUCTURE_TYPE_FOO}` (the remaining members
# are zero-initialised by the language); -Wextra would flag every one of them.
target_compile_options(posesynth_render PRIVATE -Wno-missing-field-initializers)
