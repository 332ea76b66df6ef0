#pragma once
// Multi-user sessions over ENet (docs/network.md): the server owns a rig per remote user, runs the
// graph and sends every shared Pose to every client each tick; clients send their rig every frame.
//
// Channels: 0 reliable ordered (handshake, scene bundle, parameter changes, joins and leaves),
// 1 unreliable sequenced (rigs, Pose frames; reliable in lockstep mode), 2 unsequenced (pings).
// Handshake: Hello (version, wanted user, client nonce) -> Challenge (server nonce) -> Auth (the
// client's MAC) -> Welcome (user, the server's MAC) + the scene bundle + the current state, or a
// Refuse with its reason, after which the server drops the peer. Everything is single-threaded:
// call service() from the frame loop.

#include "posesynth/core/pose.hpp"
#include "posesynth/core/pose_layout.hpp"
#include "posesynth/core/result.hpp"
#include "posesynth/core/rig_source.hpp"
#include "posesynth/net/jitter.hpp"
#include "posesynth/net/messages.hpp"
#include "posesynth/net/pose_codec.hpp"
#include "posesynth/net/session_key.hpp"

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace posesynth::net {

int64_t monotonicNs();

// Round trip, offset and loss figures kept by both ends.
struct LinkStats {
    double roundTripMs = 0.0;    // smoothed
    double clockOffsetMs = 0.0;  // server clock minus client clock (smoothed)
    uint64_t packetsSent = 0;
    uint64_t packetsReceived = 0;
    uint64_t packetsLost = 0;  // sequence gaps in the unreliable streams
    uint64_t bytesSent = 0;
    uint64_t bytesReceived = 0;
    uint64_t malformed = 0;  // packets that failed to decode (dropped)
};

// What the server keeps of a remote user over the whole session, also after its client left.
struct UserRecord {
    LinkStats link;                 // summed over every connection (round trip and offset: the latest)
    double connectedSeconds = 0.0;  // summed over every connection
    uint32_t joins = 0;             // connections that got the user; reconnects = joins - 1
    uint64_t sceneBytes = 0;        // scene bundle bytes sent to the user's clients
    uint64_t lastSceneBytes = 0;    // the bundle the user's client receives (its size)
    // Each join's time at the server, ms: from the connection's first packet to the moment the
    // client acknowledged everything the Welcome brought (the scene, the state).
    std::vector<double> joinMs;
};

// One rig of the graph, for the relay (Server::broadcastRigs).
struct RelayRig {
    uint8_t rigIndex = 0;  // the graph's rig index (< kMaxUsers)
    int remoteUser = -1;   // the remote user (index into ServerOptions::users) whose client sent it; -1: none
    const core::RigSample* sample = nullptr;  // times on this host's clock; null: no rig yet
};

struct UserSlot {
    std::string name;
    OnLeave onLeave = OnLeave::Freeze;
};

struct ServerOptions {
    uint16_t port = 7420;
    SessionKey key{};
    std::vector<UserSlot> users;  // the remote users, in index order
    size_t maxClients = 8;
    double tickRateHz = 90.0;
    bool lockstep = false;
    double timeoutSeconds = 2.0;       // a silent client is dropped after this
    std::vector<uint8_t> sceneBundle;  // what every client receives, unless userScenes has the user
    // Per user: [0] the bundle for a client with a real headset, [1] for one that replays the
    // user's headless_motion (Resume::needsMotion). Empty: sceneBundle for everyone.
    std::vector<std::array<std::vector<uint8_t>, 2>> userScenes;
    // Per user and bundle as userScenes (empty: none): the model and motion files the bundle names
    // by their contentHash (at most kMaxSceneFiles each). A client is sent those its Resume's
    // heldFiles lacks, after the bundle; a client that holds the bundle and all of them, nothing.
    std::vector<std::array<std::vector<std::shared_ptr<const std::vector<uint8_t>>>, 2>> userSceneFiles;
    std::vector<core::LayoutPtr> poseLayouts;     // the Poses every frame carries, in order
    std::function<void(const std::string&)> log;  // one line per event (joins, refusals, drops)
};

class Server {
public:
    static core::Result<std::unique_ptr<Server>> start(ServerOptions options);
    ~Server();
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    // Handles network events until `deadlineNs` (host monotonic); 0: what is there, no waiting.
    void service(int64_t deadlineNs);

    size_t userCount() const;
    bool connected(size_t user) const;
    // The user's newest rig, its times moved onto this host's clock; false when none arrived
    // since the user joined (or ever).
    bool latestRig(size_t user, core::RigSample& out) const;
    // Lockstep: the user's rig for tick `tick`, if it arrived (older ticks are forgotten).
    bool rigForTick(size_t user, uint32_t tick, core::RigSample& out) const;
    // Every connected user has sent the rig for `tick` (true when nobody is connected? no: false).
    bool allRigsFor(uint32_t tick) const;

    // Sends tick `tick`'s Poses to every streaming client (delta against what each acknowledged).
    void broadcastPoses(uint32_t tick, std::span<const core::Pose* const> poses, int64_t oldestRigNs);
    // Sends tick `tick`'s RigRelay to every streaming client (unreliable; reliable in lockstep):
    // every rig's age at evaluation, and with `withRigs` the rigs themselves but the receiver's
    // own user's (self_view = "local"). Call right after broadcastPoses for the same tick.
    void broadcastRigs(uint32_t tick, std::span<const RelayRig> rigs, bool withRigs);
    // Self view "local" (docs/network.md): per remote user (index into ServerOptions::users), the
    // graph's rig index under which each rig its client sends is forwarded to every other client
    // as soon as it arrives (RigRelay, forwarded); -1 or missing: not forwarded. Not in lockstep.
    // broadcastRigs then carries only the age of a rig forwarded since the last tick.
    void setRigForwarding(std::span<const int> rigOfUser);
    // Reliable, to every streaming client; `state` is also kept as what late joiners receive.
    void broadcastParams(const Params& params);
    // What a client joining now is sent after the scene: the current value of every parameter.
    void setStateProvider(std::function<Params()> provider) { stateProvider_ = std::move(provider); }
    // Called when a user's client joins (true) or leaves/drops (false).
    void onUserChange(std::function<void(size_t user, bool joined)> callback) { userChange_ = std::move(callback); }

    LinkStats stats() const;
    // The user's figures over the whole session (also after its client left); the round trip and
    // offset are the current connection's.
    LinkStats userStats(size_t user) const;
    UserRecord userRecord(size_t user) const;
    // Refusals and drops so far by reason (only reasons that happened), as logged.
    std::vector<std::pair<std::string, uint64_t>> drops() const;
    uint16_t port() const;
    size_t streamingClients() const;

    // The tick the server evaluates next: a (re)joining lockstep client starts there.
    void setTick(uint32_t tick);
    // Lockstep: tick `tick` may be evaluated. Before the start every remote user must be connected
    // with its rig for the tick; after it, every user connected now (a client that vanished is
    // dropped after the timeout and the session carries on; one that comes back joins at the
    // current tick). False while nobody is connected.
    bool lockstepReady(uint32_t tick);

    struct Impl;

private:
    explicit Server(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
    std::function<Params()> stateProvider_;
    std::function<void(size_t, bool)> userChange_;
    friend struct Impl;
};

struct ClientOptions {
    std::string host = "127.0.0.1";
    uint16_t port = 7420;
    SessionKey key{};
    std::string wantedUser;              // empty: the first free user
    double connectTimeoutSeconds = 5.0;  // the whole join: connection, handshake and scene
    double timeoutSeconds = 2.0;
    bool needsMotion = false;           // a simulated headset: the server sends the user's headless_motion
    bool compactHands = true;           // hand joints as the finger-chain positions the IK reads (RigMessage)
    std::optional<SessionToken> token;  // from an earlier connection to this server (Client::sessionToken)
    // A scene bundle this client holds from an earlier join (a cache): its hash goes in the Resume
    // and, when the server's scene for the user is the same, it is not sent again.
    std::vector<uint8_t> cachedScene;
    // The scene files (contentHash) this client's cache holds, at most kMaxHeldFiles: the server
    // does not send them again (Resume::heldFiles).
    std::vector<ContentHash> heldFiles;
    bool reconnect = true;       // after a lost server, keep trying (same user)
    double jitterDelayMs = 0.0;  // a fixed display delay; 0 = the adaptive jitter buffer (jitter.hpp)
    double maxExtrapolationMs = 50.0;
    std::function<void(const std::string&)> log;
    // A scene file's name in the received bundle (the bundle without the files' bytes), for the
    // errors that name it; empty when not found. Unset: a file is named by its hash alone.
    std::function<std::string(std::span<const uint8_t> bundle, const ContentHash& hash)> fileName;
};

// Why connect() failed, for exit codes and messages.
enum class JoinError : uint8_t { None = 0, Unreachable, Refused, Timeout, Protocol };

class Client {
public:
    // Connects, authenticates and receives the scene bundle (blocking, up to the connect timeout).
    static core::Result<std::unique_ptr<Client>> connect(ClientOptions options, JoinError* why = nullptr);
    ~Client();
    Client(const Client&) = delete;
    Client& operator=(const Client&) = delete;

    const Welcome& welcome() const;
    const std::vector<uint8_t>& sceneBundle() const;
    // The scene files the server sent with the bundle (each checked against its hash); the
    // bundle's others are the ClientOptions::heldFiles the server was told of.
    struct SceneFile {
        ContentHash hash{};
        std::vector<uint8_t> bytes;
    };
    const std::vector<SceneFile>& sceneFiles() const;
    // Fetches the scene files `damaged` again within this join (files the bundle names that the
    // cache held but found damaged when it used them): a new connection, presenting the session
    // token, whose Resume leaves them out of the held files, so that the server sends them.
    // sceneBundle() and sceneFiles() are then that connection's. Before setLayouts; blocking, up
    // to the connect timeout; an error (why: the JoinError) when the server refuses or is gone.
    core::Status refetchFiles(const std::vector<ContentHash>& damaged, JoinError* why = nullptr);
    // Sets the Pose list of the frames (from the bundle) before any frame is decoded.
    void setLayouts(std::vector<core::LayoutPtr> layouts);

    void service(int64_t deadlineNs);
    // Lockstep: the tick of the client's frame `frame`. A client that (re)joins starts at the
    // server's current tick (SessionInfo): the first call after a join maps `frame` there.
    uint32_t lockstepTick(uint64_t frame);
    // Lockstep: the next frame maps to the tick this frame had (after a miss).
    void holdLockstepTick();
    // What this client presents when it comes back (ClientOptions::token).
    const SessionToken& sessionToken() const;
    uint64_t sceneBytes() const;  // scene bytes received (0 on a rejoin that kept the scene)
    double joinMs() const;        // connect() until the scene was complete
    // Sends the local rig (lockstep: tagged with the tick it is for).
    void sendRig(const core::RigSample& sample, std::optional<uint32_t> lockstepTick);

    // The shared Poses to show at `displayNs` (this host's clock): interpolated in the jitter
    // buffer, extrapolated at most maxExtrapolationMs when frames are late. False before the first
    // frame. `ageMs`: time from the oldest rig sample (server side) to displayNs. `tickShown`: the
    // tick whose Poses were shown (the newer of the two interpolated).
    bool posesAt(int64_t displayNs, std::span<core::Pose* const> poses, double* ageMs = nullptr,
                 uint32_t* tickShown = nullptr);
    // Lockstep: exactly tick `tick`'s Poses, false if not (yet) received.
    bool posesForTick(uint32_t tick, std::span<core::Pose* const> poses);
    // Lockstep: services the connection until tick `tick`'s Poses are there or `deadlineNs` (host
    // monotonic) passes. False on a miss: `poses` are left as they were (the caller shows its last
    // Poses) and the miss is counted (lockstepMisses). A miss holds the tick: the next frame asks
    // for (and sends its rig for) the same tick again, so a client never runs ahead of the server.
    bool waitPosesForTick(uint32_t tick, int64_t deadlineNs, std::span<core::Pose* const> poses);
    uint64_t lockstepMisses() const;

    // Self view (docs/network.md): the rigs of the tick the jitter buffer shows at `displayNs`
    // (the newest tick evaluated at or before its target, else the oldest held); null before the
    // first RigRelay. Valid until the next service().
    const RigRelay* relayAt(int64_t displayNs) const;
    const RigRelay* relayForTick(uint32_t tick) const;
    // Self view "local": the rig of the graph's rig `rigIndex` (a partner's, forwarded on arrival
    // or in a tick's relay) for a frame evaluated at `nowNs` (this host's clock): the newest held
    // that was sampled at least its rig buffer's depth before now (RigBufferEstimator, jitter.hpp),
    // else the oldest held; null when none came. Valid until the next service().
    const RigMessage* relayedRig(uint8_t rigIndex, int64_t nowNs) const;
    const RigBufferEstimator* rigBuffer(uint8_t rigIndex) const;  // null before a rig of that index
    // A time on the server's clock on this host's clock (the estimated offset).
    int64_t toLocalNs(int64_t serverNs) const;
    const JitterEstimator& jitter() const;

    // How far behind the server's clock posesAt shows (the jitter buffer's delay), ms.
    double displayDelayMs() const;
    bool connected() const;
    bool gaveUp() const;  // reconnecting is off (or failed for good) and the server is gone
    uint32_t reconnects() const;
    LinkStats stats() const;
    // Parameter batches and user events received since the last call (moved out).
    std::vector<Params> takeParams();
    std::vector<UserEvent> takeUserEvents();

    struct Impl;

private:
    explicit Client(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
    uint64_t lockstepMisses_ = 0;
};

}  // namespace posesynth::net
