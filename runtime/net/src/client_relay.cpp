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
            ++lockstepMisses_;   // the caller shows what it showed last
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

bool ClientRelay::onPacket(std::span<const uint8_t> data, int64_t arrivalServerNs) {
    if (!decode(data, scratch)) return false;
    for (const RelayedRig& r : scratch.rigs)
        if (r.rig) keep(*r.rig, r.rigIndex, arrivalServerNs);
    if (scratch.forwarded) return true;
    const size_t slot = next;
    std::swap(ring[slot], scratch);  // no copy, no allocation: the slot's old vectors become scratch
    // A repeated tick (a duplicate datagram) replaces nothing: drop the older copy.
    for (size_t i = 0; i < kTicks; ++i)
        if (i != slot && held[i] && ring[i].tick == ring[slot].tick) held[i] = false;
    held[slot] = true;
    next = (next + 1) % kTicks;
    return true;
}

void ClientRelay::keep(const RigMessage& rig, uint8_t rigIndex, int64_t arrivalServerNs) {
    if (rigIndex >= kMaxUsers) return;
    if (!tracks[rigIndex]) tracks[rigIndex] = std::make_unique<Track>();  // once per rig of the graph
    Track& t = *tracks[rigIndex];
    for (size_t i = 0; i < kRigsHeld; ++i)
        if (t.held[i] && t.rigs[i].sampleHostNs == rig.sampleHostNs) return;  // held already (a tick's copy)
    t.buffer.arrival(arrivalServerNs, rig.sampleHostNs);
    t.rigs[t.next] = rig;
    t.held[t.next] = true;
    t.next = (t.next + 1) % kRigsHeld;
}

const RigMessage* ClientRelay::rigAt(uint8_t rigIndex, int64_t nowServerNs) const {
    if (rigIndex >= kMaxUsers || !tracks[rigIndex]) return nullptr;
    const Track& t = *tracks[rigIndex];
    const double target = double(nowServerNs) - t.buffer.depthMs() * 1e6;
    const RigMessage* before = nullptr;
    const RigMessage* oldest = nullptr;
    for (size_t i = 0; i < kRigsHeld; ++i) {
        if (!t.held[i]) continue;
        const RigMessage& r = t.rigs[i];
        if (double(r.sampleHostNs) <= target && (!before || r.sampleHostNs > before->sampleHostNs)) before = &r;
        if (!oldest || r.sampleHostNs < oldest->sampleHostNs) oldest = &r;
    }
    return before ? before : oldest;
}

const RigBufferEstimator* ClientRelay::buffer(uint8_t rigIndex) const {
    return rigIndex < kMaxUsers && tracks[rigIndex] ? &tracks[rigIndex]->buffer : nullptr;
}

void ClientRelay::reset() {
    held.fill(false);
    for (auto& t : tracks)
        if (t) {
            t->held.fill(false);
            t->buffer.reset();
        }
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
