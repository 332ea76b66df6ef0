#pragma once
// The client's relayed rigs (docs/network.md, "Self view"): the ring of RigRelay messages of recent
// ticks (each rig's age at the tick, for the per-user Pose ages of a server view), and, per rig of
// the graph, the newest rigs received (forwarded on arrival or in a tick's relay) with the rig
// buffer that picks the one a local self view uses. Internal to runtime/net (client.cpp holds one).
#include "posesynth/net/jitter.hpp"
#include "posesynth/net/messages.hpp"

#include <array>
#include <memory>
#include <optional>
#include <span>

namespace posesynth::net {

struct ClientRelay {
    static constexpr size_t kTicks = 16;
    static constexpr size_t kRigsHeld = 16;  // per rig index: 178 ms at 90 Hz, beyond the hold's ceiling
    std::array<RigRelay, kTicks> ring{};
    std::array<bool, kTicks> held{};
    size_t next = 0;

    // One rig index's newest rigs, by sample time (server clock), and its buffer.
    struct Track {
        std::array<RigMessage, kRigsHeld> rigs{};
        std::array<bool, kRigsHeld> held{};
        size_t next = 0;
        RigBufferEstimator buffer;
    };
    std::array<std::unique_ptr<Track>, kMaxUsers> tracks{};  // made at a rig index's first rig
    RigRelay scratch;                                        // the packet being decoded

    // Decodes one RigRelay packet that arrived at `arrivalServerNs` (this host's receive time on
    // the server's clock): a tick's goes into the ring, and every rig it carries (a forwarded one's
    // too) into its rig index's track. False when it is malformed (nothing kept).
    bool onPacket(std::span<const uint8_t> data, int64_t arrivalServerNs);
    // The newest tick evaluated at or before `targetServerNs` (the jitter buffer's target), else
    // the oldest held; null when none is held.
    const RigRelay* at(double targetServerNs) const;
    const RigRelay* forTick(uint32_t tick) const;
    // The rig of `rigIndex` to use at `nowServerNs`: the newest held sampled at or before now minus
    // its buffer's depth, else the oldest held; null when none came.
    const RigMessage* rigAt(uint8_t rigIndex, int64_t nowServerNs) const;
    const RigBufferEstimator* buffer(uint8_t rigIndex) const;
    void reset();

private:
    void keep(const RigMessage& rig, uint8_t rigIndex, int64_t arrivalServerNs);
};

}  // namespace posesynth::net
