#pragma once
// The server's state (session.hpp's Server::Impl), shared by server.cpp (the streams, the public
// calls) and server_handshake.cpp (connections: admission, the handshake, the scene, leaving).
// Internal to runtime/net.
#include "posesynth/net/session.hpp"

#include "admission.hpp"
#include "enet_library.hpp"
#include "keepalive.hpp"
#include "transport.hpp"

#include <enet/enet.h>

#include <array>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

namespace posesynth::net {

struct Server::Impl {
    enum class State { AwaitHello, AwaitAuth, Streaming };
    struct Peer {
        ENetPeer* peer = nullptr;
        State state = State::AwaitHello;
        int64_t connectedNs = 0;    // the ENet connection completed
        int64_t firstPacketNs = 0;  // its first connection packet arrived (its join's start)
        int64_t closingSinceNs = 0;
        Nonce clientNonce{};
        Nonce serverNonce{};
        std::string wantedUser;
        std::optional<Resume> resume;
        int user = -1;
        std::optional<uint32_t> ack;
        std::optional<uint32_t> lastRigSequence;
        bool closing = false;           // refused or left: everything it still sends is ignored
        bool sceneInFlight = false;     // its scene is not acknowledged yet: the longer timeout holds
        bool joinOpen = false;          // welcomed, and what the Welcome brought not acknowledged yet
        uint16_t joinLastSequence = 0;  // the last reliable command (channel 0) the Welcome brought
        uint32_t baseWindow = 0;        // ENet's window for the peer (the scene's is wider)
        double offsetNs = 0.0;          // server clock - client clock
        bool offsetKnown = false;
        int64_t lastHeardNs = 0;              // its last message
        std::optional<int64_t> clientTimeNs;  // a recent full time of the client's clock (short-form rigs)
        LinkStats stats;
    };
    struct User {
        UserSlot slot;
        Peer* peer = nullptr;
        bool hasRig = false;
        core::RigSample latest;
        std::deque<std::pair<uint32_t, core::RigSample>> byTick;  // lockstep
        SessionToken token{};  // given to the user's client; presented when it comes back
        bool tokenValid = false;
        UserRecord record;    // over every connection the user had
        int64_t sinceNs = 0;  // the current connection's start
        int forwardRig = -1;  // the graph's rig its rigs are forwarded as on arrival; -1: not (setRigForwarding)
        bool forwardedSinceTick = false;  // a rig of it was forwarded since the last broadcastRigs
    };
    struct Scene {
        std::vector<uint8_t> bytes;
        ContentHash hash{};
        std::vector<std::shared_ptr<const std::vector<uint8_t>>> files;  // ServerOptions::userSceneFiles
        std::vector<ContentHash> fileHashes;
    };

    Server* self = nullptr;
    ServerOptions options;
    EnetLibrary enet;
    ENetHost* host = nullptr;
    std::vector<std::unique_ptr<Peer>> peers;
    std::vector<User> users;
    std::vector<std::array<Scene, 2>> scenes;  // per user: [needs motion]
    PoseFrameEncoder encoder;
    std::vector<uint8_t> packet;  // scratch
    RigMessage rigScratch;
    RigRelay relay;            // scratch of broadcastRigs
    RigRelay forwarded;        // scratch of forwardRig
    int64_t lastEvalNs = 0;    // the evaluation time broadcastPoses sent last
    mutable std::mutex mutex;  // every ENet call on host (the keepalive thread services it too)
    std::unique_ptr<Keepalive> keepalive;
    LinkStats totals;
    AdmissionLimits limits;
    DropCounter drops;
    std::unique_ptr<PendingHandshakes> pending;
    uint32_t tick = 0;  // the next tick (lockstep: the one the server waits for)
    bool lockstepStarted = false;

    explicit Impl(ServerOptions o);

    void log(const std::string& line) const {
        if (options.log) options.log(line);
    }
    static std::string who(const ENetPeer* p);
    void send(Peer& p, uint8_t channel, uint32_t flags);
    template <class Msg>
    void sendMessage(Peer& p, const Msg& msg, uint8_t channel = kReliable, uint32_t flags = ENET_PACKET_FLAG_RELIABLE) {
        packet.clear();
        if (!encode(msg, packet)) return;
        send(p, channel, flags);
    }
    Peer* peerOf(ENetPeer* e);
    size_t streaming() const;
    void malformed(Peer& p) {
        p.stats.malformed++;
        totals.malformed++;
    }

    // server_handshake.cpp
    void refuse(Peer& p, RefuseReason reason, const std::string& text);
    void onConnect(ENetPeer* e);
    void onDisconnect(ENetPeer* e, uint32_t data);
    void freeUser(Peer& p, const char* why);
    void drop(Peer& p, DropReason reason, uint32_t data = 0);  // disconnects now and forgets it
    bool addressInUse(const ENetPeer* peer) const;             // another connection at its address and port
    void expire(int64_t nowNs);                                // deadlines of unauthenticated peers
    int pickUser(const Peer& p, RefuseReason& reason, std::string& text) const;
    void onHello(Peer& p, std::span<const uint8_t> data, const Header& h);
    void onResume(Peer& p, std::span<const uint8_t> data);
    void onAuth(Peer& p, std::span<const uint8_t> data);
    void retireStale(int user);
    // The client has said nothing for kSilentNs: a new client asking for its user replaces it.
    bool silent(const Peer& p) const;
    static constexpr int64_t kSilentNs = 500'000'000;
    void welcome(Peer& p, int user, bool replacedStale);
    void sendScene(Peer& p, const std::vector<uint8_t>& bytes);
    void sendState(Peer& p, int user);
    void joinProgress(Peer& p, int64_t nowNs);  // the scene's window; the join's end, timed

    // server.cpp
    void onRig(Peer& p, std::span<const uint8_t> data, RigMessage& rig);
    // Self view: the rig just received, to every other streaming client at once (RigRelay, forwarded).
    void forwardRig(const Peer& from, User& u, uint32_t sequence);
    void onPing(Peer& p, std::span<const uint8_t> data);
    void onReceive(ENetPeer* e, std::span<const uint8_t> data);
    void handle(ENetEvent& ev);
};

}  // namespace posesynth::net
