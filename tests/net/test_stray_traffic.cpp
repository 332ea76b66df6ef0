// Stray traffic costs nothing: a flood of forged ENet connection packets and a crowd of idle ENet
// connections (that never send a Hello) while a real client joins. Before the limits, the flood
// kept every new client out for ~31 s and idle connections held their slots for good.

#include "stray_traffic.hpp"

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
    // The flood costs a real client at most a second (issue 18; it locked clients out for ~31 s).
    EXPECT_LT(floodMs, quietMs + 1000.0);
    EXPECT_GT(dropsOf(*s, "handshake not completed") + dropsOf(*s, "connection packet dropped"), 0u)
        << "forged handshakes are dropped";
    EXPECT_GT(dropsOf(*s, "connected but no hello") + dropsOf(*s, "unauthenticated connection dropped"), 0u)
        << "idle connections are dropped";
}
