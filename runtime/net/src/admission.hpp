#pragma once
// Stray traffic costs nothing (docs/network.md, "Stray traffic"): ENet accepts a connection before
// PoseSynth authenticates it, so the server bounds what unauthenticated peers may hold. Here:
// the handshakes ENet itself has open (a forged connection packet opens one that never completes)
// are capped per address and in total, checked on every connection packet before ENet sees it, and
// reset after a deadline; and every refusal and drop is counted by reason and logged once per
// reason, then at most every 10 s with the count since. Internal to runtime/net.
#include <enet/enet.h>

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace posesynth::net {

enum class DropReason : uint8_t {
    PendingPerAddress,    // a connection packet while its address had its maximum of open handshakes
    PendingTotal,         // a connection packet while the server had its maximum of open handshakes
    HandshakeIncomplete,  // ENet's handshake did not complete within the deadline (forged, or lost)
    NoHello,              // connected but sent no Hello within the deadline
    NoAuth,               // sent a Hello but no Auth within the deadline
    Crowded,              // unauthenticated, dropped for a newer connection (too many from its address or in all)
    StaleReplaced,        // a client's old connection, retired when the client came back with its token
    RefusedVersion,
    RefusedKey,
    RefusedFull,
    RefusedUnknownUser,
    RefusedTaken,
    RefusedMalformed,
    RefusedOther,
    Count
};
const char* dropReasonName(DropReason reason);  // "no hello within the deadline", ...

struct AdmissionLimits {
    int64_t handshakeDeadlineNs = 1'000'000'000;  // ENet handshake, and connect -> Hello
    int64_t authDeadlineNs = 3'000'000'000;       // connect -> Auth (a Hello was sent: a lossy link gets longer)
    size_t maxPending = 16;                       // open ENet handshakes, and unauthenticated peers, each
    size_t maxPendingPerAddress = 4;
    int64_t minEvictAgeNs = 100'000'000;  // an open handshake younger than this is never evicted for a newer one
};

class DropCounter {
public:
    explicit DropCounter(std::function<void(const std::string&)> log) : log_(std::move(log)) {}
    void count(DropReason reason, int64_t nowNs, const std::string& detail = {});
    // Logs the counts not yet reported once 10 s have passed since a reason's last line.
    void flush(int64_t nowNs, bool force = false);
    uint64_t total(DropReason reason) const { return totals_[size_t(reason)]; }

private:
    std::function<void(const std::string&)> log_;
    std::array<uint64_t, size_t(DropReason::Count)> totals_{};
    std::array<uint64_t, size_t(DropReason::Count)> unreported_{};
    std::array<int64_t, size_t(DropReason::Count)> lastLogNs_{};
};

// The handshakes ENet has open on `host` (peers in ACKNOWLEDGING_CONNECT): bounded and expired.
class PendingHandshakes {
public:
    PendingHandshakes(ENetHost* host, const AdmissionLimits& limits, DropCounter& drops);
    ~PendingHandshakes();
    PendingHandshakes(const PendingHandshakes&) = delete;
    PendingHandshakes& operator=(const PendingHandshakes&) = delete;

    // Resets the handshakes older than the deadline (call with the host's mutex held).
    void expire(int64_t nowNs);
    // When the handshake of `peer` (a peer ENet connected just now) was first seen: its first
    // connection packet, to within one service of the host; 0 when unknown.
    int64_t openedNs(const ENetPeer* peer) const;

private:
    static int intercept(ENetHost* host, ENetEvent* event);
    bool admit(const ENetAddress& from, int64_t nowNs);  // false: drop the connection packet
    void track(int64_t nowNs);                           // notes the start of every open handshake
    ENetPeer* oldestPending(const ENetAddress* from, int64_t nowNs, size_t& count);

    ENetHost* host_;
    AdmissionLimits limits_;
    DropCounter& drops_;
    std::vector<uint32_t> connectId_;  // per peer slot: the handshake whose start is in since_
    std::vector<int64_t> since_;
};

}  // namespace posesynth::net
