#include "posesynth/core/math.hpp"
#include "posesynth/net/session.hpp"

#include "client_relay.hpp"
#include "enet_library.hpp"
#include "keepalive.hpp"
#include "transport.hpp"

#include <enet/enet.h>

#include <algorithm>
#include <cmath>
#include <thread>

namespace posesynth::net {

namespace {

constexpr size_t kJitterFrames = 16;
constexpr int64_t kPingPeriodNs = 200'000'000;
constexpr int64_t kRetryPeriodNs = 500'000'000;
constexpr int64_t kHandshakeStepNs = 1'500'000'000;
constexpr int64_t kConnectStepNs = 1'000'000'000;

// Slerp along the shortest arc for any t (t > 1 extrapolates).
core::Quat slerpAny(core::Quat a, core::Quat b, float t) {
    if (glm::dot(a, b) < 0.0f) b = -b;
    if (t >= 0.0f && t <= 1.0f) return core::slerpShortest(a, b, t);
    return glm::normalize(glm::slerp(a, b, t));
}

}  // namespace

struct Client::Impl {
    enum class State { Down, Connecting, AwaitChallenge, AwaitWelcome, AwaitSession, ReceivingScene, Streaming };
    struct Frame {
        std::optional<uint32_t> tick;
        int64_t evalServerNs = 0;
        int64_t oldestRigServerNs = 0;
        std::vector<core::Pose> poses;
    };

    ClientOptions options;
    EnetLibrary enet;
    ENetHost* host = nullptr;
    ENetPeer* peer = nullptr;
    State state = State::Down;
    Nonce clientNonce{};
    Nonce serverNonce{};
    Welcome welcome;
    SessionInfo session;
    std::optional<SessionToken> lastToken;  // the newest this client was given (also mid-join)
    bool welcomed = false;                  // a Welcome was ever received (the scene is known)
    bool everConnected = false;             // ENet connected at least once during connect()
    std::vector<uint8_t> bundle;
    size_t bundleReceived = 0;
    uint64_t sceneBytes = 0;
    bool bundleComplete = false;
    std::optional<ContentHash> bundleHash;
    ContentHash cachedHash{};  // of options.cachedScene
    std::string refusal;
    JoinError error = JoinError::None;
    bool gaveUp = false;
    bool closing = false;  // the client is leaving on purpose
    uint32_t reconnects = 0;
    int64_t connectStartNs = 0;
    int64_t stageSinceNs = 0;  // the handshake's current step began (Hello sent)
    double joinMs = 0.0;
    int64_t nextRetryNs = 0;
    RefuseReason refuseReason = RefuseReason::Other;  // of the last refusal
    int joinAttempts = 0;                             // connections started by this join
    int64_t nextPingNs = 0;
    int64_t nextProgressNs = 0;
    uint32_t pingSequence = 0;
    uint32_t rigSequence = 0;
    uint32_t rigsThisConnection = 0;  // reset with each connection: its first rigs carry the whole time
    double offsetNs = 0.0;            // server - client
    double rttNs = 0.0;
    bool offsetKnown = false;
    bool tickResync = true;  // the next lockstepTick() call maps its frame to session.tick
    int64_t tickOffset = 0;
    std::optional<uint32_t> lastTick;
    std::optional<uint32_t> firstTick;
    uint64_t framesReceived = 0;
    uint64_t lostBefore = 0;  // Pose frames lost in earlier connections
    JitterEstimator jitter;   // the jitter buffer's depth (jitter.hpp)
    ClientRelay relay;        // the rigs of recent ticks (self view, per-user ages)
    int64_t receiveNs = 0;    // when the event being handled arrived (the keepalive thread's time)
    LinkStats stats;
    std::unique_ptr<PoseFrameDecoder> decoder;
    std::vector<Frame> frames;  // ring, kJitterFrames
    size_t nextFrame = 0;
    std::vector<core::Pose*> decodeTargets;
    std::vector<uint8_t> packet;
    std::vector<Params> params;
    std::vector<UserEvent> userEvents;
    PoseFrameInfo info;
    RigMessage rig;
    std::mutex mutex;  // every ENet call on host once connected (the keepalive thread services it too)
    std::unique_ptr<Keepalive> keepalive;

    void log(const std::string& line) const {
        if (options.log) options.log(line);
    }

    void send(uint8_t channel, uint32_t flags) {
        if (!peer) return;
        ENetPacket* pk = enet_packet_create(packet.data(), packet.size(), flags);
        if (!pk) return;
        stats.packetsSent++;
        stats.bytesSent += packet.size();
        if (enet_peer_send(peer, channel, pk) != 0) enet_packet_destroy(pk);
    }

    template <class Msg>
    void sendMessage(const Msg& msg, uint8_t channel = kReliable, uint32_t flags = ENET_PACKET_FLAG_RELIABLE) {
        packet.clear();
        if (encode(msg, packet)) send(channel, flags);
    }

    // ENet's first retransmission waits for its round trip estimate: the one measured on an
    // earlier connection, else 200 ms (ENet's own default is 500), within [50, 1000] ms.
    uint32_t initialRoundTripMs() const {
        const double measured = rttNs * 1e-6;
        return uint32_t(std::clamp(measured > 0.0 ? 1.5 * measured : 200.0, 50.0, 1000.0));
    }

    bool startConnect(double handshakeSeconds) {
        ++joinAttempts;
        ENetAddress address{};
        if (enet_address_set_host(&address, options.host.c_str()) != 0) {
            refusal = "cannot resolve host '" + options.host + "'";
            error = JoinError::Unreachable;
            return false;
        }
        address.port = options.port;
        peer = enet_host_connect(host, &address, kChannels, 0);
        if (!peer) {
            refusal = "cannot start a connection to " + options.host;
            error = JoinError::Unreachable;
            return false;
        }
        // ENet keeps resending the connection request for the whole handshake time (the connect
        // timeout while joining); the session timeout applies once connected.
        const uint32_t ms = uint32_t(std::max(100.0, handshakeSeconds * 1000.0));
        enet_peer_timeout(peer, 0, ms, ms);
        peer->roundTripTime = initialRoundTripMs();
        state = State::Connecting;
        stageSinceNs = monotonicNs();
        return true;
    }

    void sessionTimeout() {
        if (peer)
            enet_peer_timeout(peer, 0, uint32_t(options.timeoutSeconds * 500), uint32_t(options.timeoutSeconds * 1000));
    }

    void onConnected() {
        everConnected = true;
        if (!peer) return;
        // While joining, the handshake time set at startConnect (the rest of the connect timeout)
        // holds until the scene is complete; a rejoin that holds its scene has the session's.
        if (bundleComplete) sessionTimeout();
        // Never let ENet's throttle drop unreliable packets: Pose frames carry their own deltas.
        enet_peer_throttle_configure(peer, ENET_PEER_PACKET_THROTTLE_INTERVAL, ENET_PEER_PACKET_THROTTLE_SCALE, 0);
        Hello hello;
        // Rejoining after a drop or a server restart asks for the user it had.
        hello.userName = welcomed ? welcome.userName : options.wantedUser;
        clientNonce = randomNonce();
        hello.clientNonce = clientNonce;
        state = State::AwaitChallenge;
        stageSinceNs = monotonicNs();
        sendMessage(hello);
    }

    void fail(JoinError why, std::string text) {
        error = why;
        refusal = std::move(text);
        if (peer) enet_peer_disconnect_now(peer, 0);
        peer = nullptr;
        state = State::Down;
    }

    void onRefuse(std::span<const uint8_t> data) {
        Refuse r;
        if (auto s = decode(data, r); !s) {
            fail(JoinError::Protocol, "the server refused the connection with an unreadable message: " + s.message());
            return;
        }
        std::string text = "the server refused: " + std::string(refuseReasonName(r.reason)) + ": " + r.text;
        refuseReason = r.reason;
        if (r.reason == RefuseReason::VersionMismatch)
            text += " (server protocol version " + std::to_string(r.serverVersion) + ", this client " +
                    std::to_string(kProtocolVersion) + ")";
        fail(JoinError::Refused, text);
    }

    void onChallenge(std::span<const uint8_t> data) {
        Challenge c;
        if (state != State::AwaitChallenge || !decode(data, c)) {
            stats.malformed++;
            return;
        }
        // Who this client is, before it authenticates: its token (a rejoin), the scene it holds.
        Resume resume;
        resume.needsMotion = options.needsMotion;
        if (welcomed)
            resume.token = session.token;
        else
            resume.token = options.token;
        if (bundleComplete && bundleHash)
            resume.sceneHash = bundleHash;
        else if (!welcomed && !options.cachedScene.empty())
            resume.sceneHash = cachedHash;
        sendMessage(resume);
        Auth auth;
        serverNonce = c.serverNonce;
        auth.mac = clientProof(options.key, c.serverNonce, clientNonce);
        state = State::AwaitWelcome;
        sendMessage(auth);
    }

    void onWelcome(std::span<const uint8_t> data) {
        Welcome w;
        if (state != State::AwaitWelcome || !decode(data, w)) {
            stats.malformed++;
            return;
        }
        if (!sameProof(w.serverMac, serverProof(options.key, clientNonce, serverNonce))) {
            fail(JoinError::Refused, "the server does not hold this session's key (--key-file): not joining it");
            return;
        }
        welcome = w;
        state = State::AwaitSession;
    }

    void onSessionInfo(std::span<const uint8_t> data) {
        SessionInfo si;
        if (state != State::AwaitSession || !decode(data, si)) {
            stats.malformed++;
            return;
        }
        session = si;
        lastToken = si.token;
        tickResync = true;
        rigsThisConnection = 0;
        if (si.sceneFollows && !welcomed) {
            bundle.assign(welcome.sceneBundleBytes, 0);
            bundleReceived = 0;
            bundleComplete = false;
            state = State::ReceivingScene;
            welcomed = true;
            return;
        }
        if (!welcomed && !si.sceneFollows && !options.cachedScene.empty()) {  // the cached scene is the server's
            bundle = options.cachedScene;
            bundleComplete = true;
            bundleHash = cachedHash;
            welcomed = true;
            state = State::Streaming;
            log("the scene is the one held from an earlier join: not sent again");
            return;
        }
        if (!welcomed) {
            fail(JoinError::Protocol, "the server sent no scene to a client that holds none");
            return;
        }
        // A rejoin keeps the scene it has (a copy the server still sends is skipped).
        state = si.sceneFollows ? State::ReceivingScene : State::Streaming;
        bundleReceived = 0;
        rejoined();
    }

    void rejoined() {
        // A restarted server counts its ticks from 0 again: forget the old frames.
        if (decoder) decoder->reset();
        for (Frame& f : frames) f.tick.reset();
        if (firstTick && lastTick) {
            const uint64_t span = uint64_t(*lastTick - *firstTick) + 1;
            lostBefore += span > framesReceived ? span - framesReceived : 0;
        }
        firstTick.reset();
        lastTick.reset();
        framesReceived = 0;
        jitter.reset();
        relay.reset();
        offsetKnown = false;
        ++reconnects;
        log("rejoined as user " + welcome.userName +
            (session.replacedStale ? " (the server retired the old connection)" : ""));
    }

    void onSceneChunk(std::span<const uint8_t> data) {
        SceneChunk chunk;
        if (!decode(data, chunk)) {
            stats.malformed++;
            return;
        }
        if (state != State::ReceivingScene) return;
        stats.bytesReceived -= data.size();  // the scene is counted apart from the streams
        if (bundleComplete) {                // a rejoin's copy of the scene this client holds
            bundleReceived += chunk.data.size();
            if (bundleReceived >= chunk.total) state = State::Streaming;
            return;
        }
        if (chunk.total != bundle.size() || size_t(chunk.offset) + chunk.data.size() > bundle.size()) {
            fail(JoinError::Protocol, "the server's scene does not match the size it announced");
            return;
        }
        std::copy(chunk.data.begin(), chunk.data.end(), bundle.begin() + ptrdiff_t(chunk.offset));
        sceneBytes += data.size();
        bundleReceived += chunk.data.size();
        const int64_t now = monotonicNs();
        if (now - connectStartNs > 1'000'000'000 && now >= nextProgressNs && bundleReceived < bundle.size()) {
            nextProgressNs = now + 1'000'000'000;
            log("receiving the scene: " + std::to_string(bundleReceived / 1024) + " of " +
                std::to_string(bundle.size() / 1024) + " KiB");
        }
        if (bundleReceived >= bundle.size()) {
            bundleComplete = true;
            bundleHash = contentHash(bundle);
            state = State::Streaming;
        }
    }

    void onPong(std::span<const uint8_t> data) {
        const int64_t now = monotonicNs();
        Pong pong;
        if (!decode(data, pong)) {
            stats.malformed++;
            return;
        }
        const double rtt = double((now - pong.clientSendNs) - (pong.serverSendNs - pong.serverReceiveNs));
        const double offset = 0.5 * double((pong.serverReceiveNs - pong.clientSendNs) + (pong.serverSendNs - now));
        if (!offsetKnown) {
            rttNs = rtt;
            offsetNs = offset;
            offsetKnown = true;
        } else {
            rttNs = 0.875 * rttNs + 0.125 * rtt;
            // A sample with a longer round trip than usual is less certain: weigh it down.
            const double w = rtt <= rttNs * 1.25 ? 0.2 : 0.02;
            offsetNs = (1.0 - w) * offsetNs + w * offset;
        }
    }

    template <class Msg>
    void take(std::span<const uint8_t> data, std::vector<Msg>& into) {
        Msg m;
        if (!decode(data, m)) {
            stats.malformed++;
            return;
        }
        into.push_back(std::move(m));
    }

    void onReceive(std::span<const uint8_t> data) {
        stats.packetsReceived++;
        stats.bytesReceived += data.size();
        auto header = peekHeader(data);
        if (!header) {
            stats.malformed++;
            return;
        }
        if (header->type == MessageType::Refuse) {
            onRefuse(data);
            return;
        }
        if (header->version != kProtocolVersion) {
            fail(JoinError::Protocol, "the server speaks protocol version " + std::to_string(header->version) +
                                          ", this client " + std::to_string(kProtocolVersion) +
                                          ": use the same PoseSynth version on every machine");
            return;
        }
        switch (header->type) {
            case MessageType::Challenge:
                onChallenge(data);
                return;
            case MessageType::Welcome:
                onWelcome(data);
                return;
            case MessageType::SessionInfo:
                onSessionInfo(data);
                return;
            case MessageType::SceneChunk:
                onSceneChunk(data);
                return;
            case MessageType::PoseFrame:
                onPoseFrame(data);
                return;
            case MessageType::Params:
                take(data, params);
                return;
            case MessageType::UserEvent:
                take(data, userEvents);
                return;
            case MessageType::Pong:
                onPong(data);
                return;
            case MessageType::RigRelay:
                if (state == State::Streaming && !relay.onPacket(data)) stats.malformed++;
                return;
            default:
                stats.malformed++;
                return;
        }
    }

    void onPoseFrame(std::span<const uint8_t> data) {
        if (!decoder || state != State::Streaming) return;
        Frame& slot = frames[nextFrame];
        decodeTargets.clear();
        for (core::Pose& p : slot.poses) decodeTargets.push_back(&p);
        if (auto s = decoder->decode(data, info, decodeTargets); !s) {
            stats.malformed++;
            return;
        }
        slot.tick = info.tick;
        slot.evalServerNs = info.times.evalServerNs;
        slot.oldestRigServerNs = info.times.oldestRigServerNs;
        nextFrame = (nextFrame + 1) % frames.size();
        const int64_t now = receiveNs ? receiveNs : monotonicNs();
        // Lost = ticks between the first and the newest that never arrived (late ones count as
        // arrived: frames may come out of order).
        if (!firstTick) firstTick = info.tick;
        ++framesReceived;
        jitter.arrival(now, info.times.evalServerNs);
        if (!lastTick || info.tick > *lastTick) lastTick = info.tick;
    }

    void handle(ENetEvent& ev) {
        switch (ev.type) {
            case ENET_EVENT_TYPE_CONNECT:
                onConnected();
                break;
            case ENET_EVENT_TYPE_DISCONNECT:
                peer = nullptr;
                if (closing) break;
                if (state == State::Streaming)
                    log("lost the server; " + std::string(options.reconnect ? "reconnecting" : "leaving"));
                else if (error == JoinError::None)
                    error = state == State::Connecting ? JoinError::Unreachable : JoinError::Timeout;
                state = State::Down;
                nextRetryNs = monotonicNs() + kRetryPeriodNs;
                if (!options.reconnect && bundleComplete) gaveUp = true;
                break;
            case ENET_EVENT_TYPE_RECEIVE:
                onReceive(std::span<const uint8_t>(ev.packet->data, ev.packet->dataLength));
                enet_packet_destroy(ev.packet);
                break;
            case ENET_EVENT_TYPE_NONE:
                break;
        }
    }

    void serviceOnce(uint32_t waitMs) {
        if (state != State::Streaming) capRetransmitTimeouts(peer);  // while joining (transport.hpp)
        ENetEvent ev;
        int r = enet_host_service(host, &ev, waitMs);
        while (r > 0) {
            receiveNs = monotonicNs();
            handle(ev);
            r = enet_host_service(host, &ev, 0);
        }
    }

    void housekeeping() {
        const int64_t now = monotonicNs();
        if (state == State::Down && bundleComplete && options.reconnect && !gaveUp && error != JoinError::Refused &&
            now >= nextRetryNs) {
            nextRetryNs = now + kRetryPeriodNs;
            error = JoinError::None;
            startConnect(std::max(1.0, options.timeoutSeconds));
        }
        if (state == State::Streaming && now >= nextPingNs) {
            nextPingNs = now + kPingPeriodNs;
            Ping ping;
            ping.clientSendNs = now;
            ping.sequence = ++pingSequence;
            packet.clear();
            if (encode(ping, packet)) send(kPing, ENET_PACKET_FLAG_UNSEQUENCED);
        }
    }

    // connect(): until the scene is complete, a refusal, or the connect timeout; a connection
    // lost on the way (a lossy link, the server dropping a handshake under a flood) is tried again.
    bool join(std::string& why, JoinError& code);

    // The jitter buffer's depth: one tick + k x the measured jitter, within its bounds (jitter.hpp).
    double delayNs() const {
        return options.jitterDelayMs > 0.0 ? options.jitterDelayMs * 1e6 : jitter.depthMs() * 1e6;
    }

    const Frame* find(uint32_t tick) const {
        for (const Frame& f : frames)
            if (f.tick && *f.tick == tick) return &f;
        return nullptr;
    }
};

bool Client::Impl::join(std::string& why, JoinError& code) {
    connectStartNs = monotonicNs();
    const int64_t deadline = connectStartNs + int64_t(options.connectTimeoutSeconds * 1e9);
    if (!startConnect(options.connectTimeoutSeconds)) {
        code = error;
        why = refusal;
        return false;
    }
    while (!(state == State::Streaming && bundleComplete)) {
        const int64_t now = monotonicNs();
        // A retried attempt refused as "user taken" may be refused by this client's own earlier
        // attempt (its Welcome lost on the way): the server retires that silent connection soon,
        // so try again until the deadline rather than give up.
        if (error == JoinError::Refused && refuseReason == RefuseReason::UserTaken && joinAttempts > 1 &&
            now + kRetryPeriodNs < deadline) {
            error = JoinError::None;
            state = State::Down;
            nextRetryNs = now + kRetryPeriodNs;
            log("the user is still held by this client's earlier attempt: trying again");
        }
        const bool refused = error == JoinError::Refused || error == JoinError::Protocol;
        if (refused || now > deadline) {
            code = error;
            why = refusal;
            if (!refused && refuseReason == RefuseReason::UserTaken && !refusal.empty()) {
                code = JoinError::Refused;  // still taken at the deadline: the refusal stands
            } else if (!refused || why.empty()) {
                code = everConnected ? JoinError::Timeout : JoinError::Unreachable;
                why = code == JoinError::Unreachable
                          ? "no PoseSynth server answers there (is 'posesynth serve' running, and the port right?)"
                          : "the server did not complete the handshake in time (connect timeout " +
                                std::to_string(options.connectTimeoutSeconds) + " s)";
            }
            if (peer) enet_peer_disconnect_now(peer, 0);
            peer = nullptr;
            return false;
        }
        // The server drops a connection that has not said Hello within 1 s, telling it by one
        // datagram a lossy link may lose: a handshake with no answer for 1.5 s starts afresh.
        // ENet's own retries of a connection request back off (doubling): a burst of lost
        // datagrams would cost seconds; a fresh request every second does not.
        const bool handshaking =
            state == State::AwaitChallenge || state == State::AwaitWelcome || state == State::AwaitSession;
        if ((handshaking && now - stageSinceNs > kHandshakeStepNs) ||
            (state == State::Connecting && now - stageSinceNs > kConnectStepNs)) {
            if (peer) enet_peer_reset(peer);
            peer = nullptr;
            state = State::Down;
            nextRetryNs = now;
        }
        if (state == State::Down && now >= nextRetryNs) {
            // Start again: a new connection, a new handshake, the scene from the start.
            error = JoinError::None;
            welcomed = false;
            bundleComplete = false;
            if (!startConnect(double(deadline - now) * 1e-9)) {
                code = error;
                why = refusal;
                return false;
            }
        }
        serviceOnce(10);
    }
    joinMs = double(monotonicNs() - connectStartNs) * 1e-6;
    sessionTimeout();
    return true;
}

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Client::~Client() {
    if (!impl_ || !impl_->host) return;
    impl_->keepalive.reset();
    impl_->closing = true;
    if (impl_->peer && impl_->state == Impl::State::Streaming) {
        impl_->sendMessage(Leave{});
        // After the Leave is delivered (a plain disconnect would discard it at the server), and
        // with data that says so: the server logs a leave, not a loss.
        enet_peer_disconnect_later(impl_->peer, kDisconnectLeave);
        const int64_t end = monotonicNs() + 300'000'000;
        while (impl_->peer && monotonicNs() < end) impl_->serviceOnce(10);
    }
    enet_host_destroy(impl_->host);
}

core::Result<std::unique_ptr<Client>> Client::connect(ClientOptions options, JoinError* why) {
    auto setWhy = [&](JoinError e) {
        if (why) *why = e;
    };
    auto impl = std::make_unique<Impl>();
    if (!impl->enet.ok() || !cryptoReady()) {
        setWhy(JoinError::Unreachable);
        return core::Status::error("the network libraries (ENet, libsodium) could not start");
    }
    impl->options = std::move(options);
    if (!impl->options.cachedScene.empty()) impl->cachedHash = contentHash(impl->options.cachedScene);
    impl->host = enet_host_create(nullptr, 1, kChannels, 0, 0);
    if (!impl->host) {
        setWhy(JoinError::Unreachable);
        return core::Status::error("cannot open a UDP socket");
    }
    impl->packet.reserve(kMaxPacketBytes);
    std::unique_ptr<Client> client(new Client(std::move(impl)));
    Impl& m = *client->impl_;
    const std::string where = m.options.host + ":" + std::to_string(m.options.port);
    std::string text;
    JoinError code = JoinError::None;
    if (!m.join(text, code)) {
        setWhy(code);
        return core::Status::error(where + ": " + text);
    }
    setWhy(JoinError::None);
    // Serviced 2 ms after the owner's last call: Pose frames get their arrival times (jitter.hpp).
    m.keepalive = std::make_unique<Keepalive>(m.host, m.mutex, 2);
    return client;
}

const Welcome& Client::welcome() const {
    return impl_->welcome;
}
const std::vector<uint8_t>& Client::sceneBundle() const {
    return impl_->bundle;
}

void Client::setLayouts(std::vector<core::LayoutPtr> layouts) {
    Impl& m = *impl_;
    m.frames.assign(kJitterFrames, {});
    for (Impl::Frame& f : m.frames)
        for (const core::LayoutPtr& l : layouts) f.poses.push_back(core::Pose::rest(l));
    m.decodeTargets.reserve(layouts.size());
    m.decoder = std::make_unique<PoseFrameDecoder>(std::move(layouts));
    m.jitter.setInterval(1000.0 / std::max(1.0, m.welcome.tickRateHz));
}

void Client::service(int64_t deadlineNs) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    ENetEvent ev;
    while (m.keepalive->take(ev, &m.receiveNs)) m.handle(ev);
    while (true) {
        m.housekeeping();
        const int64_t now = monotonicNs();
        const uint32_t waitMs = deadlineNs > now ? uint32_t(std::min<int64_t>((deadlineNs - now) / 1'000'000, 50)) : 0;
        m.serviceOnce(waitMs);
        // Less than a millisecond left (ENet waits in whole milliseconds): return, do not spin.
        if (waitMs == 0 || monotonicNs() >= deadlineNs) break;
    }
    m.keepalive->serviced();
    enet_host_flush(m.host);
}

void Client::sendRig(const core::RigSample& sample, std::optional<uint32_t> lockstepTick) {
    Impl& m = *impl_;
    std::lock_guard lock(m.mutex);
    if (m.state != Impl::State::Streaming) return;
    m.rig.sequence = ++m.rigSequence;
    // The short form; the whole sample time in the first rigs of a connection and every 64th, so
    // the server always holds a recent one to extend the others against (its pings too).
    m.rig.shortForm = true;
    m.rig.timeFull = m.rigsThisConnection < 16 || m.rigSequence % 64 == 0;
    ++m.rigsThisConnection;
    m.rig.compactHands = m.options.compactHands;
    m.rig.lockstepTick = lockstepTick;
    m.rig.sampleHostNs = sample.hostTimeNs;
    m.rig.displayHostNs = sample.displayTimeNs;
    m.rig.poseAck = m.decoder ? m.decoder->newestTick() : std::nullopt;
    m.rig.calibrate = sample.calibrate;
    m.rig.rig = sample.rig;
    m.packet.clear();
    if (!encode(m.rig, m.packet)) return;
    m.send(lockstepTick ? kReliable : kStream, lockstepTick ? ENET_PACKET_FLAG_RELIABLE : ENET_PACKET_FLAG_UNSEQUENCED);
    enet_host_flush(m.host);
}

bool Client::posesAt(int64_t displayNs, std::span<core::Pose* const> poses, double* ageMs, uint32_t* tickShown) {
    Impl& m = *impl_;
    // The two newest frames around the target time (server clock), by evaluation time.
    const Impl::Frame* newest = nullptr;
    for (const Impl::Frame& f : m.frames)
        if (f.tick && (!newest || *f.tick > *newest->tick)) newest = &f;
    if (!newest) return false;
    const double delayNs = m.delayNs();
    const double target = double(displayNs) + m.offsetNs - delayNs;
    const Impl::Frame* before = nullptr;
    const Impl::Frame* after = nullptr;
    for (const Impl::Frame& f : m.frames) {
        if (!f.tick) continue;
        if (double(f.evalServerNs) <= target && (!before || f.evalServerNs > before->evalServerNs)) before = &f;
        if (double(f.evalServerNs) > target && (!after || f.evalServerNs < after->evalServerNs)) after = &f;
    }
    const Impl::Frame* a = before;
    const Impl::Frame* b = after;
    float t = 0.0f;
    if (a && b) {
        t = float((target - double(a->evalServerNs)) / double(std::max<int64_t>(1, b->evalServerNs - a->evalServerNs)));
    } else if (a) {
        // Late: extrapolate from the frame before it, at most maxExtrapolationMs.
        const Impl::Frame* prev = nullptr;
        for (const Impl::Frame& f : m.frames)
            if (f.tick && f.evalServerNs < a->evalServerNs && (!prev || f.evalServerNs > prev->evalServerNs)) prev = &f;
        if (prev) {
            const double ahead = std::min(target - double(a->evalServerNs), m.options.maxExtrapolationMs * 1e6);
            // Along the pair's span, at least its ticks at the nominal rate: two ticks a slow server
            // evaluated close together are not extrapolated far beyond them.
            const double tickNs = 1e9 / std::max(1.0, m.welcome.tickRateHz);
            const double span =
                std::max(double(a->evalServerNs - prev->evalServerNs), double(*a->tick - *prev->tick) * tickNs);
            t = 1.0f + float(ahead / std::max(1.0, span));
            b = a;
            a = prev;
        } else {
            b = a;
        }
    } else {
        a = b;  // everything is newer than the target: show the oldest
    }
    for (size_t i = 0; i < poses.size() && i < a->poses.size(); ++i) {
        const core::Pose& pa = a->poses[i];
        const core::Pose& pb = b->poses[i];
        core::Pose& out = *poses[i];
        if (a == b || t == 0.0f) {
            out.anchorPosition = pa.anchorPosition;
            out.anchorRotation = pa.anchorRotation;
            out.pelvisOffset = pa.pelvisOffset;
            std::copy(pa.joints.begin(), pa.joints.end(), out.joints.begin());
            continue;
        }
        out.anchorPosition = pa.anchorPosition + (pb.anchorPosition - pa.anchorPosition) * t;
        out.anchorRotation = slerpAny(pa.anchorRotation, pb.anchorRotation, t);
        out.pelvisOffset = pa.pelvisOffset + (pb.pelvisOffset - pa.pelvisOffset) * t;
        for (size_t j = 0; j < out.joints.size() && j < pa.joints.size(); ++j)
            out.joints[j] = slerpAny(pa.joints[j], pb.joints[j], t);
    }
    if (tickShown) *tickShown = *(t > 0.0f ? b : a)->tick;
    if (ageMs) {
        const Impl::Frame* used = t > 0.0f ? b : a;
        *ageMs =
            used->oldestRigServerNs ? (double(displayNs) + m.offsetNs - double(used->oldestRigServerNs)) * 1e-6 : -1.0;
    }
    return true;
}

bool Client::posesForTick(uint32_t tick, std::span<core::Pose* const> poses) {
    const Impl::Frame* f = impl_->find(tick);
    if (!f) return false;
    for (size_t i = 0; i < poses.size() && i < f->poses.size(); ++i) {
        poses[i]->anchorPosition = f->poses[i].anchorPosition;
        poses[i]->anchorRotation = f->poses[i].anchorRotation;
        poses[i]->pelvisOffset = f->poses[i].pelvisOffset;
        std::copy(f->poses[i].joints.begin(), f->poses[i].joints.end(), poses[i]->joints.begin());
    }
    return true;
}

const RigRelay* Client::relayAt(int64_t displayNs) const {
    return impl_->relay.at(double(displayNs) + impl_->offsetNs - impl_->delayNs());
}
const RigRelay* Client::relayForTick(uint32_t tick) const {
    return impl_->relay.forTick(tick);
}
int64_t Client::toLocalNs(int64_t serverNs) const {
    return serverNs - int64_t(impl_->offsetNs);
}
const JitterEstimator& Client::jitter() const {
    return impl_->jitter;
}

double Client::displayDelayMs() const {
    return impl_->delayNs() * 1e-6;
}
bool Client::connected() const {
    return impl_->state == Impl::State::Streaming;
}
const SessionToken& Client::sessionToken() const {
    return impl_->session.token;
}
uint64_t Client::sceneBytes() const {
    return impl_->sceneBytes;
}
double Client::joinMs() const {
    return impl_->joinMs;
}

uint32_t Client::lockstepTick(uint64_t frame) {
    Impl& m = *impl_;
    if (m.tickResync) {
        m.tickOffset = int64_t(m.session.tick) - int64_t(frame);
        m.tickResync = false;
    }
    return uint32_t(int64_t(frame) + m.tickOffset);
}
bool Client::gaveUp() const {
    return impl_->gaveUp || impl_->error == JoinError::Refused;
}
uint32_t Client::reconnects() const {
    return impl_->reconnects;
}

LinkStats Client::stats() const {
    LinkStats s = impl_->stats;
    s.packetsLost = impl_->lostBefore;
    if (impl_->firstTick && impl_->lastTick) {
        const uint64_t span = uint64_t(*impl_->lastTick - *impl_->firstTick) + 1;
        s.packetsLost += span > impl_->framesReceived ? span - impl_->framesReceived : 0;
    }
    s.roundTripMs = impl_->rttNs * 1e-6;
    s.clockOffsetMs = impl_->offsetNs * 1e-6;
    return s;
}

std::vector<Params> Client::takeParams() {
    return std::exchange(impl_->params, {});
}
std::vector<UserEvent> Client::takeUserEvents() {
    return std::exchange(impl_->userEvents, {});
}

}  // namespace posesynth::net
