# runtime/net: the multi-user wire format (bit packing, quantisation, messages, the Pose frame
# codec). Pure and deterministic: depends on runtime/core only; the transport lives above it.
add_library(posesynth_net STATIC
  src/bitstream.cpp
  src/quantise.cpp
  src/messages.cpp
  src/pose_codec.cpp
)
add_library(posesynth::net ALIAS posesynth_net)
target_include_directories(posesynth_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(posesynth_net PUBLIC posesynth::core PRIVATE posesynth_warnings)
