#include "admission.hpp"

#include "posesynth/net/session.hpp"

#include "transport.hpp"

#include <arpa/inet.h>

#include <mutex>
#include <utility>

namespace posesynth::net {

namespace {

constexpr int64_t kReportPeriodNs = 10'000'000'000;

// ENet's intercept callback has no user pointer: hosts are found here.
std::mutex& registryMutex() {
    static std::mutex m;
    return m;
}
std::vector<std::pair<ENetHost*, PendingHandshakes*>>& registry() {
    static std::vector<std::pair<ENetHost*, PendingHandshakes*>> r;
    return r;
}

bool isPending(const ENetPeer& p) {
    return p.state == ENET_PEER_STATE_ACKNOWLEDGING_CONNECT;
}

}  // namespace

const char* dropReasonName(DropReason reason) {
    switch (reason) {
        case DropReason::PendingPerAddress:
            return "connection packet dropped: too many open handshakes from its address";
        case DropReason::PendingTotal:
            return "connection packet dropped: too many open handshakes";
        case DropReason::HandshakeIncomplete:
            return "handshake not completed within the deadline (forged or lost)";
        case DropReason::NoHello:
            return "connected but no hello within the deadline";
        case DropReason::NoAuth:
            return "hello but no auth within the deadline";
        case DropReason::Crowded:
            return "unauthenticated connection dropped for a newer one";
        case DropReason::StaleReplaced:
            return "stale connection retired: its client came back";
        case DropReason::RefusedVersion:
            return "refused: protocol version mismatch";
        case DropReason::RefusedKey:
            return "refused: wrong session key";
        case DropReason::RefusedFull:
            return "refused: server full";
        case DropReason::RefusedUnknownUser:
            return "refused: unknown user";
        case DropReason::RefusedTaken:
            return "refused: user already taken";
        case DropReason::RefusedMalformed:
            return "refused: malformed message";
        case DropReason::RefusedOther:
            return "refused: other";
        case DropReason::Count:
            break;
    }
    return "unknown";
}

void DropCounter::count(DropReason reason, int64_t nowNs, const std::string& detail) {
    const size_t i = size_t(reason);
    ++totals_[i];
    ++unreported_[i];
    if (totals_[i] == 1) {
        if (log_)
            log_(std::string(dropReasonName(reason)) + (detail.empty() ? "" : " (" + detail + ")") +
                 "; further ones are counted and reported every 10 s");
        unreported_[i] = 0;
        lastLogNs_[i] = nowNs;
        return;
    }
    flush(nowNs);
}

void DropCounter::flush(int64_t nowNs, bool force) {
    for (size_t i = 0; i < totals_.size(); ++i) {
        if (unreported_[i] == 0 || (!force && nowNs - lastLogNs_[i] < kReportPeriodNs)) continue;
        if (log_)
            log_(std::to_string(unreported_[i]) + " more: " + dropReasonName(DropReason(i)) + " (" +
                 std::to_string(totals_[i]) + " in all)");
        unreported_[i] = 0;
        lastLogNs_[i] = nowNs;
    }
}

PendingHandshakes::PendingHandshakes(ENetHost* host, const AdmissionLimits& limits, DropCounter& drops)
    : host_(host), limits_(limits), drops_(drops), connectId_(host->peerCount, 0), since_(host->peerCount, 0) {
    {
        std::lock_guard lock(registryMutex());
        registry().emplace_back(host, this);
    }
    host_->intercept = &PendingHandshakes::intercept;
}

PendingHandshakes::~PendingHandshakes() {
    host_->intercept = nullptr;
    std::lock_guard lock(registryMutex());
    auto& r = registry();
    for (size_t i = 0; i < r.size(); ++i)
        if (r[i].second == this) {
            r.erase(r.begin() + ptrdiff_t(i));
            break;
        }
}

void PendingHandshakes::track(int64_t nowNs) {
    for (size_t i = 0; i < host_->peerCount; ++i) {
        const ENetPeer& p = host_->peers[i];
        if (!isPending(p)) continue;
        if (since_[i] == 0 || connectId_[i] != p.connectID) {
            connectId_[i] = p.connectID;
            since_[i] = nowNs;
        }
    }
}

void PendingHandshakes::expire(int64_t nowNs) {
    track(nowNs);
    for (size_t i = 0; i < host_->peerCount; ++i) {
        ENetPeer& p = host_->peers[i];
        if (!isPending(p)) continue;
        if (nowNs - since_[i] < limits_.handshakeDeadlineNs) {
            // The server's reply (a small command) is resent every 50 ms: a forged address hears
            // from it at most 20 times before the deadline.
            capRetransmitTimeouts(&p, 200, 50);
            continue;
        }
        enet_peer_reset(&p);  // nothing goes on the wire: a forged address never hears of it
        since_[i] = 0;
        drops_.count(DropReason::HandshakeIncomplete, nowNs);
    }
}

int64_t PendingHandshakes::openedNs(const ENetPeer* peer) const {
    const size_t i = size_t(peer - host_->peers);
    if (i >= host_->peerCount || connectId_[i] != peer->connectID) return 0;
    return since_[i];
}

ENetPeer* PendingHandshakes::oldestPending(const ENetAddress* from, int64_t nowNs, size_t& count) {
    ENetPeer* oldest = nullptr;
    int64_t oldestSince = nowNs;
    count = 0;
    for (size_t i = 0; i < host_->peerCount; ++i) {
        ENetPeer& p = host_->peers[i];
        if (!isPending(p) || (from && p.address.host != from->host)) continue;
        ++count;
        if (since_[i] <= oldestSince) {
            oldestSince = since_[i];
            oldest = &p;
        }
    }
    if (oldest && nowNs - oldestSince < limits_.minEvictAgeNs) return nullptr;
    return oldest;
}

bool PendingHandshakes::admit(const ENetAddress& from, int64_t nowNs) {
    expire(nowNs);
    // A repeated connection packet of a handshake already open: ENet answers it itself.
    for (size_t i = 0; i < host_->peerCount; ++i) {
        const ENetPeer& p = host_->peers[i];
        if (isPending(p) && p.address.host == from.host && p.address.port == from.port) return true;
    }
    size_t count = 0;
    ENetPeer* oldest = oldestPending(&from, nowNs, count);
    if (count >= limits_.maxPendingPerAddress) {
        if (!oldest) {
            drops_.count(DropReason::PendingPerAddress, nowNs);
            return false;
        }
        enet_peer_reset(oldest);
        drops_.count(DropReason::HandshakeIncomplete, nowNs, "evicted for a newer connection");
    }
    oldest = oldestPending(nullptr, nowNs, count);
    if (count >= limits_.maxPending) {
        if (!oldest) {
            drops_.count(DropReason::PendingTotal, nowNs);
            return false;
        }
        enet_peer_reset(oldest);
        drops_.count(DropReason::HandshakeIncomplete, nowNs, "evicted for a newer connection");
    }
    return true;
}

int PendingHandshakes::intercept(ENetHost* host, ENetEvent*) {
    // Only datagrams addressed to no peer (peer ID 0xFFF) can open a connection; everything else
    // goes to ENet unchanged.
    if (host->receivedDataLength < 2) return 0;
    const uint16_t peerId = uint16_t((host->receivedData[0] << 8) | host->receivedData[1]);
    if ((peerId & ~uint16_t(ENET_PROTOCOL_HEADER_FLAG_MASK | ENET_PROTOCOL_HEADER_SESSION_MASK)) !=
        ENET_PROTOCOL_MAXIMUM_PEER_ID)
        return 0;
    PendingHandshakes* self = nullptr;
    {
        std::lock_guard lock(registryMutex());
        for (auto& [h, p] : registry())
            if (h == host) self = p;
    }
    if (!self) return 0;
    return self->admit(host->receivedAddress, monotonicNs()) ? 0 : 1;
}

}  // namespace posesynth::net
