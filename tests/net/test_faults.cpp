// Faults a lab meets, in one process on loopback: the same client coming back while its stale
// connection is still held, lockstep losing a client and another resuming at the current tick,
// a rejoin that holds the scene already, joins over lossy and bursty links, a 3 s outage.

#include "session_fixtures.hpp"

#include "posesynth/app/net_commands.hpp"
#include "posesynth/app/scene_bundle.hpp"

#include <unistd.h>

#include <fstream>
#include <sstream>

#include <cstdio>

using namespace posesynth;
using namespace posesynth::test;

namespace {

std::vector<uint8_t> lockstepRig(uint32_t tick) {
    net::RigMessage m;
    m.sequence = tick + 1;
    m.lockstepTick = tick;
    m.sampleHostNs = net::monotonicNs();
    m.rig.set(core::BindPoint::Head, {core::Vec3(0, 1.7f, 0), core::kIdentityQuat});
    std::vector<uint8_t> bytes;
    EXPECT_TRUE(net::encode(m, bytes));
    return bytes;
}

core::RigSample headAt(float x) {
    core::RigSample s;
    s.rig.set(core::BindPoint::Head, {core::Vec3(x, 1.6f, 0), core::kIdentityQuat});
    s.hostTimeNs = net::monotonicNs();
    return s;
}

}  // namespace

TEST(NetFaults, AClientComingBackWithItsTokenIsAcceptedAtOnceWhileItsStaleConnectionLingers) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = liveServerOptions(e, key, false);
    o.timeoutSeconds = 2.0;
    auto s = startLiveServer(std::move(o));
    ASSERT_TRUE(s);
    auto b = connectWhileServing(*s, liveClientOptions(s->port(), key, "B"));
    ASSERT_TRUE(b) << b.message();
    RawPeer ghost(s->port());
    auto info = handshakeByHand(ghost, *s, key, "A");
    ASSERT_TRUE(info) << "the welcome carries a session token";
    ASSERT_TRUE(s->connected(0));
    ghost.vanish();  // killed: no goodbye; the server still holds A's connection for up to 2 s

    net::JoinError why{};
    auto stranger = connectWhileServing(*s, liveClientOptions(s->port(), key, "A"), &why);
    ASSERT_FALSE(stranger) << "without the token, A is still taken";
    EXPECT_NE(stranger.message().find("already taken"), std::string::npos) << stranger.message();

    net::ClientOptions back = liveClientOptions(s->port(), key, "A");
    back.token = info->token;
    const int64_t t0 = net::monotonicNs();
    auto a = connectWhileServing(*s, back);
    const double ms = double(net::monotonicNs() - t0) * 1e-6;
    ASSERT_TRUE(a) << a.message() << " (a full session: its own stale connection must not count)";
    std::printf("rejoin with the token: accepted in %.1f ms\n", ms);
    EXPECT_LT(ms, 1500.0) << "at once, not after the 2 s timeout";
    EXPECT_EQ(a.value()->welcome().userName, "A");
    EXPECT_TRUE(s->connected(0));
    EXPECT_TRUE(s->connected(1)) << "the other user carries on";
    EXPECT_EQ(dropsOf(*s, "stale connection retired"), 1u);
    const net::UserRecord r = s->userRecord(0);
    EXPECT_EQ(r.joins, 2u);
}

TEST(NetFaults, LockstepCarriesOnWithoutAVanishedClientAndARejoinerResumesAtTheCurrentTick) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = liveServerOptions(e, key, true);
    o.timeoutSeconds = 0.5;
    auto s = startLiveServer(std::move(o));
    ASSERT_TRUE(s);
    auto a = connectWhileServing(*s, liveClientOptions(s->port(), key, "A"));
    ASSERT_TRUE(a) << a.message();
    net::Client& ca = *a.value();
    RawPeer ghost(s->port());
    ASSERT_TRUE(handshakeByHand(ghost, *s, key, "B"));

    // Both clients' rigs: ticks 0..9 go ahead.
    uint32_t tick = 0;
    for (; tick < 10; ++tick) {
        s->setTick(tick);
        ca.sendRig(headAt(0.1f), ca.lockstepTick(tick));
        ghost.send(lockstepRig(tick));
        ASSERT_TRUE(serviceUntil(
            *s, {&ca}, [&] { return s->lockstepReady(tick); }, 3000))
            << "tick " << tick;
    }
    // B vanishes: the server waits for it only until the timeout drops it, then carries on.
    ghost.vanish();
    s->setTick(tick);
    ca.sendRig(headAt(0.1f), ca.lockstepTick(tick));
    const int64_t t0 = net::monotonicNs();
    ASSERT_TRUE(serviceUntil(
        *s, {&ca}, [&] { return s->lockstepReady(tick); }, 4000))
        << "the session carries on without B";
    std::printf("lockstep: B dropped and tick %u evaluated %.0f ms after B vanished\n", tick,
                double(net::monotonicNs() - t0) * 1e-6);
    EXPECT_FALSE(s->connected(1));
    for (++tick; tick < 20; ++tick) {
        s->setTick(tick);
        ca.sendRig(headAt(0.1f), ca.lockstepTick(tick));
        ASSERT_TRUE(serviceUntil(
            *s, {&ca}, [&] { return s->lockstepReady(tick); }, 3000))
            << "tick " << tick;
    }

    // B comes back (a new process: its frames start at 0) and resumes at the current tick.
    s->setTick(tick);
    auto b = connectWhileServing(*s, liveClientOptions(s->port(), key, "B"));
    ASSERT_TRUE(b) << b.message();
    net::Client& cb = *b.value();
    EXPECT_EQ(cb.lockstepTick(0), tick) << "frame 0 of the rejoined client is the server's current tick";
    EXPECT_EQ(cb.lockstepTick(5), tick + 5);
    ca.sendRig(headAt(0.1f), ca.lockstepTick(tick));
    EXPECT_FALSE(serviceUntil(
        *s, {&ca, &cb}, [&] { return s->lockstepReady(tick); }, 200))
        << "B is waited for again";
    cb.sendRig(headAt(0.2f), cb.lockstepTick(0));
    ASSERT_TRUE(serviceUntil(
        *s, {&ca, &cb}, [&] { return s->lockstepReady(tick); }, 3000));
    core::RigSample got;
    ASSERT_TRUE(s->rigForTick(1, tick, got));
    EXPECT_NEAR(got.rig[core::BindPoint::Head].pose.position.x, 0.2f, 1e-3f);
}

TEST(NetFaults, EachClientGetsItsOwnSceneAndARejoinThatHoldsItGetsNoneAgain) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    // The live experiment's bundles: without a clip, and with the user's own headless_motion.
    net::ServerOptions o = liveServerOptions(e, key, false);
    for (const std::string user : {"A", "B"}) {
        auto plain = app::makeSceneBundle(e, std::string());
        auto withMotion = app::makeSceneBundle(e, user);
        ASSERT_TRUE(plain && withMotion);
        o.userScenes.push_back({std::move(plain.value()), std::move(withMotion.value())});
    }
    auto all = app::makeSceneBundle(e);
    ASSERT_TRUE(all);
    const std::vector<std::array<std::vector<uint8_t>, 2>> scenes = o.userScenes;
    auto s = startLiveServer(o);
    ASSERT_TRUE(s);
    const uint16_t port = s->port();
    o.port = port;
    net::ClientOptions co = liveClientOptions(port, key, "A");
    co.needsMotion = true;
    co.connectTimeoutSeconds = 10.0;
    auto a = connectWhileServing(*s, co);
    ASSERT_TRUE(a) << a.message();
    auto b = connectWhileServing(*s, liveClientOptions(port, key, "B"));
    ASSERT_TRUE(b) << b.message();
    EXPECT_EQ(a.value()->sceneBundle(), scenes[0][1]) << "A's simulated headset gets A's clip";
    EXPECT_EQ(b.value()->sceneBundle(), scenes[1][0]) << "a real headset gets no clip";
    std::printf("scene per client: %zu B with its clip, %zu B without; every clip to everyone was %zu B\n",
                scenes[0][1].size(), scenes[1][0].size(), all.value().size());
    EXPECT_LT(scenes[0][1].size(), all.value().size());
    EXPECT_LT(scenes[1][0].size(), 64u * 1024u);
    EXPECT_EQ(s->userRecord(0).lastSceneBytes, scenes[0][1].size());

    // The server restarts with the same scene: the clients come back and are not sent it again.
    s.reset();
    s = startLiveServer(o);
    ASSERT_TRUE(s);
    ASSERT_TRUE(serviceUntil(
        *s, {a.value().get(), b.value().get()},
        [&] { return a.value()->connected() && b.value()->connected() && s->connected(0) && s->connected(1); }, 6000));
    EXPECT_EQ(a.value()->reconnects(), 1u);
    EXPECT_EQ(s->userRecord(0).sceneBytes, 0u) << "the scene the client holds is not sent again";
    EXPECT_EQ(s->userRecord(1).sceneBytes, 0u);
}

namespace {

struct LossyJoin {
    bool ok = false;
    double ms = 0.0;
    std::string error;
    std::vector<double> serverJoinMs;  // the server's record of A's joins (UserRecord::joinMs)
};

// One join of user A over a relay with the live experiment's scene for a simulated headset
// (`needsMotion`: A's clip goes along) or a real one.
LossyJoin joinThrough(double loss, int jitterMs, bool bursts, bool needsMotion, double timeoutS, uint32_t seed) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = liveServerOptions(e, key, false);
    for (const std::string user : {"A", "B"}) {
        auto plain = app::makeSceneBundle(e, std::string());
        auto withMotion = app::makeSceneBundle(e, user);
        o.userScenes.push_back({std::move(plain.value()), std::move(withMotion.value())});
    }
    auto s = startLiveServer(o);
    LossyJoin r;
    if (!s) return r;
    LossyRelay relay(s->port(), loss, jitterMs, seed);
    if (bursts) relay.setBursts(0.04, 5, 10);
    net::ClientOptions co = liveClientOptions(relay.port(), key, "A");
    co.needsMotion = needsMotion;
    co.connectTimeoutSeconds = timeoutS;
    const int64_t t0 = net::monotonicNs();
    auto c = connectWhileServing(*s, co);
    r.ms = double(net::monotonicNs() - t0) * 1e-6;
    r.ok = bool(c);
    if (!c) r.error = c.message();
    // The server times the join once the client has acknowledged everything the Welcome brought.
    if (c)
        serviceUntil(
            *s, {c.value().get()}, [&] { return !s->userRecord(0).joinMs.empty(); }, 5000);
    r.serverJoinMs = s->userRecord(0).joinMs;
    std::printf("join at %.0f %% loss, 0-%d ms jitter%s, %s: %s in %.0f ms (relay: %llu dropped, %llu bursts)\n",
                loss * 100, jitterMs, bursts ? ", bursts of 5-10" : "",
                needsMotion ? "simulated headset (scene with its clip)" : "real headset", r.ok ? "joined" : "FAILED",
                r.ms, (unsigned long long)relay.dropped(), (unsigned long long)relay.bursts());
    return r;
}

}  // namespace

// A join completes within 3 s (the bound) over lossy and jittery (which reorders) links,
// and also with bursts of 5-10 lost datagrams: a real headset's (the live scene without a clip:
// ~4 kB) and a simulated headset's (its user's clip along: 0.75 MB deflated). The server records
// each join's time once (from its first connection packet to the scene acknowledged).
TEST(NetFaults, JoinsCompleteOverLossyJitteryAndBurstyLinks) {
    struct Case {
        double loss;
        int jitter;
        bool bursts;
    };
    for (const bool simulated : {false, true})
        for (const Case c : {Case{0.10, 30, false}, Case{0.20, 60, false}, Case{0.10, 30, true}}) {
            const LossyJoin j = joinThrough(c.loss, c.jitter, c.bursts, simulated, 30.0, simulated ? 22 : 21);
            EXPECT_TRUE(j.ok) << j.error;
            EXPECT_LT(j.ms, 3000.0) << c.loss << " loss, " << c.jitter << " ms" << (c.bursts ? ", bursts" : "");
            ASSERT_EQ(j.serverJoinMs.size(), 1u) << "the server did not record the join";
            EXPECT_GT(j.serverJoinMs[0], 0.0);
        }
}

// The link goes away for 3 s: the client notices, keeps trying, and rejoins as the same user
// once the link is back (the server may still hold its old connection: the token replaces it).
TEST(NetFaults, AClientRejoinsAfterAThreeSecondOutage) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    auto s = startLiveServer(liveServerOptions(e, key, false));
    ASSERT_TRUE(s);
    LossyRelay relay(s->port(), 0.0, 5, 9);
    net::ClientOptions co = liveClientOptions(relay.port(), key, "A");
    auto c = connectWhileServing(*s, co);
    ASSERT_TRUE(c) << c.message();
    net::Client& client = *c.value();
    client.setLayouts(layoutsOf(e));
    relay.setBlocked(true);
    const int64_t outageEnd = msFromNow(3000);
    bool noticed = false;
    while (net::monotonicNs() < outageEnd) {
        s->service(msFromNow(2));
        client.service(0);
        noticed = noticed || !client.connected();
    }
    EXPECT_TRUE(noticed) << "a 3 s outage is longer than the 2 s timeout";
    relay.setBlocked(false);
    const int64_t t0 = net::monotonicNs();
    ASSERT_TRUE(serviceUntil(
        *s, {&client}, [&] { return client.connected() && s->connected(0); }, 5000));
    std::printf("rejoined %.0f ms after the outage ended\n", double(net::monotonicNs() - t0) * 1e-6);
    EXPECT_EQ(client.reconnects(), 1u);
    EXPECT_EQ(client.welcome().userName, "A");
    EXPECT_FALSE(client.gaveUp());
}

// `serve --new-key F` (the README recipe's first step) can run again: an existing key is kept with
// a note; a file that is not a key is an error and is left as it is.
TEST(NetCli, NewKeyWritesOnceThenKeepsTheKeyAndNeverOverwritesOtherFiles) {
    const std::string path = ::testing::TempDir() + "/posesynth_newkey_" + std::to_string(::getpid()) + ".key";
    std::remove(path.c_str());
    app::ServeOptions o;
    o.newKey = path;
    std::ostringstream out, err;
    ASSERT_EQ(app::serve(o, out, err), 0) << err.str();
    auto first = net::loadKeyFile(path);
    ASSERT_TRUE(first) << first.message();
    std::ostringstream out2, err2;
    ASSERT_EQ(app::serve(o, out2, err2), 0) << err2.str();
    EXPECT_NE(out2.str().find("exists already: using it"), std::string::npos) << out2.str();
    auto second = net::loadKeyFile(path);
    ASSERT_TRUE(second);
    EXPECT_EQ(first.value(), second.value()) << "the existing key is kept";
    {
        std::FILE* f = std::fopen(path.c_str(), "w");
        std::fputs("notes, not a key\n", f);
        std::fclose(f);
    }
    std::ostringstream out3, err3;
    EXPECT_NE(app::serve(o, out3, err3), 0);
    EXPECT_NE(err3.str().find(path + ":1:"), std::string::npos) << err3.str();
    std::ifstream back(path);
    std::string line;
    std::getline(back, line);
    EXPECT_EQ(line, "notes, not a key") << "never overwritten";
    std::remove(path.c_str());
}
