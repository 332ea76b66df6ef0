#pragma once
// Stray traffic for the tests and the flood tool: bursts of forged ENet connection packets and
// ENet connections that never say Hello (tests/net/test_stray_traffic.cpp, posesynth_net_flood).

#include "session_fixtures.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <random>
#include <thread>

namespace posesynth::test {

// Bursts of forged connection packets (perBurst in burstMs, then a gap), from 32 UDP sockets.
class ForgedFlood {
public:
    ForgedFlood(uint16_t port, int perBurst, int burstMs, int gapMs) {
        for (int i = 0; i < 32; ++i) sockets_.push_back(::socket(AF_INET, SOCK_DGRAM, 0));
        thread_ = std::thread([=, this] {
            sockaddr_in to{};
            to.sin_family = AF_INET;
            to.sin_port = htons(port);
            to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
            std::mt19937 rng(3);
            while (!stop_) {
                const int64_t start = net::monotonicNs();
                for (int k = 0; k < perBurst && !stop_; ++k) {
                    const auto packet = forgedConnectPacket(uint32_t(rng()));
                    ::sendto(sockets_[size_t(k) % sockets_.size()], packet.data(), packet.size(), 0,
                             reinterpret_cast<const sockaddr*>(&to), sizeof to);
                    ++sent_;
                    // Spread the burst over burstMs.
                    const int64_t due = start + int64_t(k + 1) * int64_t(burstMs) * 1'000'000 / perBurst;
                    while (net::monotonicNs() < due - 200'000)
                        std::this_thread::sleep_for(std::chrono::microseconds(100));
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(gapMs));
            }
        });
    }
    ~ForgedFlood() {
        stop_ = true;
        thread_.join();
        for (int s : sockets_) ::close(s);
    }
    uint64_t sent() const { return sent_; }

private:
    std::vector<int> sockets_;
    std::atomic<bool> stop_{false};
    std::atomic<uint64_t> sent_{0};
    std::thread thread_;
};

// ENet connections that complete ENet's handshake and then say nothing; each comes back 100 ms
// after it is dropped.
class IdleConnections {
public:
    IdleConnections(uint16_t port, int count) {
        thread_ = std::thread([=, this] {
            ENetAddress a{};
            enet_address_set_host(&a, "127.0.0.1");
            a.port = port;
            std::vector<ENetHost*> hosts;
            std::vector<int64_t> retry(size_t(count), 0);
            for (int i = 0; i < count; ++i) {
                hosts.push_back(enet_host_create(nullptr, 1, 3, 0, 0));
                enet_host_connect(hosts.back(), &a, 3, 0);
            }
            while (!stop_) {
                for (size_t i = 0; i < hosts.size(); ++i) {
                    ENetEvent ev;
                    while (enet_host_service(hosts[i], &ev, 0) > 0) {
                        if (ev.type == ENET_EVENT_TYPE_CONNECT) ++connects_;
                        if (ev.type == ENET_EVENT_TYPE_DISCONNECT) retry[i] = msFromNow(100);
                        if (ev.type == ENET_EVENT_TYPE_RECEIVE) enet_packet_destroy(ev.packet);
                    }
                    if (retry[i] && net::monotonicNs() > retry[i]) {
                        retry[i] = 0;
                        enet_host_connect(hosts[i], &a, 3, 0);
                    }
                }
                std::this_thread::sleep_for(std::chrono::milliseconds(2));
            }
            for (ENetHost* h : hosts) enet_host_destroy(h);
        });
    }
    ~IdleConnections() {
        stop_ = true;
        thread_.join();
    }
    uint64_t connects() const { return connects_; }

private:
    std::atomic<bool> stop_{false};
    std::atomic<uint64_t> connects_{0};
    std::thread thread_;
};

}  // namespace posesynth::test
