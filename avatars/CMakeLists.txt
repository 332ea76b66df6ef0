# avatars/: avatar assets on the CPU side: the BVH importer and its mapping onto the humanoid,
# procedural mannequins, the poser (Pose -> skinning palette, retargeting), glTF/VRM loading.
# Depends on runtime/core only (no OpenXR/Vulkan).
add_library(posesynth_avatars STATIC
  src/bvh.cpp
  src/bvh_humanoid.cpp
  src/procedural.cpp
  src/poser.cpp
  src/gltf_load.cpp
  src/gltf_file.cpp
  src/gltf_write.cpp
)
add_library(posesynth::avatars ALIAS posesynth_avatars)
target_include_directories(posesynth_avatars PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_avatars PUBLIC posesynth::core PRIVATE TinyGLTF::TinyGLTF posesynth_warnings)
