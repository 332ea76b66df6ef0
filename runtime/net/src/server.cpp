#include "posesynth/net/session.hpp"

#include "keepalive.hpp"
#include "posesynth/core/clock.hpp"

#include <enet/enet.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <ctime>
#include <deque>

namespace posesynth::net {

int64_t monotonicNs() { return core::monotonicNs(); }

namespace {

constexpr uint8_t kReliable = 0;
constexpr uint8_t kStream = 1;
constexpr uint8_t kPing = 2;
constexpr size_t kChannels = 3;
constexpr size_t kMaxPacketBytes = kMaxSceneChunkBytes + 1024;  // anything larger is dropped by ENet
constexpr size_t kLockstepRigs = 64;                            // rigs per client kept for lockstep

bool enetReady() {
    static const bool ready = enet_initialize() == 0;
    return ready;
}

}  // namespace

struct Server::Impl {
    enum class State { AwaitHello, AwaitAuth, Streaming };
    struct Peer {
        ENetPeer* peer = nullptr;
        State state = State::AwaitHello;
        Nonce clientNonce{};
        Nonce serverNonce{};
        std::string wantedUser;
        int user = -1;
        std::optional<uint32_t> ack;
        std::optional<uint32_t> lastRigSequence;
        bool closing = false;  // refused or left: everything it still sends is ignored
        double offsetNs = 0.0;  // server clock - client clock
        bool offsetKnown = false;
        LinkStats stats;
    };
    struct User {
        UserSlot slot;
        Peer* peer = nullptr;
        bool hasRig = false;
        core::RigSample latest;
        std::deque<std::pair<uint32_t, core::RigSample>> byTick;  // lockstep
    };

    Server* self = nullptr;
    ServerOptions options;
    ENetHost* host = nullptr;
    std::vector<std::unique_ptr<Peer>> peers;
    std::vector<User> users;
    PoseFrameEncoder encoder;
    std::vector<uint8_t> packet;  // scratch
    RigMessage rigScratch;
    mutable std::mutex mutex;  // every ENet call on host (the keepalive thread services it too)
    std::unique_ptr<Keepalive> keepalive;
    LinkStats totals;

    Impl(ServerOptions o) : options(std::move(o)), encoder(options.poseLayouts) {}

    void log(const std::string& line) const {
        if (options.log) options.log(line);
    }

    static std::string who(const ENetPeer* p) {
        char ip[64] = "?";
        enet_address_get_host_ip(&p->address, ip, sizeof ip);
        return std::string(ip) + ":" + std::to_string(p->address.port);
    }

    void send(Peer& p, uint8_t channel, uint32_t flags) {
        ENetPacket* pk = enet_packet_create(packet.data(), packet.size(), flags);
        if (!pk) return;
        p.stats.packetsSent++;
        p.stats.bytesSent += packet.size();
        totals.packetsSent++;
        totals.bytesSent += packet.size();
        if (enet_peer_send(p.peer, channel, pk) != 0) enet_packet_destroy(pk);
    }

    template <class Msg>
    void sendMessage(Peer& p, const Msg& msg, uint8_t channel = kReliable, uint32_t flags = ENET_PACKET_FLAG_RELIABLE) {
        packet.clear();
        if (!encode(msg, packet)) return;
        send(p, channel, flags);
    }

    void refuse(Peer& p, RefuseReason reason, const std::string& text) {
        if (reason == RefuseReason::Malformed) {
            p.stats.malformed++;
            totals.malformed++;
        }
        Refuse r;
        r.reason = reason;
        r.text = text.substr(0, kMaxTextBytes);
        sendMessage(p, r);
        log("refused " + who(p.peer) + ": " + std::string(refuseReasonName(reason)) + ": " + text);
        enet_peer_disconnect_later(p.peer, 0);
        p.closing = true;
    }

    Peer* peerOf(ENetPeer* e) {
        for (auto& p : peers)
            if (p->peer == e) return p.get();
        return nullptr;
    }

    void onConnect(ENetPeer* e) {
        enet_peer_timeout(e, 0, uint32_t(options.timeoutSeconds * 500), uint32_t(options.timeoutSeconds * 1000));
        enet_peer_throttle_configure(e, ENET_PEER_PACKET_THROTTLE_INTERVAL, ENET_PEER_PACKET_THROTTLE_SCALE, 0);
        auto p = std::make_unique<Peer>();
        p->peer = e;
        peers.push_back(std::move(p));
    }

    void freeUser(Peer& p, const char* why) {
        if (p.user < 0) return;
        User& u = users[size_t(p.user)];
        u.peer = nullptr;
        u.byTick.clear();
        log("user " + u.slot.name + " left (" + why + ")");
        UserEvent ev;
        ev.kind = UserEventKind::Left;
        ev.userIndex = uint8_t(p.user);
        ev.userName = u.slot.name;
        ev.onLeave = u.slot.onLeave;
        const int index = p.user;
        p.user = -1;
        p.state = State::AwaitHello;
        p.closing = true;
        for (auto& other : peers)
            if (other->state == State::Streaming && other.get() != &p) sendMessage(*other, ev);
        if (self->userChange_) self->userChange_(size_t(index), false);
    }

    void onDisconnect(ENetPeer* e) {
        Peer* p = peerOf(e);
        if (!p) return;
        freeUser(*p, "disconnected or timed out");
        peers.erase(std::remove_if(peers.begin(), peers.end(), [&](const auto& q) { return q.get() == p; }), peers.end());
    }

    size_t streaming() const {
        return size_t(std::count_if(peers.begin(), peers.end(), [](const auto& p) { return p->state == State::Streaming; }));
    }

    int pickUser(const std::string& wanted, RefuseReason& reason, std::string& text) const {
        if (!wanted.empty()) {
            for (size_t i = 0; i < users.size(); ++i) {
                if (users[i].slot.name != wanted) continue;
                if (users[i].peer) {
                    reason = RefuseReason::UserTaken;
                    text = "user '" + wanted + "' is already taken by another client";
                    return -1;
                }
                return int(i);
            }
            reason = RefuseReason::UnknownUser;
            std::string names;
            for (const User& u : users) names += (names.empty() ? "" : ", ") + u.slot.name;
            text = "this session has no remote user '" + wanted + "' (remote users: " + (names.empty() ? "none" : names) + ")";
            return -1;
        }
        for (size_t i = 0; i < users.size(); ++i)
            if (!users[i].peer) return int(i);
        reason = RefuseReason::ServerFull;
        text = "every remote user of this session is taken";
        return -1;
    }

    void onHello(Peer& p, std::span<const uint8_t> data, const Header& h) {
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
        if (streaming() >= options.maxClients) {
            refuse(p, RefuseReason::ServerFull, "the session has its maximum of " + std::to_string(options.maxClients) + " clients");
            return;
        }
        p.clientNonce = hello.clientNonce;
        p.wantedUser = hello.userName;
        p.serverNonce = randomNonce();
        p.state = State::AwaitAuth;
        Challenge c;
        c.serverNonce = p.serverNonce;
        sendMessage(p, c);
    }

    void onAuth(Peer& p, std::span<const uint8_t> data) {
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
        const int user = pickUser(p.wantedUser, reason, text);
        if (user < 0) {
            refuse(p, reason, text);
            return;
        }
        p.user = user;
        p.state = State::Streaming;
        User& u = users[size_t(user)];
        u.peer = &p;
        u.hasRig = false;
        u.byTick.clear();
        Welcome w;
        w.userIndex = uint8_t(user);
        w.userName = u.slot.name;
        w.tickRateHz = options.tickRateHz;
        w.lockstep = options.lockstep;
        w.serverMac = serverProof(options.key, p.clientNonce, p.serverNonce);
        w.sceneBundleBytes = uint32_t(options.sceneBundle.size());
        sendMessage(p, w);
        for (size_t off = 0; off < options.sceneBundle.size() || off == 0; off += kMaxSceneChunkBytes) {
            SceneChunk chunk;
            chunk.offset = uint32_t(off);
            chunk.total = uint32_t(options.sceneBundle.size());
            const size_t n = std::min(kMaxSceneChunkBytes, options.sceneBundle.size() - off);
            chunk.data.assign(options.sceneBundle.begin() + ptrdiff_t(off), options.sceneBundle.begin() + ptrdiff_t(off + n));
            const uint64_t before = p.stats.bytesSent;
            sendMessage(p, chunk);
            // The scene is counted apart from the streams.
            totals.bytesSent -= p.stats.bytesSent - before;
            p.stats.bytesSent = before;
            if (options.sceneBundle.empty()) break;
        }
        // The whole current state at once: who is here, every parameter's value.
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
        UserEvent joined;
        joined.kind = UserEventKind::Joined;
        joined.userIndex = uint8_t(user);
        joined.userName = u.slot.name;
        joined.onLeave = u.slot.onLeave;
        for (auto& other : peers)
            if (other->state == State::Streaming && other.get() != &p) sendMessage(*other, joined);
        log("user " + u.slot.name + " joined from " + who(p.peer));
        if (self->userChange_) self->userChange_(size_t(user), true);
    }

    void onRig(Peer& p, std::span<const uint8_t> data, RigMessage& rig) {
        if (auto s = decode(data, rig); !s) {
            p.stats.malformed++;
            totals.malformed++;
            return;
        }
        if (p.lastRigSequence && rig.sequence <= *p.lastRigSequence && !options.lockstep) return;  // late, reordered
        if (p.lastRigSequence && rig.sequence > *p.lastRigSequence + 1) p.stats.packetsLost += rig.sequence - *p.lastRigSequence - 1;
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
    }

    void onPing(Peer& p, std::span<const uint8_t> data) {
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
        Pong pong;
        pong.clientSendNs = ping.clientSendNs;
        pong.sequence = ping.sequence;
        pong.serverReceiveNs = received;
        pong.serverSendNs = monotonicNs();
        packet.clear();
        if (encode(pong, packet)) send(p, kPing, ENET_PACKET_FLAG_UNSEQUENCED);
    }

    void onReceive(ENetPeer* e, std::span<const uint8_t> data) {
        Peer* p = peerOf(e);
        if (!p || p->closing) return;
        p->stats.packetsReceived++;
        p->stats.bytesReceived += data.size();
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
            if (type == MessageType::Hello) onHello(*p, data, header.value());
            else refuse(*p, RefuseReason::Malformed, "expected a hello message, got " + std::string(messageTypeName(type)));
            return;
        case State::AwaitAuth:
            if (type == MessageType::Auth) onAuth(*p, data);
            else refuse(*p, RefuseReason::Malformed, "expected an auth message, got " + std::string(messageTypeName(type)));
            return;
        case State::Streaming: break;
        }
        if (header->version != kProtocolVersion) {
            p->stats.malformed++;
            totals.malformed++;
            return;
        }
        switch (type) {
        case MessageType::Rig: onRig(*p, data, rigScratch); return;
        case MessageType::Ping: onPing(*p, data); return;
        case MessageType::Leave:
            freeUser(*p, "left");
            enet_peer_disconnect_later(e, 0);
            return;
        default:
            // Only the server sends everything else (parameters among them): a client's is dropped.
            p->stats.malformed++;
            totals.malformed++;
            log("dropped a " + std::string(messageTypeName(type)) + " message from " + who(e) + " (clients may not send it)");
            return;
        }
    }

    void handle(ENetEvent& ev) {
        switch (ev.type) {
        case ENET_EVENT_TYPE_CONNECT: onConnect(ev.peer); break;
        case ENET_EVENT_TYPE_DISCONNECT: onDisconnect(ev.peer); break;
        case ENET_EVENT_TYPE_RECEIVE:
            onReceive(ev.peer, std::span<const uint8_t>(ev.packet->data, ev.packet->dataLength));
            enet_packet_destroy(ev.packet);
            break;
        case ENET_EVENT_TYPE_NONE: break;
        }
    }
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) { impl_->self = this; }

Server::~Server() {
    if (!impl_ || !impl_->host) return;
    impl_->keepalive.reset();
    for (auto& p : impl_->peers) enet_peer_disconnect_now(p->peer, 0);
    enet_host_flush(impl_->host);
    enet_host_destroy(impl_->host);
}

core::Result<std::unique_ptr<Server>> Server::start(ServerOptions options) {
    if (!enetReady()) return core::Status::error("the network library (ENet) could not start");
    if (!cryptoReady()) return core::Status::error("libsodium could not start (no entropy source?)");
    if (options.poseLayouts.empty()) return core::Status::error("the session shares no Pose");
    if (options.users.size() > kMaxUsers) return core::Status::error("more than " + std::to_string(kMaxUsers) + " remote users");
    auto impl = std::make_unique<Impl>(std::move(options));
    for (const UserSlot& slot : impl->options.users) {
        Impl::User u;
        u.slot = slot;
        impl->users.push_back(std::move(u));
    }
    ENetAddress address{};
    address.host = ENET_HOST_ANY;
    address.port = impl->options.port;
    // Handshakes in progress may exceed the client cap by a few peers; they are refused then.
    const size_t peers = impl->options.maxClients + 8;
    impl->host = enet_host_create(&address, peers, kChannels, 0, 0);
    if (!impl->host)
        return core::Status::error("cannot listen on UDP port " + std::to_string(impl->options.port) +
                                   " (in use by another program, or not allowed); choose another with --port");
    impl->host->maximumPacketSize = kMaxPacketBytes;
    impl->packet.reserve(kMaxPacketBytes);
    impl->keepalive = std::make_unique<Keepalive>(impl->host, impl->mutex);
    return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::service(int64_t deadlineNs) {
    std::lock_guard lock(impl_->mutex);
    ENetEvent ev;
    while (impl_->keepalive->take(ev)) impl_->handle(ev);
    while (true) {
        const int64_t now = monotonicNs();
        const uint32_t waitMs = deadlineNs > now ? uint32_t(std::min<int64_t>((deadlineNs - now) / 1'000'000, 1000)) : 0;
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

size_t Server::userCount() const { return impl_->users.size(); }
bool Server::connected(size_t user) const { return user < impl_->users.size() && impl_->users[user].peer; }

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
    // Unsequenced: a frame that arrives after a newer one is still a useful baseline and sample.
    const uint32_t flags = m.options.lockstep ? ENET_PACKET_FLAG_RELIABLE : ENET_PACKET_FLAG_UNSEQUENCED;
    for (auto& p : m.peers) {
        if (p->state != Impl::State::Streaming) continue;
        m.packet.clear();
        if (!m.encoder.encode(times, p->ack, m.packet)) continue;
        m.send(*p, m.options.lockstep ? kReliable : kStream, flags);
    }
    enet_host_flush(m.host);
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
    for (auto& p : impl_->peers) {
        if (p->state != Impl::State::Streaming) continue;
        rtt += double(p->peer->roundTripTime);
        s.packetsLost += p->stats.packetsLost;
        ++n;
    }
    s.roundTripMs = n ? rtt / double(n) : 0.0;
    return s;
}

LinkStats Server::userStats(size_t user) const {
    std::lock_guard lock(impl_->mutex);
    if (user >= impl_->users.size() || !impl_->users[user].peer) return {};
    const Impl::Peer& p = *impl_->users[user].peer;
    LinkStats s = p.stats;
    s.roundTripMs = double(p.peer->roundTripTime);
    s.clockOffsetMs = p.offsetNs * 1e-6;
    return s;
}

uint16_t Server::port() const { return impl_->host->address.port; }
size_t Server::streamingClients() const { return impl_->streaming(); }

}  // namespace posesynth::net
