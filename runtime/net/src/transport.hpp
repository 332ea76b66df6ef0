#pragma once
// What the server and the client agree on below the messages: ENet channels, packet limits and
// the data of a disconnect. Internal to runtime/net.
#include "posesynth/net/messages.hpp"

#include <cstddef>
#include <cstdint>

namespace posesynth::net {

inline constexpr uint8_t kReliable = 0;
inline constexpr uint8_t kStream = 1;
inline constexpr uint8_t kPing = 2;
inline constexpr size_t kChannels = 3;
inline constexpr size_t kMaxPacketBytes = kMaxSceneChunkBytes + 1024;  // anything larger is dropped by ENet
inline constexpr size_t kLockstepRigs = 64;                            // rigs per client kept for lockstep
// The data of an ENet disconnect: why the peer goes (the receiver logs it).
inline constexpr uint32_t kDisconnectLeave = 0x4c454156;     // "LEAV": a client leaving on purpose
inline constexpr uint32_t kDisconnectReplaced = 0x52504c43;  // "RPLC": a stale connection its client replaced

}  // namespace posesynth::net
