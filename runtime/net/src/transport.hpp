#pragma once
// What the server and the client agree on below the messages: ENet channels, packet limits and
// the data of a disconnect. Internal to runtime/net.
#include "posesynth/net/messages.hpp"

#include <enet/enet.h>

#include <algorithm>

#include <cstddef>
#include <cstdint>

namespace posesynth::net {

inline constexpr uint8_t kReliable = 0;
inline constexpr uint8_t kStream = 1;
inline constexpr uint8_t kPing = 2;
inline constexpr size_t kChannels = 3;
inline constexpr size_t kMaxPacketBytes = kMaxSceneChunkBytes + 1024;  // anything larger is dropped by ENet
inline constexpr size_t kLockstepRigs = 64;                            // rigs per client kept for lockstep
// While a client's scene is in flight, the server gives it this long before it counts as gone
// (a lost fragment's retransmissions back off, doubling each time): the ceiling of a join's time.
inline constexpr uint32_t kSceneTimeoutMs = 30'000;
// The data of an ENet disconnect: why the peer goes (the receiver logs it).
inline constexpr uint32_t kDisconnectLeave = 0x4c454156;     // "LEAV": a client leaving on purpose
inline constexpr uint32_t kDisconnectReplaced = 0x52504c43;  // "RPLC": a stale connection its client replaced

// ENet doubles a reliable command's retransmission timeout at every loss, without bound: a run of
// lost datagrams on a quiet link (the handshake, the scene's last fragments) then costs seconds.
// Timeouts follow the measured round trip instead: at most twice ENet's first timeout
// (round trip + 4 x its variation), within [100, 500] ms (docs/network.md, "Joining").
// `maxMs`: a lower ceiling (an open handshake has no round trip measured yet).
inline void capRetransmitTimeouts(ENetPeer* peer, uint32_t maxMs = 500) {
    if (!peer) return;
    const uint32_t first = peer->roundTripTime + 4 * peer->roundTripTimeVariance;
    const uint32_t ceiling = std::clamp<uint32_t>(2 * first, std::min<uint32_t>(100, maxMs), maxMs);
    for (ENetListIterator it = enet_list_begin(&peer->sentReliableCommands);
         it != enet_list_end(&peer->sentReliableCommands); it = enet_list_next(it)) {
        auto* command = reinterpret_cast<ENetOutgoingCommand*>(it);
        if (command->roundTripTimeout > ceiling) command->roundTripTimeout = ceiling;
    }
}

}  // namespace posesynth::net
