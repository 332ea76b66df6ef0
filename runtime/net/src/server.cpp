#include "server_impl.hpp"

#include "posesynth/core/clock.hpp"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <utility>

namespace posesynth::net {

namespace {

// The streams' packets (Pose frames, rig relays): unsequenced, and when one is larger than a
// datagram, in unreliable fragments. Without that flag ENet sends such a packet reliably, and on a
// lossy link its retransmissions (backing off) held every later one back for seconds: a frame of
// 12 Poses with a full (not delta) frame, or a tick relay of several rigs with hands, exceeds
// the ~1.4 kB a datagram carries.
constexpr uint32_t kUnreliableFlags = ENET_PACKET_FLAG_UNSEQUENCED | ENET_PACKET_FLAG_UNRELIABLE_FRAGMENT;

}  // namespace

int64_t monotonicNs() {
    return core::monotonicNs();
}

Server::Impl::Impl(ServerOptions o) : options(std::move(o)), encoder(options.poseLayouts), drops(options.log) {}

std::string Server::Impl::who(const ENetPeer* p) {
    char ip[64] = "?";
    enet_address_get_host_ip(&p->address, ip, sizeof ip);
    return std::string(ip) + ":" + std::to_string(p->address.port);
}

void Server::Impl::send(Peer& p, uint8_t channel, uint32_t flags) {
    ENetPacket* pk = enet_packet_create(packet.data(), packet.size(), flags);
    if (!pk) return;
    p.stats.packetsSent++;
    p.stats.bytesSent += packet.size();
    totals.packetsSent++;
    totals.bytesSent += packet.size();
    if (enet_peer_send(p.peer, channel, pk) != 0) enet_packet_destroy(pk);
}

Server::Impl::Peer* Server::Impl::peerOf(ENetPeer* e) {
    for (auto& p : peers)
        if (p->peer == e) return p.get();
    return nullptr;
}

size_t Server::Impl::streaming() const {
    return size_t(
        std::count_if(peers.begin(), peers.end(), [](const auto& p) { return p->state == State::Streaming; }));
}

void Server::Impl::onRig(Peer& p, std::span<const uint8_t> data, RigMessage& rig) {
    if (auto s = decode(data, rig); !s) {
        p.stats.malformed++;
        totals.malformed++;
        return;
    }
    // The short form's sequence, ack and sample time are extended against what the server holds.
    if (rig.shortForm && rig.timeFull) p.clientTimeNs = rig.sampleHostNs;
    if (!completeShortRig(rig, p.lastRigSequence, encoder.tick(), p.clientTimeNs)) return;     // no time yet
    if (p.lastRigSequence && rig.sequence <= *p.lastRigSequence && !options.lockstep) return;  // late, reordered
    if (p.lastRigSequence && rig.sequence > *p.lastRigSequence + 1)
        p.stats.packetsLost += rig.sequence - *p.lastRigSequence - 1;
    if (!p.lastRigSequence || rig.sequence > *p.lastRigSequence) p.lastRigSequence = rig.sequence;
    if (rig.poseAck && (!p.ack || *rig.poseAck > *p.ack)) p.ack = rig.poseAck;
    User& u = users[size_t(p.user)];
    core::RigSample sample;
    sample.rig = rig.rig;
    const int64_t offset = p.offsetKnown ? int64_t(p.offsetNs) : 0;
    sample.hostTimeNs = rig.sampleHostNs + offset;
    sample.displayTimeNs = rig.displayHostNs ? rig.displayHostNs + offset : 0;
    sample.calibrate = rig.calibrate;
    if (rig.lockstepTick) {
        if (u.byTick.size() >= kLockstepRigs) u.byTick.pop_front();
        u.byTick.emplace_back(*rig.lockstepTick, sample);
    }
    u.latest = sample;
    u.hasRig = true;
    if (u.forwardRig >= 0 && !options.lockstep) forwardRig(p, u, rig.sequence);
}

// Forward on arrival (docs/network.md, "Self view"): the other clients get a partner's rig a
// one-way trip after the server did, not at the server's next tick. The server's own use of the
// rig (its tick, its Poses) is unchanged.
void Server::Impl::forwardRig(const Peer& from, User& u, uint32_t sequence) {
    const int64_t now = monotonicNs();
    RigRelay& f = forwarded;
    f.tick = encoder.tick().value_or(0);
    f.evalServerNs = now;
    f.forwarded = true;
    f.rigs.resize(1);
    RelayedRig& r = f.rigs[0];
    r.rigIndex = uint8_t(u.forwardRig);
    r.ageNs = u.latest.hostTimeNs ? now - u.latest.hostTimeNs : 0;
    if (!r.rig) r.rig.emplace();
    r.rig->sequence = sequence;
    r.rig->lockstepTick.reset();
    r.rig->sampleHostNs = u.latest.hostTimeNs;
    r.rig->displayHostNs = u.latest.displayTimeNs;
    r.rig->poseAck.reset();
    r.rig->calibrate = u.latest.calibrate;
    r.rig->rig = u.latest.rig;
    r.rig->compactHands = true;  // the graph reads of a hand only its finger chains (RelayedRig)
    packet.clear();
    if (!encode(f, packet)) return;
    bool sent = false;
    for (auto& p : peers) {
        if (p.get() == &from || p->state != State::Streaming || p->user == from.user) continue;
        send(*p, kStream, kUnreliableFlags);
        sent = true;
    }
    u.forwardedSinceTick = true;
    if (sent) enet_host_flush(host);
}

void Server::Impl::onPing(Peer& p, std::span<const uint8_t> data) {
    const int64_t received = monotonicNs();
    Ping ping;
    if (auto s = decode(data, ping); !s) {
        p.stats.malformed++;
        totals.malformed++;
        return;
    }
    const double rttNs = double(p.peer->roundTripTime) * 1e6;
    const double sample = double(received - ping.clientSendNs) - rttNs * 0.5;
    p.offsetNs = p.offsetKnown ? 0.9 * p.offsetNs + 0.1 * sample : sample;
    p.offsetKnown = true;
    p.clientTimeNs = ping.clientSendNs;
    Pong pong;
    pong.clientSendNs = ping.clientSendNs;
    pong.sequence = ping.sequence;
    pong.serverReceiveNs = received;
    pong.serverSendNs = monotonicNs();
    packet.clear();
    if (encode(pong, packet)) send(p, kPing, ENET_PACKET_FLAG_UNSEQUENCED);
}

void Server::Impl::onReceive(ENetPeer* e, std::span<const uint8_t> data) {
    Peer* p = peerOf(e);
    if (!p || p->closing) return;
    p->stats.packetsReceived++;
    p->stats.bytesReceived += data.size();
    p->lastHeardNs = monotonicNs();
    totals.packetsReceived++;
    totals.bytesReceived += data.size();
    auto header = peekHeader(data);
    if (!header) {
        p->stats.malformed++;
        totals.malformed++;
        if (p->state != State::Streaming) refuse(*p, RefuseReason::Malformed, header.message());
        return;
    }
    const MessageType type = header->type;
    switch (p->state) {
        case State::AwaitHello:
            if (type == MessageType::Hello)
                onHello(*p, data, header.value());
            else
                refuse(*p, RefuseReason::Malformed,
                       "expected a hello message, got " + std::string(messageTypeName(type)));
            return;
        case State::AwaitAuth:
            if (type == MessageType::Auth)
                onAuth(*p, data);
            else if (type == MessageType::Resume && !p->resume)
                onResume(*p, data);
            else
                refuse(*p, RefuseReason::Malformed,
                       "expected an auth message, got " + std::string(messageTypeName(type)));
            return;
        case State::Streaming:
            break;
    }
    if (header->version != kProtocolVersion) {
        p->stats.malformed++;
        totals.malformed++;
        return;
    }
    switch (type) {
        case MessageType::Rig:
        case MessageType::RigShort:
            onRig(*p, data, rigScratch);
            return;
        case MessageType::Ping:
            onPing(*p, data);
            return;
        case MessageType::Leave:
            // The client disconnects itself right after its Leave; the server only waits for that
            // (acknowledged, it ends the connection at once) or, past the grace, forgets the peer
            // silently (expire). A disconnect of the server's own would race the client's, go
            // unacknowledged (the client is gone) and be resent to its address for a second, where
            // the same client may already be connecting again (the same socket, a relay or NAT).
            freeUser(*p, "left");
            return;
        default:
            // Only the server sends everything else (parameters among them): a client's is dropped.
            p->stats.malformed++;
            totals.malformed++;
            log("dropped a " + std::string(messageTypeName(type)) + " message from " + who(e) +
                " (clients may not send it)");
            return;
    }
}

void Server::Impl::handle(ENetEvent& ev) {
    switch (ev.type) {
        case ENET_EVENT_TYPE_CONNECT:
            onConnect(ev.peer);
            break;
        case ENET_EVENT_TYPE_DISCONNECT:
            onDisconnect(ev.peer, ev.data);
            break;
        case ENET_EVENT_TYPE_RECEIVE:
            onReceive(ev.peer, std::span<const uint8_t>(ev.packet->data, ev.packet->dataLength));
            enet_packet_destroy(ev.packet);
            break;
        case ENET_EVENT_TYPE_NONE:
            break;
    }
}

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {
    impl_->self = this;
}

Server::~Server() {
    if (!impl_ || !impl_->host) return;
    impl_->keepalive.reset();
    for (auto& p : impl_->peers) enet_peer_disconnect_now(p->peer, 0);
    enet_host_flush(impl_->host);
    impl_->pending.reset();
    enet_host_destroy(impl_->host);
}

core::Result<std::unique_ptr<Server>> Server::start(ServerOptions options) {
    if (!cryptoReady()) return core::Status::error("libsodium could not start (no entropy source?)");
    if (options.poseLayouts.empty()) return core::Status::error("the session shares no Pose");
    if (options.users.size() > kMaxUsers)
        return core::Status::error("more than " + std::to_string(kMaxUsers) + " remote users");
    if (!options.userScenes.empty() && options.userScenes.size() != options.users.size())
        return core::Status::error("a scene bundle per remote user, or one for all");
    auto impl = std::make_unique<Impl>(std::move(options));
    if (!impl->enet.ok()) return core::Status::error("the network library (ENet) could not start");
    for (size_t i = 0; i < impl->options.users.size(); ++i) {
        Impl::User u;
        u.slot = impl->options.users[i];
        impl->users.push_back(std::move(u));
        std::array<Impl::Scene, 2> scenes;
        for (size_t m = 0; m < 2; ++m) {
            scenes[m].bytes =
                impl->options.userScenes.empty() ? impl->options.sceneBundle : impl->options.userScenes[i][m];
            if (scenes[m].bytes.size() > kMaxSceneBundleBytes)
                return core::Status::error("the scene bundle is over " + std::to_string(kMaxSceneBundleBytes) +
                                           " bytes");
            scenes[m].hash = contentHash(scenes[m].bytes);
            if (i < impl->options.userSceneFiles.size()) scenes[m].files = impl->options.userSceneFiles[i][m];
            uint64_t total = scenes[m].bytes.size();
            for (const auto& f : scenes[m].files) {
                if (!f) return core::Status::error("a scene file without bytes");
                total += f->size();
                scenes[m].fileHashes.push_back(contentHash(*f));
            }
            if (scenes[m].files.size() > kMaxSceneFiles || total > kMaxSceneBundleBytes)
                return core::Status::error("a scene with over " + std::to_string(kMaxSceneFiles) + " files or " +
                                           std::to_string(kMaxSceneBundleBytes) + " bytes");
        }
        impl->scenes.push_back(std::move(scenes));
    }
    impl->options.sceneBundle.clear();
    impl->options.userScenes.clear();
    impl->options.userSceneFiles.clear();
    ENetAddress address{};
    address.host = ENET_HOST_ANY;
    address.port = impl->options.port;
    // Room for the clients, the open ENet handshakes and the unauthenticated peers (each bounded:
    // admission.hpp), and a few refused peers on their way out.
    const size_t peers = impl->options.maxClients + 2 * impl->limits.maxPending + 8;
    impl->host = enet_host_create(&address, peers, kChannels, 0, 0);
    if (!impl->host)
        return core::Status::error("cannot listen on UDP port " + std::to_string(impl->options.port) +
                                   " (in use by another program, or not allowed); choose another with --port");
    impl->host->maximumPacketSize = kMaxPacketBytes;
    impl->packet.reserve(kMaxPacketBytes);
    impl->pending = std::make_unique<PendingHandshakes>(impl->host, impl->limits, impl->drops);
    impl->keepalive = std::make_unique<Keepalive>(impl->host, impl->mutex);
    return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::service(int64_t deadlineNs) {
    std::lock_guard lock(impl_->mutex);
    ENetEvent ev;
    while (impl_->keepalive->take(ev)) impl_->handle(ev);
    while (true) {
        const int64_t now = monotonicNs();
        impl_->expire(now);
        const uint32_t waitMs = deadlineNs > now ? uint32_t(std::min<int64_t>((deadlineNs - now) / 1'000'000, 100)) : 0;
        const int r = enet_host_service(impl_->host, &ev, waitMs);
        if (r > 0) {
            impl_->handle(ev);
            continue;
        }
        // Nothing came and less than a millisecond is left (ENet waits in whole milliseconds):
        // return a little early rather than spin.
        if (r < 0 || waitMs == 0 || monotonicNs() >= deadlineNs) break;
    }
    impl_->keepalive->serviced();
    enet_host_flush(impl_->host);
}

size_t Server::userCount() const {
    return impl_->users.size();
}
bool Server::connected(size_t user) const {
    return user < impl_->users.size() && impl_->users[user].peer;
}

bool Server::latestRig(size_t user, core::RigSample& out) const {
    if (user >= impl_->users.size() || !impl_->users[user].hasRig) return false;
    out = impl_->users[user].latest;
    return true;
}

bool Server::rigForTick(size_t user, uint32_t tick, core::RigSample& out) const {
    if (user >= impl_->users.size()) return false;
    for (const auto& [t, sample] : impl_->users[user].byTick)
        if (t == tick) {
            out = sample;
            return true;
        }
    return false;
}

bool Server::allRigsFor(uint32_t tick) const {
    bool any = false;
    core::RigSample scratch;
    for (size_t u = 0; u < impl_->users.size(); ++u) {
        if (!impl_->users[u].peer) continue;
        any = true;
        if (!rigForTick(u, tick, scratch)) return false;
    }
    return any;
}

void Server::broadcastPoses(uint32_t tick, std::span<const core::Pose* const> poses, int64_t oldestRigNs) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    m.encoder.setFrame(tick, poses);
    PoseFrameTimes times;
    times.evalServerNs = monotonicNs();
    times.oldestRigServerNs = oldestRigNs;
    m.lastEvalNs = times.evalServerNs;
    // Unsequenced: a frame that arrives after a newer one is still a useful baseline and sample.
    const uint32_t flags = m.options.lockstep ? uint32_t(ENET_PACKET_FLAG_RELIABLE) : kUnreliableFlags;
    for (auto& p : m.peers) {
        if (p->state != Impl::State::Streaming) continue;
        m.packet.clear();
        if (!m.encoder.encode(times, p->ack, m.packet)) continue;
        m.send(*p, m.options.lockstep ? kReliable : kStream, flags);
    }
    enet_host_flush(m.host);
}

void Server::broadcastRigs(uint32_t tick, std::span<const RelayRig> rigs, bool withRigs) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    RigRelay& relay = m.relay;
    relay.tick = tick;
    relay.evalServerNs = m.lastEvalNs ? m.lastEvalNs : monotonicNs();
    relay.rigs.resize(std::min<size_t>(rigs.size(), kMaxUsers));
    for (size_t i = 0; i < relay.rigs.size(); ++i) {
        RelayedRig& r = relay.rigs[i];
        const RelayRig& in = rigs[i];
        r.rigIndex = in.rigIndex;
        r.ageNs = in.sample && in.sample->hostTimeNs ? relay.evalServerNs - in.sample->hostTimeNs : 0;
        // A rig forwarded on arrival since the last tick has reached the clients already: its age only.
        const bool forwardedAlready = in.remoteUser >= 0 && size_t(in.remoteUser) < m.users.size() &&
                                      m.users[size_t(in.remoteUser)].forwardedSinceTick;
        if (!withRigs || !in.sample || forwardedAlready) {
            r.rig.reset();
            continue;
        }
        if (!r.rig) r.rig.emplace();
        r.rig->sequence = tick;
        r.rig->lockstepTick.reset();
        r.rig->sampleHostNs = in.sample->hostTimeNs;
        r.rig->displayHostNs = in.sample->displayTimeNs;
        r.rig->poseAck.reset();
        r.rig->calibrate = in.sample->calibrate;
        r.rig->rig = in.sample->rig;
        r.rig->compactHands = true;  // the graph reads of a hand only its finger chains (RelayedRig)
    }
    const uint32_t flags = m.options.lockstep ? uint32_t(ENET_PACKET_FLAG_RELIABLE) : kUnreliableFlags;
    std::optional<RigMessage> own;
    for (auto& p : m.peers) {
        if (p->state != Impl::State::Streaming) continue;
        // The receiver's own rig stays out: its client has a newer one.
        size_t ownAt = relay.rigs.size();
        for (size_t i = 0; i < rigs.size() && i < relay.rigs.size(); ++i)
            if (rigs[i].remoteUser >= 0 && rigs[i].remoteUser == p->user && relay.rigs[i].rig) ownAt = i;
        if (ownAt < relay.rigs.size()) own.swap(relay.rigs[ownAt].rig);
        m.packet.clear();
        const bool encoded = bool(encode(relay, m.packet));
        if (ownAt < relay.rigs.size()) own.swap(relay.rigs[ownAt].rig);
        if (encoded) m.send(*p, m.options.lockstep ? kReliable : kStream, flags);
    }
    for (Impl::User& u : m.users) u.forwardedSinceTick = false;
    enet_host_flush(m.host);
}

void Server::setRigForwarding(std::span<const int> rigOfUser) {
    std::lock_guard lock(impl_->mutex);
    for (size_t u = 0; u < impl_->users.size(); ++u) {
        const int r = u < rigOfUser.size() ? rigOfUser[u] : -1;
        impl_->users[u].forwardRig = r >= 0 && r < int(kMaxUsers) ? r : -1;
    }
}

void Server::broadcastParams(const Params& params) {
    std::lock_guard lock(impl_->mutex);
    for (auto& p : impl_->peers)
        if (p->state == Impl::State::Streaming) impl_->sendMessage(*p, params);
}

LinkStats Server::stats() const {
    std::lock_guard lock(impl_->mutex);
    LinkStats s = impl_->totals;
    double rtt = 0;
    size_t n = 0;
    for (const Impl::User& u : impl_->users) s.packetsLost += u.record.link.packetsLost;  // connections that ended
    for (auto& p : impl_->peers) {
        if (p->state != Impl::State::Streaming) continue;
        rtt += double(p->peer->roundTripTime);
        s.packetsLost += p->stats.packetsLost;
        ++n;
    }
    s.roundTripMs = n ? rtt / double(n) : 0.0;
    return s;
}

UserRecord Server::userRecord(size_t user) const {
    std::lock_guard lock(impl_->mutex);
    if (user >= impl_->users.size()) return {};
    const Impl::User& u = impl_->users[user];
    UserRecord r = u.record;
    if (const Impl::Peer* p = u.peer) {
        r.connectedSeconds += double(monotonicNs() - u.sinceNs) * 1e-9;
        r.link.packetsSent += p->stats.packetsSent;
        r.link.packetsReceived += p->stats.packetsReceived;
        r.link.packetsLost += p->stats.packetsLost;
        r.link.bytesSent += p->stats.bytesSent;
        r.link.bytesReceived += p->stats.bytesReceived;
        r.link.malformed += p->stats.malformed;
        r.link.roundTripMs = double(p->peer->roundTripTime);
        r.link.clockOffsetMs = p->offsetNs * 1e-6;
    }
    return r;
}

LinkStats Server::userStats(size_t user) const {
    return userRecord(user).link;
}

std::vector<std::pair<std::string, uint64_t>> Server::drops() const {
    std::lock_guard lock(impl_->mutex);
    std::vector<std::pair<std::string, uint64_t>> out;
    for (size_t i = 0; i < size_t(DropReason::Count); ++i)
        if (const uint64_t n = impl_->drops.total(DropReason(i))) out.emplace_back(dropReasonName(DropReason(i)), n);
    return out;
}

void Server::setTick(uint32_t tick) {
    std::lock_guard lock(impl_->mutex);
    impl_->tick = tick;
}

bool Server::lockstepReady(uint32_t tick) {
    Impl& m = *impl_;
    bool any = false, all = true;
    core::RigSample scratch;
    for (size_t u = 0; u < m.users.size(); ++u) {
        if (!m.users[u].peer) {
            all = false;
            continue;
        }
        any = true;
        if (!rigForTick(u, tick, scratch)) return false;
    }
    if (!m.lockstepStarted && !all) return false;
    m.lockstepStarted = true;
    return any;
}

uint16_t Server::port() const {
    return impl_->host->address.port;
}
size_t Server::streamingClients() const {
    return impl_->streaming();
}

}  // namespace posesynth::net
