#pragma once
// What the fault and stray-traffic tests share: the live experiment's Poses, server and client
// options on loopback, a hand-made handshake, forged ENet connection packets.
#include "session_harness.hpp"

#include "posesynth/config/experiment.hpp"
#include "posesynth/net/messages.hpp"

#include <arpa/inet.h>
#include <enet/enet.h>
#include <gtest/gtest.h>

#include <cstring>

namespace posesynth::test {

inline const std::string kLiveExperiment =
    std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml";

inline config::Experiment loadLiveExperiment() {
    auto r = config::loadExperimentFile(kLiveExperiment);
    EXPECT_TRUE(r.ok()) << (r.diagnostics.empty() ? "" : r.diagnostics.front().format());
    return std::move(*r.experiment);
}

inline std::vector<core::LayoutPtr> layoutsOf(const config::Experiment& e) {
    std::vector<core::LayoutPtr> out;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) out.push_back(e.graph.pose(i).layout);
    return out;
}

inline net::ServerOptions liveServerOptions(const config::Experiment& e, const net::SessionKey& key, bool lockstep) {
    net::ServerOptions o;
    o.port = 0;  // any free port
    o.key = key;
    o.users = {{"A", net::OnLeave::Freeze}, {"B", net::OnLeave::Freeze}};
    o.maxClients = 2;
    o.tickRateHz = e.rateHz;
    o.lockstep = lockstep;
    o.sceneBundle = {1, 2, 3, 4};
    o.poseLayouts = layoutsOf(e);
    return o;
}

inline net::ClientOptions liveClientOptions(uint16_t port, const net::SessionKey& key, const std::string& user) {
    net::ClientOptions o;
    o.port = port;
    o.key = key;
    o.wantedUser = user;
    o.connectTimeoutSeconds = 3.0;
    return o;
}

inline std::unique_ptr<net::Server> startLiveServer(net::ServerOptions o) {
    auto s = net::Server::start(std::move(o));
    EXPECT_TRUE(s) << s.message();
    return s ? std::move(s.value()) : nullptr;
}

// Completes the handshake by hand as `user` (a RawPeer); returns the SessionInfo it got.
inline std::optional<net::SessionInfo> handshakeByHand(RawPeer& peer, net::Server& s, const net::SessionKey& key,
                                                       const std::string& user) {
    if (!peer.connect(s)) return std::nullopt;
    net::Hello hello;
    hello.userName = user;
    hello.clientNonce = net::randomNonce();
    std::vector<uint8_t> bytes;
    if (!net::encode(hello, bytes)) return std::nullopt;
    peer.send(bytes);
    peer.pump(s, 100);
    net::Challenge c;
    if (peer.received.empty() || !net::decode(peer.received.back(), c)) return std::nullopt;
    net::Auth auth;
    auth.mac = net::clientProof(key, c.serverNonce, hello.clientNonce);
    bytes.clear();
    if (!net::encode(auth, bytes)) return std::nullopt;
    peer.send(bytes);
    peer.pump(s, 100);
    for (const auto& p : peer.received) {
        net::SessionInfo info;
        if (net::decode(p, info)) return info;
    }
    return std::nullopt;
}

// One ENet connection request as a forged packet would carry it (ENet 1.3's wire layout):
// peer ID 0xFFF with a sent time, then a CONNECT command. It opens a handshake at the server
// that never completes, since nobody answers the server's reply.
inline std::vector<uint8_t> forgedConnectPacket(uint32_t connectId) {
    ENetProtocolHeader header{};
    header.peerID = ENET_HOST_TO_NET_16(
        uint16_t(unsigned(ENET_PROTOCOL_MAXIMUM_PEER_ID) | unsigned(ENET_PROTOCOL_HEADER_FLAG_SENT_TIME)));
    header.sentTime = ENET_HOST_TO_NET_16(1);
    ENetProtocolConnect c{};
    c.header.command =
        uint8_t(unsigned(ENET_PROTOCOL_COMMAND_CONNECT) | unsigned(ENET_PROTOCOL_COMMAND_FLAG_ACKNOWLEDGE));
    c.header.channelID = 0xFF;
    c.header.reliableSequenceNumber = ENET_HOST_TO_NET_16(1);
    c.outgoingPeerID = ENET_HOST_TO_NET_16(0);
    c.incomingSessionID = 0xFF;
    c.outgoingSessionID = 0xFF;
    c.mtu = ENET_HOST_TO_NET_32(1392);
    c.windowSize = ENET_HOST_TO_NET_32(65536);
    c.channelCount = ENET_HOST_TO_NET_32(3);
    c.packetThrottleInterval = ENET_HOST_TO_NET_32(5000);
    c.packetThrottleAcceleration = ENET_HOST_TO_NET_32(2);
    c.packetThrottleDeceleration = ENET_HOST_TO_NET_32(2);
    c.connectID = connectId;
    std::vector<uint8_t> out(sizeof header + sizeof c);
    std::memcpy(out.data(), &header, sizeof header);
    std::memcpy(out.data() + sizeof header, &c, sizeof c);
    return out;
}

inline uint64_t dropsOf(const net::Server& s, const std::string& reasonStart) {
    uint64_t n = 0;
    for (const auto& [reason, count] : s.drops())
        if (reason.rfind(reasonStart, 0) == 0) n += count;
    return n;
}

}  // namespace posesynth::test
