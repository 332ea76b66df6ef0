#pragma once
// In-process multi-user sessions on loopback for the tests of runtime/net's transport: a server
// and clients in one process, serviced from one thread (the server runs on a helper thread only
// while clients connect, since connecting blocks), a raw ENet peer for hand-made packets, and a
// lossy UDP relay.
#include "posesynth/net/session.hpp"

#include <enet/enet.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace posesynth::test {

inline int64_t msFromNow(int ms) {
    return net::monotonicNs() + int64_t(ms) * 1'000'000;
}

// Four co-embodied pairs as an experiment file: remote users U0..U7, fused Poses f0..f3.
inline std::string fourPairsExperiment() {
    std::string t = "version = 1\nname = \"four pairs\"\nrate_hz = 90\n[poses]\n";
    for (int u = 0; u < 8; ++u) t += "u" + std::to_string(u) + " = \"humanoid\"\n";
    for (int p = 0; p < 4; ++p) t += "f" + std::to_string(p) + " = \"humanoid\"\n";
    for (int u = 0; u < 8; ++u)
        t += "[[converters]]\nname = \"ik" + std::to_string(u) + "\"\ntype = \"ik\"\nuser = \"U" + std::to_string(u) +
             "\"\noutput = \"u" + std::to_string(u) + "\"\n";
    for (int p = 0; p < 4; ++p) {
        const std::string a = "u" + std::to_string(2 * p), b = "u" + std::to_string(2 * p + 1);
        t += "[[converters]]\nname = \"mix" + std::to_string(p) + "\"\ntype = \"mixer\"\ninputs = [\"" + a + "\", \"" +
             b + "\"]\noutput = \"f" + std::to_string(p) + "\"\nweights = { " + a + " = 0.5, " + b + " = 0.5 }\n";
    }
    for (int u = 0; u < 8; ++u) t += "[users.U" + std::to_string(u) + "]\nsource = \"remote\"\n";
    return t;
}

// Runs server.service() on a thread for as long as it lives (only while nothing else touches it).
class ServerThread {
public:
    explicit ServerThread(net::Server& server)
        : server_(server), thread_([this] {
              while (!stop_) server_.service(msFromNow(2));
          }) {}
    ~ServerThread() {
        stop_ = true;
        thread_.join();
    }

private:
    net::Server& server_;
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

inline core::Result<std::unique_ptr<net::Client>> connectWhileServing(net::Server& server, net::ClientOptions options,
                                                                      net::JoinError* why = nullptr) {
    ServerThread serving(server);
    return net::Client::connect(std::move(options), why);
}

// Services both ends until `done` or the time is up.
inline bool serviceUntil(net::Server& server, std::vector<net::Client*> clients, const std::function<bool()>& done,
                         int ms) {
    const int64_t end = msFromNow(ms);
    while (net::monotonicNs() < end) {
        if (done()) return true;
        server.service(msFromNow(1));
        for (net::Client* c : clients) c->service(0);
    }
    return done();
}

// A bare ENet peer: sends whatever bytes a test makes.
class RawPeer {
public:
    explicit RawPeer(uint16_t port) {
        host_ = enet_host_create(nullptr, 1, 3, 0, 0);
        ENetAddress a{};
        enet_address_set_host(&a, "127.0.0.1");
        a.port = port;
        peer_ = enet_host_connect(host_, &a, 3, 0);
    }
    ~RawPeer() {
        if (host_) enet_host_destroy(host_);
    }
    bool connect(net::Server& server) {
        const int64_t end = msFromNow(3000);
        while (net::monotonicNs() < end) {
            server.service(msFromNow(1));
            ENetEvent ev;
            while (enet_host_service(host_, &ev, 0) > 0) {
                if (ev.type == ENET_EVENT_TYPE_CONNECT) connected_ = true;
                if (ev.type == ENET_EVENT_TYPE_RECEIVE) {
                    received.emplace_back(ev.packet->data, ev.packet->data + ev.packet->dataLength);
                    enet_packet_destroy(ev.packet);
                }
                if (ev.type == ENET_EVENT_TYPE_DISCONNECT) disconnected = true;
            }
            if (connected_) return true;
        }
        return false;
    }
    void send(const std::vector<uint8_t>& bytes, uint8_t channel = 0) {
        ENetPacket* p = enet_packet_create(bytes.data(), bytes.size(), ENET_PACKET_FLAG_RELIABLE);
        enet_peer_send(peer_, channel, p);
        enet_host_flush(host_);
    }
    // Services the peer and the server for `ms`, collecting what arrives.
    void pump(net::Server& server, int ms) {
        const int64_t end = msFromNow(ms);
        while (net::monotonicNs() < end) {
            server.service(msFromNow(1));
            ENetEvent ev;
            while (enet_host_service(host_, &ev, 0) > 0) {
                if (ev.type == ENET_EVENT_TYPE_RECEIVE) {
                    received.emplace_back(ev.packet->data, ev.packet->data + ev.packet->dataLength);
                    enet_packet_destroy(ev.packet);
                }
                if (ev.type == ENET_EVENT_TYPE_DISCONNECT) disconnected = true;
            }
        }
    }
    // Stops answering, as a crashed or unplugged client would (no goodbye).
    void vanish() {
        enet_host_destroy(host_);
        host_ = nullptr;
    }
    std::vector<std::vector<uint8_t>> received;
    bool disconnected = false;

private:
    ENetHost* host_ = nullptr;
    ENetPeer* peer_ = nullptr;
    bool connected_ = false;
};

// UDP relay on loopback: forwards between one client and the server, dropping `loss` of the
// datagrams each way and delaying each by a uniform 0..jitterMs (which also reorders them).
// Optionally bursts (after any datagram, with probability burstChance, the next minRun..maxRun
// datagrams that way are all lost) and outages (everything lost while blocked).
class LossyRelay {
public:
    // listenPort 0: any free port.
    LossyRelay(uint16_t serverPort, double loss, int jitterMs, uint32_t seed, uint16_t listenPort = 0);
    ~LossyRelay();
    uint16_t port() const { return port_; }
    uint64_t dropped() const { return dropped_; }
    uint64_t forwarded() const { return forwarded_; }
    uint64_t bursts() const { return bursts_; }
    // Runs of minRun..maxRun consecutive datagrams lost, each starting with probability `chance`.
    void setBursts(double chance, int minRun, int maxRun) {
        burstChance_ = chance;
        burstMin_ = minRun;
        burstMax_ = maxRun;
    }
    void setBlocked(bool blocked) { blocked_ = blocked; }
    // The sizes of the datagrams forwarded each way (UDP payload bytes), for wire-size reports.
    std::vector<size_t> sizesToServer() const;
    std::vector<size_t> sizesToClient() const;

private:
    void loop();
    bool lose(bool toClient);
    int socket_ = -1;
    uint16_t port_ = 0;
    uint16_t serverPort_ = 0;
    double loss_;
    int jitterMs_;
    std::mt19937 rng_;
    std::atomic<double> burstChance_{0.0};
    std::atomic<int> burstMin_{0}, burstMax_{0};
    int burstLeft_[2] = {0, 0};
    std::atomic<bool> blocked_{false};
    std::atomic<bool> stop_{false};
    std::atomic<uint64_t> dropped_{0};
    std::atomic<uint64_t> forwarded_{0};
    std::atomic<uint64_t> bursts_{0};
    mutable std::mutex sizesMutex_;
    std::vector<size_t> sizes_[2];  // [to client]
    std::thread thread_;
};

}  // namespace posesynth::test
