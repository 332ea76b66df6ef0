// Stray traffic costs nothing: a flood of forged ENet connection packets and a crowd of idle ENet
// connections (that never send a Hello) while a real client joins. Before the limits, the flood
// kept every new client out for ~31 s and idle connections held their slots for good.

#include "session_fixtures.hpp"

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <random>
#include <thread>

using namespace posesynth;
using namespace posesynth::test;

namespace {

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

double joinMs(const net::ClientOptions& o, std::unique_ptr<net::Client>& out, std::string& error) {
    const int64_t t0 = net::monotonicNs();
    auto c = net::Client::connect(o);
    const double ms = double(net::monotonicNs() - t0) * 1e-6;
    if (c)
        out = std::move(c.value());
    else
        error = c.message();
    return ms;
}

}  // namespace

TEST(NetStrayTraffic, AFloodOfForgedAndIdleConnectionsDoesNotKeepARealClientOut) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    auto s = startLiveServer(liveServerOptions(e, key, false));
    ASSERT_TRUE(s);
    ServerThread serving(*s);

    std::unique_ptr<net::Client> quiet;
    std::string error;
    const double quietMs = joinMs(liveClientOptions(s->port(), key, "A"), quiet, error);
    ASSERT_TRUE(quiet) << error;

    std::unique_ptr<net::Client> b;
    double floodMs = 0.0;
    uint64_t forged = 0, idleConnects = 0;
    {
        // 16 idle connections that come back whenever they are dropped, then 5000 forged
        // connection packets in 0.1 s, every 0.5 s, all through the join.
        IdleConnections idle(s->port(), 16);
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        ForgedFlood flood(s->port(), 5000, 100, 400);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        net::ClientOptions o = liveClientOptions(s->port(), key, "B");
        o.connectTimeoutSeconds = 10.0;  // the bound is checked below; the flood used to cost ~31 s
        floodMs = joinMs(o, b, error);
        ASSERT_TRUE(b) << error << " (the join under the flood)";
        // Past the deadlines, so that the idle connections are dropped for saying nothing.
        std::this_thread::sleep_for(std::chrono::milliseconds(1500));
        forged = flood.sent();
        idleConnects = idle.connects();
    }
    std::printf(
        "join: %.1f ms on a quiet server, %.1f ms under the flood (%llu forged packets, %llu idle connections)\n",
        quietMs, floodMs, (unsigned long long)forged, (unsigned long long)idleConnects);
    for (const auto& [reason, n] : s->drops()) std::printf("  %llu x %s\n", (unsigned long long)n, reason.c_str());
    EXPECT_TRUE(b->connected());
    EXPECT_TRUE(quiet->connected()) << "the client already in is not disturbed";
    EXPECT_GE(forged, 5000u);
    EXPECT_GT(idleConnects, 0u);
    // Generous: the point is that the flood does not lock the client out (it did for ~31 s).
    EXPECT_LT(floodMs, quietMs + 3000.0);
    EXPECT_GT(dropsOf(*s, "handshake not completed") + dropsOf(*s, "connection packet dropped"), 0u)
        << "forged handshakes are dropped";
    EXPECT_GT(dropsOf(*s, "connected but no hello") + dropsOf(*s, "unauthenticated connection dropped"), 0u)
        << "idle connections are dropped";
}
