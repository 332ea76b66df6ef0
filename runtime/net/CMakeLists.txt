# runtime/net: the multi-user wire format (bit packing, quantisation, messages, the Pose frame
# codec). Pure and deterministic: depends on runtime/core only; the transport lives above it.
add_library(posesynth_net STATIC
  src/bitstream.cpp
  src/quantise.cpp
  src/messages.cpp
  src/messages_rig.cpp
  src/messages_session.cpp
  src/messages_relay.cpp
  src/pose_codec.cpp
  src/session_key.cpp
  src/server.cpp
  src/server_handshake.cpp
  src/admission.cpp
  src/client.cpp
  src/client_poses.cpp
  src/client_relay.cpp
  src/jitter.cpp
)
add_library(posesynth::net ALIAS posesynth_net)
target_include_directories(posesynth_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# The transport (ENet) and the session key (libsodium), from Debian's libenet-dev and libsodium-dev.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ENET REQUIRED IMPORTED_TARGET GLOBAL libenet)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
target_link_libraries(posesynth_net PUBLIC posesynth::core PRIVATE PkgConfig::ENET PkgConfig::SODIUM posesynth_warnings)
