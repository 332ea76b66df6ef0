// The same client coming back through one address and port (docs/network.md, "Joining"): joins
// in a row through one relay (a UDP relay or NAT that maps every client to its one upstream port;
// a client reconnecting from its own socket looks the same), and a killed client's successor.
// Each join needs one connection attempt: nothing the server still sends for the old connection
// (a disconnect, resent) may end the new one, which ENet could not tell apart.
#include "session_fixtures.hpp"

#include <cstdio>
#include <cstdlib>
#include <string>

using namespace posesynth;
using namespace posesynth::test;

namespace {

// The client's own count of connection attempts, from its "joined in ..., N attempt(s)" line.
struct JoinLog {
    std::vector<std::string> lines;
    int attempts() const {
        for (const std::string& l : lines)
            if (const auto at = l.find(" attempt(s)"); l.rfind("joined in ", 0) == 0 && at != std::string::npos) {
                const auto comma = l.rfind(", ", at);
                return std::atoi(l.substr(comma + 2, at - comma - 2).c_str());
            }
        return -1;
    }
    bool lost() const {
        for (const std::string& l : lines)
            if (l.rfind("lost the server", 0) == 0) return true;
        return false;
    }
};

net::ClientOptions throughRelay(const LossyRelay& relay, const net::SessionKey& key, JoinLog& log) {
    net::ClientOptions co = liveClientOptions(relay.port(), key, "A");
    co.reconnect = false;  // a connection the server's old one cut would end the client: seen below
    co.log = [&log](const std::string& l) { log.lines.push_back(l); };
    return co;
}

// Services the client for `ms`: a connection another one's disconnect cut shows as not connected.
bool staysConnected(net::Client& c, int ms) {
    const int64_t end = msFromNow(ms);
    while (net::monotonicNs() < end) c.service(msFromNow(5));
    return c.connected();
}

}  // namespace

TEST(NetRejoin, JoinsInARowThroughOneRelayEachNeedOneAttempt) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = liveServerOptions(e, key, false);
    o.timeoutSeconds = 2.0;
    auto s = startLiveServer(std::move(o));
    ASSERT_TRUE(s);
    LossyRelay relay(s->port(), 0.0, 0, 1);  // loss-free: every attempt beyond the first is the server's doing
    ServerThread serving(*s);
    std::optional<net::SessionToken> token;
    constexpr int kJoins = 6;
    for (int i = 0; i < kJoins; ++i) {
        JoinLog log;
        net::ClientOptions co = throughRelay(relay, key, log);
        co.token = token;  // what a new `join` process presents: the last one's token
        auto c = net::Client::connect(co);
        ASSERT_TRUE(c) << "join " << i << ": " << c.message();
        EXPECT_EQ(log.attempts(), 1) << "join " << i << " through the relay the last one left by";
        EXPECT_TRUE(staysConnected(*c.value(), 100)) << "join " << i << ": cut by the old connection";
        EXPECT_FALSE(log.lost()) << "join " << i;
        token = c.value()->sessionToken();
        // Leaves (the destructor): the next join comes at once, from the same address and port.
    }
    EXPECT_EQ(s->userRecord(0).joins, uint32_t(kJoins));
    EXPECT_EQ(dropsOf(*s, "stale connection retired"), 0u) << "each left cleanly: nothing stale to retire";
}

TEST(NetRejoin, AKilledClientsSuccessorThroughTheSameRelayIsNotCutOffByTheRetiredConnection) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = liveServerOptions(e, key, false);
    o.timeoutSeconds = 2.0;
    auto s = startLiveServer(std::move(o));
    ASSERT_TRUE(s);
    LossyRelay relay(s->port(), 0.0, 0, 1);
    RawPeer ghost(relay.port());
    auto info = handshakeByHand(ghost, *s, key, "A");
    ASSERT_TRUE(info) << "the welcome carries a session token";
    ASSERT_TRUE(s->connected(0));
    ghost.vanish();  // killed: the server holds its connection, at the relay's address and port

    ServerThread serving(*s);
    JoinLog log;
    net::ClientOptions co = throughRelay(relay, key, log);
    co.token = info->token;
    auto c = net::Client::connect(co);
    ASSERT_TRUE(c) << c.message();
    EXPECT_EQ(log.attempts(), 1);
    EXPECT_TRUE(staysConnected(*c.value(), 300)) << "the retired connection's disconnect reached the new one";
    EXPECT_FALSE(log.lost());
    EXPECT_EQ(dropsOf(*s, "stale connection retired"), 1u) << "recognised by its token, the old one retired";
}
