#pragma once
// Client::Impl: the join state machine, the link and the received frames, shared by client.cpp
// (joining, sending, state) and client_poses.cpp (the Poses shown at a display time).
#include "posesynth/core/math.hpp"
#include "posesynth/net/session.hpp"

#include "client_relay.hpp"
#include "enet_library.hpp"
#include "keepalive.hpp"
#include "transport.hpp"

#include <enet/enet.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

namespace posesynth::net {

namespace {

constexpr size_t kJitterFrames = 16;
constexpr int64_t kPingPeriodNs = 200'000'000;
constexpr int64_t kRetryPeriodNs = 500'000'000;
constexpr int64_t kHandshakeStepNs = 1'500'000'000;
constexpr int64_t kConnectStepNs = 1'000'000'000;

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
    ContentHash cachedHash{};              // of options.cachedScene
    std::vector<Client::SceneFile> files;  // the scene files that came with the bundle (Client::sceneFiles)
    std::string refusal;
    JoinError error = JoinError::None;
    bool gaveUp = false;
    bool closing = false;  // the client is leaving on purpose
    uint32_t reconnects = 0;
    int64_t connectStartNs = 0;
    int64_t stageSinceNs = 0;  // the handshake's current step began (Hello sent)
    double joinMs = 0.0;
    int64_t connectedAtNs = 0;  // the join's last attempt: ENet connected
    int64_t welcomedAtNs = 0;   // its Welcome arrived (the scene follows)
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
        // ENet numbers a connection ++randomSeed, seeded from the host's heap address and the
        // second: a new client in the same process and second would repeat the connection ID of
        // the last one, and a server still holding that connection at the same address and port
        // (a relay, a NAT reusing its mapping) takes the request for a repeat and ignores it.
        const Nonce seed = randomNonce();
        std::memcpy(&host->randomSeed, seed.data(), sizeof host->randomSeed);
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
        connectedAtNs = monotonicNs();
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
        // The files held, each once (a repeated hash is malformed), the newest received first.
        for (const Client::SceneFile& f : files) resume.heldFiles.push_back(f.hash);  // a reconnect
        for (const ContentHash& h : options.heldFiles)
            if (std::find(resume.heldFiles.begin(), resume.heldFiles.end(), h) == resume.heldFiles.end())
                resume.heldFiles.push_back(h);
        if (resume.heldFiles.size() > kMaxHeldFiles) resume.heldFiles.resize(kMaxHeldFiles);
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
        welcomedAtNs = monotonicNs();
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
        if (bundleReceived >= bundle.size()) splitSceneFiles();
    }

    // The scene as received: the bundle, then the files SessionInfo::sentFiles lists, each checked
    // against its hash (a file that does not match fails the join and is not kept).
    void splitSceneFiles() {
        uint64_t filesBytes = 0;
        for (const SceneFileRef& f : session.sentFiles) filesBytes += f.bytes;
        if (filesBytes > bundle.size()) {
            fail(JoinError::Protocol, "the server's scene files do not fit in the scene it announced");
            return;
        }
        size_t offset = bundle.size() - size_t(filesBytes);
        std::vector<Client::SceneFile> got;
        for (const SceneFileRef& f : session.sentFiles) {
            Client::SceneFile file{f.hash, std::vector<uint8_t>(bundle.begin() + ptrdiff_t(offset),
                                                                bundle.begin() + ptrdiff_t(offset + f.bytes))};
            offset += f.bytes;
            if (contentHash(file.bytes) != f.hash) {
                const std::span<const uint8_t> described(bundle.data(), bundle.size() - size_t(filesBytes));
                const std::string name = options.fileName ? options.fileName(described, f.hash) : std::string();
                fail(JoinError::Protocol, "the scene file " + (name.empty() ? "" : "'" + name + "' (") +
                                              hexHash(f.hash) + (name.empty() ? "" : ")") +
                                              " from the server does not match its hash (damaged): not kept");
                return;
            }
            got.push_back(std::move(file));
        }
        bundle.resize(bundle.size() - size_t(filesBytes));
        files = std::move(got);
        bundleComplete = true;
        bundleHash = contentHash(bundle);
        state = State::Streaming;
    }

    static std::string hexHash(const ContentHash& h) {
        static constexpr char kDigits[] = "0123456789abcdef";
        std::string out;
        for (uint8_t b : h) {
            out += kDigits[b >> 4];
            out += kDigits[b & 15];
        }
        return out;
    }

    void onPong(std::span<const uint8_t> data) {
        const int64_t now = receiveNs ? receiveNs : monotonicNs();  // when it arrived, not when it is handled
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
                if (state == State::Streaming &&
                    !relay.onPacket(data, (receiveNs ? receiveNs : monotonicNs()) + int64_t(offsetNs)))
                    stats.malformed++;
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

}  // namespace posesynth::net
