#pragma once
// The client's ring of RigRelay messages (docs/network.md, "Self view"): the rigs that fed each
// recent tick, for a client that evaluates the graph itself (self_view = "local") and for the
// per-user Pose ages. Internal to runtime/net (client.cpp holds one).
#include "posesynth/net/messages.hpp"

#include <array>
#include <optional>
#include <span>

namespace posesynth::net {

struct ClientRelay {
    static constexpr size_t kTicks = 16;
    std::array<RigRelay, kTicks> ring{};
    std::array<bool, kTicks> held{};
    size_t next = 0;

    // Decodes one RigRelay packet into the ring; false when it is malformed (nothing kept).
    bool onPacket(std::span<const uint8_t> data);
    // The newest tick evaluated at or before `targetServerNs` (the jitter buffer's target), else
    // the oldest held; null when none is held.
    const RigRelay* at(double targetServerNs) const;
    const RigRelay* forTick(uint32_t tick) const;
    void reset() { held.fill(false); }
};

}  // namespace posesynth::net
