#pragma once
// What the server and the client agree on below the messages: ENet channels, packet limits and
// the data of a disconnect. Internal to runtime/net.
#include "posesynth/net/messages.hpp"

#include <enet/enet.h>
#include <enet/time.h>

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
// While joining, timeouts follow the measured round trip instead (docs/network.md, "Joining"):
// - a fragment (the scene): ENet's first timeout (round trip + 4 x its variation) every time,
//   within [kMinRetransmitMs, maxMs], where ENet would double it at every loss;
// - a small command (the handshake's messages, the state after the Welcome): resent every
//   kHandshakeResendMs, whatever the round trip. These are a few hundred bytes, so resending them
//   more often than the round trip costs a few kB/s, and a run of lost datagrams (a burst of Wi-Fi
//   interference) costs one resend interval after it ends instead of a doubled timeout.
// `maxMs`: a lower ceiling (an open handshake has no round trip measured yet).
inline constexpr uint32_t kHandshakeResendMs = 30;
inline constexpr uint32_t kMinRetransmitMs = 60;
inline void capRetransmitTimeouts(ENetPeer* peer, uint32_t maxMs = 500, uint32_t smallMs = kHandshakeResendMs) {
    if (!peer) return;
    const uint32_t first = peer->roundTripTime + 4 * peer->roundTripTimeVariance;
    const uint32_t ceiling = std::clamp<uint32_t>(first, std::min<uint32_t>(kMinRetransmitMs, maxMs), maxMs);
    for (ENetListIterator it = enet_list_begin(&peer->sentReliableCommands);
         it != enet_list_end(&peer->sentReliableCommands); it = enet_list_next(it)) {
        auto* command = reinterpret_cast<ENetOutgoingCommand*>(it);
        const bool fragment =
            (command->command.header.command & ENET_PROTOCOL_COMMAND_MASK) == ENET_PROTOCOL_COMMAND_SEND_FRAGMENT;
        const uint32_t limit = fragment ? ceiling : std::min(smallMs, ceiling);
        if (command->roundTripTimeout > limit) command->roundTripTimeout = limit;
        // ENet looks at its sent commands only at nextTimeout (set from the timeout a command had
        // when it was sent): bring it forward, or the shorter timeout waits for the longer one.
        const uint32_t due = command->sentTime + command->roundTripTimeout;
        if (ENET_TIME_LESS(due, peer->nextTimeout)) peer->nextTimeout = due;
    }
}

// Whether any reliable command of `channel` up to sequence number `last` (as ENet numbered them
// when they were queued) is still queued or unacknowledged.
inline bool reliableDataPending(ENetPeer* peer, uint8_t channel, uint16_t last) {
    for (ENetList* list : {&peer->sentReliableCommands, &peer->outgoingCommands})
        for (ENetListIterator it = enet_list_begin(list); it != enet_list_end(list); it = enet_list_next(it)) {
            const auto* command = reinterpret_cast<const ENetOutgoingCommand*>(it);
            if (!(command->command.header.command & ENET_PROTOCOL_COMMAND_FLAG_ACKNOWLEDGE) ||
                command->command.header.channelID != channel)
                continue;
            if (int16_t(uint16_t(command->reliableSequenceNumber - last)) <= 0) return true;  // wrapping
        }
    return false;
}
inline uint16_t lastReliableSequence(const ENetPeer* peer, uint8_t channel) {
    return channel < peer->channelCount ? peer->channels[channel].outgoingReliableSequenceNumber : 0;
}

// The scene's window: ENet keeps at most 64 KiB of reliable data in flight, and a lost fragment
// holds its share of it until it is resent, so on a lossy link the scene crawled at a few hundred
// kB/s. While a scene is in flight the server lets kSceneRateCeiling x the round trip be in
// flight (at least ENet's 64 KiB, at most kMaxSceneWindowBytes): the scene's rate stays under
// the ceiling (8 MB/s, 64 Mbit/s) on any link whose round trip is over 8 ms, and a lost fragment
// no longer stalls the others.
inline constexpr uint64_t kSceneRateCeiling = 8'000'000;  // bytes per second
inline constexpr uint32_t kMaxSceneWindowBytes = 2u << 20;
inline uint32_t sceneWindowBytes(const ENetPeer* peer) {
    const uint64_t w = kSceneRateCeiling * std::max<uint32_t>(peer->roundTripTime, 1) / 1000;
    return uint32_t(std::clamp<uint64_t>(w, ENET_PROTOCOL_MAXIMUM_WINDOW_SIZE, kMaxSceneWindowBytes));
}

}  // namespace posesynth::net
