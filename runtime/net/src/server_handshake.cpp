// The server's connections: admission of unauthenticated peers (deadlines, limits), the handshake,
// a client coming back with its token, the scene, the current state, and leaving.
#include "server_impl.hpp"

#include <algorithm>
#include <cstdio>

namespace posesynth::net {

namespace {

DropReason refusalReason(RefuseReason r) {
    switch (r) {
        case RefuseReason::VersionMismatch:
            return DropReason::RefusedVersion;
        case RefuseReason::BadKey:
            return DropReason::RefusedKey;
        case RefuseReason::ServerFull:
            return DropReason::RefusedFull;
        case RefuseReason::UnknownUser:
            return DropReason::RefusedUnknownUser;
        case RefuseReason::UserTaken:
            return DropReason::RefusedTaken;
        case RefuseReason::Malformed:
            return DropReason::RefusedMalformed;
        case RefuseReason::Other:
            break;
    }
    return DropReason::RefusedOther;
}

constexpr int64_t kClosingGraceNs = 1'000'000'000;  // a refused peer's last messages get this long

}  // namespace

void Server::Impl::refuse(Peer& p, RefuseReason reason, const std::string& text) {
    if (reason == RefuseReason::Malformed) malformed(p);
    Refuse r;
    r.reason = reason;
    r.text = text.substr(0, kMaxTextBytes);
    sendMessage(p, r);
    drops.count(refusalReason(reason), monotonicNs(), who(p.peer) + ": " + text);
    // The client disconnects when it reads the refusal; past the grace the peer is forgotten
    // silently (expire): no disconnect of the server's to an address the client may be connecting
    // from again (it retries a refusal as "user taken" from the same socket).
    p.closing = true;
    p.closingSinceNs = monotonicNs();
}

void Server::Impl::onConnect(ENetPeer* e) {
    enet_peer_timeout(e, 0, uint32_t(options.timeoutSeconds * 500), uint32_t(options.timeoutSeconds * 1000));
    enet_peer_throttle_configure(e, ENET_PEER_PACKET_THROTTLE_INTERVAL, ENET_PEER_PACKET_THROTTLE_SCALE, 0);
    const int64_t now = monotonicNs();
    // Unauthenticated peers are bounded per address and in all: the oldest goes for the newcomer.
    for (int pass = 0; pass < 2; ++pass) {
        Peer* oldest = nullptr;
        size_t count = 0;
        for (auto& q : peers) {
            if (q->state == State::Streaming || q->closing) continue;
            if (pass == 0 && q->peer->address.host != e->address.host) continue;
            ++count;
            // Those that sent no Hello go first, then the oldest.
            auto rank = [](const Peer& x) { return std::make_pair(x.state == State::AwaitAuth, x.connectedNs); };
            if (!oldest || rank(*q) < rank(*oldest)) oldest = q.get();
        }
        const size_t cap = pass == 0 ? limits.maxPendingPerAddress : limits.maxPending;
        if (oldest && count >= cap) drop(*oldest, DropReason::Crowded);
    }
    auto p = std::make_unique<Peer>();
    p->peer = e;
    p->connectedNs = now;
    p->firstPacketNs = pending->openedNs(e);
    if (p->firstPacketNs == 0 || p->firstPacketNs > now) p->firstPacketNs = now;
    p->baseWindow = e->windowSize;
    peers.push_back(std::move(p));
}

// Another ENet connection (or open handshake) at the same address and port as `peer`: the same
// client's socket connecting again (or, behind a relay or NAT, whoever has that mapping now).
bool Server::Impl::addressInUse(const ENetPeer* peer) const {
    for (size_t i = 0; i < host->peerCount; ++i) {
        const ENetPeer& q = host->peers[i];
        if (&q != peer && q.state != ENET_PEER_STATE_DISCONNECTED && q.address.host == peer->address.host &&
            q.address.port == peer->address.port)
            return true;
    }
    return false;
}

void Server::Impl::drop(Peer& p, DropReason reason, uint32_t data) {
    drops.count(reason, monotonicNs(), who(p.peer));
    freeUser(p, dropReasonName(reason));
    // No event follows either way: forget the peer here. A disconnect goes to the peer's address
    // and port, and ENet's 2-bit session ID (unchecked while connecting) cannot tell a newer
    // connection there from this one: where another connection shares them, the disconnect would
    // end that one, so this peer is reset without a word.
    if (addressInUse(p.peer))
        enet_peer_reset(p.peer);
    else
        enet_peer_disconnect_now(p.peer, data);
    Peer* gone = &p;
    peers.erase(std::remove_if(peers.begin(), peers.end(), [&](const auto& q) { return q.get() == gone; }),
                peers.end());
}

void Server::Impl::expire(int64_t nowNs) {
    pending->expire(nowNs);
    // While joining (handshake, scene); a streaming peer keeps ENet's doubling, whose limit is
    // what notices a vanished client within the timeout.
    for (auto& p : peers)
        if (p->state != State::Streaming || p->joinOpen) capRetransmitTimeouts(p->peer);
    for (auto& p : peers) joinProgress(*p, nowNs);
    for (size_t i = 0; i < peers.size();) {
        Peer& p = *peers[i];
        std::optional<DropReason> why;
        if (p.closing && p.user < 0 && nowNs - p.closingSinceNs > kClosingGraceNs)
            why = DropReason::Count;
        else if (!p.closing && p.state == State::AwaitHello && nowNs - p.connectedNs > limits.handshakeDeadlineNs)
            why = DropReason::NoHello;
        else if (!p.closing && p.state == State::AwaitAuth && nowNs - p.connectedNs > limits.authDeadlineNs)
            why = DropReason::NoAuth;
        if (!why) {
            ++i;
            continue;
        }
        if (*why == DropReason::Count) {  // refused or left and still there: its counts are done
            enet_peer_reset(p.peer);      // silently: its client has gone or is connecting afresh (refuse)
            peers.erase(peers.begin() + ptrdiff_t(i));
            continue;
        }
        drop(p, *why);
    }
    drops.flush(nowNs);
}

void Server::Impl::joinProgress(Peer& p, int64_t nowNs) {
    if (!p.joinOpen) return;
    if (p.sceneInFlight) p.peer->windowSize = std::max(p.baseWindow, sceneWindowBytes(p.peer));  // transport.hpp
    if (reliableDataPending(p.peer, kReliable, p.joinLastSequence)) return;
    // Delivered: ENet's window and the session's timeout again.
    p.joinOpen = false;
    if (p.sceneInFlight) {
        p.sceneInFlight = false;
        p.peer->windowSize = p.baseWindow;
        enet_peer_timeout(p.peer, 0, uint32_t(options.timeoutSeconds * 500), uint32_t(options.timeoutSeconds * 1000));
    }
    if (p.user < 0) return;
    User& u = users[size_t(p.user)];
    const double ms = double(nowNs - p.firstPacketNs) * 1e-6;
    u.record.joinMs.push_back(ms);
    char text[32];
    std::snprintf(text, sizeof text, "%.0f ms", ms);
    log("user " + u.slot.name + ": join took " + text + " (first connection packet to " +
        (u.record.lastSceneBytes ? "the scene" : "the state") + " delivered, " +
        std::to_string(u.record.lastSceneBytes) + " scene bytes)");
}

void Server::Impl::freeUser(Peer& p, const char* why) {
    if (p.user < 0) return;
    User& u = users[size_t(p.user)];
    const int64_t now = monotonicNs();
    u.record.connectedSeconds += double(now - u.sinceNs) * 1e-9;
    LinkStats& r = u.record.link;
    r.packetsSent += p.stats.packetsSent;
    r.packetsReceived += p.stats.packetsReceived;
    r.packetsLost += p.stats.packetsLost;
    r.bytesSent += p.stats.bytesSent;
    r.bytesReceived += p.stats.bytesReceived;
    r.malformed += p.stats.malformed;
    r.roundTripMs = double(p.peer->roundTripTime);
    r.clockOffsetMs = p.offsetNs * 1e-6;
    u.peer = nullptr;
    u.byTick.clear();
    log("user " + u.slot.name + " " + why + (p.joinOpen ? " (before its join was acknowledged: not timed)" : ""));
    p.joinOpen = false;
    UserEvent ev;
    ev.kind = UserEventKind::Left;
    ev.userIndex = uint8_t(p.user);
    ev.userName = u.slot.name;
    ev.onLeave = u.slot.onLeave;
    const int index = p.user;
    p.user = -1;
    p.state = State::AwaitHello;
    p.closing = true;
    p.closingSinceNs = now;
    for (auto& other : peers)
        if (other->state == State::Streaming && other.get() != &p) sendMessage(*other, ev);
    if (self->userChange_) self->userChange_(size_t(index), false);
}

void Server::Impl::onDisconnect(ENetPeer* e, uint32_t data) {
    Peer* p = peerOf(e);
    if (!p) return;
    freeUser(*p, data == kDisconnectLeave ? "left" : "disconnected or timed out");
    peers.erase(std::remove_if(peers.begin(), peers.end(), [&](const auto& q) { return q.get() == p; }), peers.end());
}

int Server::Impl::pickUser(const Peer& p, RefuseReason& reason, std::string& text) const {
    // A client presenting its token gets its user back, even while its stale connection holds it.
    if (p.resume && p.resume->token)
        for (size_t i = 0; i < users.size(); ++i)
            if (users[i].tokenValid && users[i].token == *p.resume->token &&
                (p.wantedUser.empty() || p.wantedUser == users[i].slot.name))
                return int(i);
    const std::string& wanted = p.wantedUser;
    if (!wanted.empty()) {
        for (size_t i = 0; i < users.size(); ++i) {
            if (users[i].slot.name != wanted) continue;
            if (users[i].peer && !silent(*users[i].peer)) {
                reason = RefuseReason::UserTaken;
                text = "user '" + wanted + "' is already taken by another client";
                return -1;
            }
            return int(i);
        }
        reason = RefuseReason::UnknownUser;
        std::string names;
        for (const User& u : users) names += (names.empty() ? "" : ", ") + u.slot.name;
        text =
            "this session has no remote user '" + wanted + "' (remote users: " + (names.empty() ? "none" : names) + ")";
        return -1;
    }
    for (size_t i = 0; i < users.size(); ++i)
        if (!users[i].peer) return int(i);
    for (size_t i = 0; i < users.size(); ++i)  // else a user whose client has gone silent
        if (silent(*users[i].peer)) return int(i);
    reason = RefuseReason::ServerFull;
    text = "every remote user of this session is taken";
    return -1;
}

void Server::Impl::onHello(Peer& p, std::span<const uint8_t> data, const Header& h) {
    Hello hello;
    if (h.version != kProtocolVersion) {
        refuse(p, RefuseReason::VersionMismatch,
               "the client speaks protocol version " + std::to_string(h.version) + ", this server speaks " +
                   std::to_string(kProtocolVersion) + ": use the same PoseSynth version on every machine");
        return;
    }
    if (auto s = decode(data, hello); !s) {
        refuse(p, RefuseReason::Malformed, s.message());
        return;
    }
    // The client cap is checked at the Auth: a client coming back with its token replaces its
    // own stale connection there and must not be refused by it here.
    p.clientNonce = hello.clientNonce;
    p.wantedUser = hello.userName;
    p.serverNonce = randomNonce();
    p.state = State::AwaitAuth;
    Challenge c;
    c.serverNonce = p.serverNonce;
    sendMessage(p, c);
}

void Server::Impl::onResume(Peer& p, std::span<const uint8_t> data) {
    Resume r;
    if (auto s = decode(data, r); !s) {
        refuse(p, RefuseReason::Malformed, s.message());
        return;
    }
    p.resume = r;
}

bool Server::Impl::silent(const Peer& p) const {
    // Nothing from the client (rigs, pings) for kSilentNs and no ENet acknowledgement (a scene
    // download's) for twice that: a client that sends at its frame rate is never silent so long.
    const int64_t now = monotonicNs();
    const bool quiet = now - std::max(p.lastHeardNs, p.connectedNs) > kSilentNs;
    const uint32_t sinceAckMs = host->serviceTime - p.peer->lastReceiveTime;  // ENet ms, wrapping
    return quiet && int64_t(sinceAckMs) * 1'000'000 > 2 * kSilentNs;
}

void Server::Impl::retireStale(int user) {
    Peer* stale = users[size_t(user)].peer;
    if (!stale) return;
    const bool token = stale->state == State::Streaming && !silent(*stale);
    log("user " + users[size_t(user)].slot.name + ": its client came back from " + who(stale->peer) +
        (token ? " (session token)" : " (its old connection is silent)") + "; the old connection is retired");
    drop(*stale, DropReason::StaleReplaced, kDisconnectReplaced);
}

void Server::Impl::onAuth(Peer& p, std::span<const uint8_t> data) {
    Auth auth;
    if (auto s = decode(data, auth); !s) {
        refuse(p, RefuseReason::Malformed, s.message());
        return;
    }
    if (!sameProof(auth.mac, clientProof(options.key, p.serverNonce, p.clientNonce))) {
        refuse(p, RefuseReason::BadKey, "the client does not hold this session's key (--key-file)");
        return;
    }
    RefuseReason reason{};
    std::string text;
    const int user = pickUser(p, reason, text);
    if (user < 0) {
        refuse(p, reason, text);
        return;
    }
    const bool replacing = users[size_t(user)].peer != nullptr;
    if (!replacing && streaming() >= options.maxClients) {
        refuse(p, RefuseReason::ServerFull,
               "the session has its maximum of " + std::to_string(options.maxClients) + " clients");
        return;
    }
    retireStale(user);
    welcome(p, user, replacing);
}

void Server::Impl::welcome(Peer& p, int user, bool replacedStale) {
    p.user = user;
    p.state = State::Streaming;
    User& u = users[size_t(user)];
    u.peer = &p;
    u.hasRig = false;
    u.byTick.clear();
    u.sinceNs = monotonicNs();
    u.record.joins++;
    if (!u.tokenValid) {
        u.token = randomToken();
        u.tokenValid = true;
    }
    const bool needsMotion = p.resume && p.resume->needsMotion;
    const Scene& scene = scenes[size_t(user)][needsMotion ? 1 : 0];
    // The scene files the client's cache lacks go after the bundle; one that holds the bundle and
    // every file is sent nothing.
    std::vector<SceneFileRef> missing;
    std::vector<const std::vector<uint8_t>*> missingBytes;
    for (size_t f = 0; f < scene.files.size(); ++f) {
        const ContentHash& h = scene.fileHashes[f];
        const bool held = p.resume && std::find(p.resume->heldFiles.begin(), p.resume->heldFiles.end(), h) !=
                                          p.resume->heldFiles.end();
        const bool listed =
            std::any_of(missing.begin(), missing.end(), [&](const SceneFileRef& m) { return m.hash == h; });
        if (held || listed) continue;
        missing.push_back({h, uint32_t(scene.files[f]->size())});
        missingBytes.push_back(scene.files[f].get());
    }
    const bool sceneFollows =
        !(p.resume && p.resume->sceneHash && *p.resume->sceneHash == scene.hash && missing.empty());
    std::vector<uint8_t> payload;
    if (sceneFollows) {
        payload = scene.bytes;
        for (const std::vector<uint8_t>* b : missingBytes) payload.insert(payload.end(), b->begin(), b->end());
    }
    Welcome w;
    w.userIndex = uint8_t(user);
    w.userName = u.slot.name;
    w.tickRateHz = options.tickRateHz;
    w.lockstep = options.lockstep;
    w.serverMac = serverProof(options.key, p.clientNonce, p.serverNonce);
    w.sceneBundleBytes = uint32_t(sceneFollows ? payload.size() : scene.bytes.size());
    sendMessage(p, w);
    SessionInfo info;
    info.token = u.token;
    info.tick = tick;
    info.sceneFollows = sceneFollows;
    info.replacedStale = replacedStale;
    if (sceneFollows) info.sentFiles = missing;
    sendMessage(p, info);
    if (sceneFollows && !payload.empty()) {
        enet_peer_timeout(p.peer, 0, kSceneTimeoutMs, kSceneTimeoutMs);
        p.sceneInFlight = true;
    }
    p.joinOpen = true;
    if (sceneFollows) sendScene(p, payload);
    u.record.lastSceneBytes = sceneFollows ? payload.size() : 0;
    u.record.sceneBytes += u.record.lastSceneBytes;
    sendState(p, user);
    p.joinLastSequence = lastReliableSequence(p.peer, kReliable);  // the join ends once it is acknowledged
    log("user " + u.slot.name + (replacedStale ? " rejoined from " : " joined from ") + who(p.peer) + " (scene " +
        (sceneFollows ? std::to_string(payload.size()) + " bytes" +
                            (scene.files.empty() ? std::string()
                                                 : ", " + std::to_string(missing.size()) + " of " +
                                                       std::to_string(scene.files.size()) + " files")
                      : std::string("already held: 0 bytes")) +
        ")");
    if (self->userChange_) self->userChange_(size_t(user), true);
}

void Server::Impl::sendScene(Peer& p, const std::vector<uint8_t>& bytes) {
    for (size_t off = 0; off < bytes.size() || off == 0; off += kMaxSceneChunkBytes) {
        SceneChunk chunk;
        chunk.offset = uint32_t(off);
        chunk.total = uint32_t(bytes.size());
        const size_t n = std::min(kMaxSceneChunkBytes, bytes.size() - off);
        chunk.data.assign(bytes.begin() + ptrdiff_t(off), bytes.begin() + ptrdiff_t(off + n));
        const uint64_t before = p.stats.bytesSent;
        sendMessage(p, chunk);
        // The scene is counted apart from the streams.
        totals.bytesSent -= p.stats.bytesSent - before;
        p.stats.bytesSent = before;
        if (bytes.empty()) break;
    }
}

// The whole current state at once: who is here, every parameter's value; and to everyone else,
// that this user joined.
void Server::Impl::sendState(Peer& p, int user) {
    for (size_t i = 0; i < users.size(); ++i) {
        if (!users[i].peer || int(i) == user) continue;
        UserEvent ev;
        ev.kind = UserEventKind::Joined;
        ev.userIndex = uint8_t(i);
        ev.userName = users[i].slot.name;
        ev.onLeave = users[i].slot.onLeave;
        sendMessage(p, ev);
    }
    if (self->stateProvider_) {
        Params state = self->stateProvider_();
        for (size_t first = 0; first < state.changes.size(); first += kMaxParamChanges) {
            Params part;
            part.frame = state.frame;
            const size_t last = std::min(state.changes.size(), first + kMaxParamChanges);
            part.changes.assign(state.changes.begin() + ptrdiff_t(first), state.changes.begin() + ptrdiff_t(last));
            sendMessage(p, part);
        }
    }
    const User& u = users[size_t(user)];
    UserEvent joined;
    joined.kind = UserEventKind::Joined;
    joined.userIndex = uint8_t(user);
    joined.userName = u.slot.name;
    joined.onLeave = u.slot.onLeave;
    for (auto& other : peers)
        if (other->state == State::Streaming && other.get() != &p) sendMessage(*other, joined);
}

}  // namespace posesynth::net
