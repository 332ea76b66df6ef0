#include "client_relay.hpp"

#include "posesynth/net/session.hpp"

#include <algorithm>

namespace posesynth::net {

// Client's lockstep wait, on its public calls (client.cpp holds the connection's state).
bool Client::waitPosesForTick(uint32_t tick, int64_t deadlineNs, std::span<core::Pose* const> poses) {
    while (!posesForTick(tick, poses)) {
        const int64_t now = monotonicNs();
        if (!connected()) return false;  // the session ended (or the server is gone): no miss
        if (now >= deadlineNs) {
            ++lockstepMisses_;  // the caller shows what it showed last
            holdLockstepTick();  // and the next frame waits for this tick again
            return false;
        }
        // ENet waits in whole milliseconds: 2 ms from now blocks for one (no spinning).
        service(std::min(deadlineNs, now + 2'000'000));
    }
    return true;
}
uint64_t Client::lockstepMisses() const {
    return lockstepMisses_;
}

bool ClientRelay::onPacket(std::span<const uint8_t> data) {
    const size_t slot = next;
    held[slot] = false;
    if (!decode(data, ring[slot])) return false;
    // A repeated tick (a duplicate datagram) replaces nothing: drop the older copy.
    for (size_t i = 0; i < kTicks; ++i)
        if (i != slot && held[i] && ring[i].tick == ring[slot].tick) held[i] = false;
    held[slot] = true;
    next = (next + 1) % kTicks;
    return true;
}

const RigRelay* ClientRelay::at(double targetServerNs) const {
    const RigRelay* before = nullptr;
    const RigRelay* oldest = nullptr;
    for (size_t i = 0; i < kTicks; ++i) {
        if (!held[i]) continue;
        const RigRelay& r = ring[i];
        if (double(r.evalServerNs) <= targetServerNs && (!before || r.evalServerNs > before->evalServerNs)) before = &r;
        if (!oldest || r.evalServerNs < oldest->evalServerNs) oldest = &r;
    }
    return before ? before : oldest;
}

const RigRelay* ClientRelay::forTick(uint32_t tick) const {
    for (size_t i = 0; i < kTicks; ++i)
        if (held[i] && ring[i].tick == tick) return &ring[i];
    return nullptr;
}

}  // namespace posesynth::net
