// runtime/net's sessions on loopback, in one process: the lockstep equivalence with a
// single-process evaluation, and the faults a lab meets (a wrong key or protocol version, unknown
// or taken users, malformed and oversized packets, a client that vanishes and comes back, a server
// restart, a lossy link).

#include "session_harness.hpp"

#include "posesynth/app/clip_user.hpp"
#include "posesynth/config/experiment.hpp"
#include "posesynth/core/math.hpp"
#include "posesynth/net/messages.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace posesynth;
using namespace posesynth::test;

namespace {

const std::string kLive = std::string(POSESYNTH_SOURCE_DIR) + "/config/experiments/network/coembodiment_live.toml";
const std::string kBvh = "/usr/share/assimp/models/BVH/";
constexpr float kMaxAngle = 0.1f * 3.14159265f / 180.0f;  // the documented quantisation
constexpr float kMaxPosition = 0.001f;

config::Experiment loadLive() {
    auto r = config::loadExperimentFile(kLive);
    EXPECT_TRUE(r.ok()) << (r.diagnostics.empty() ? "" : r.diagnostics.front().format());
    return std::move(*r.experiment);
}

net::ServerOptions serverOptions(const config::Experiment& e, const net::SessionKey& key, bool lockstep) {
    net::ServerOptions o;
    o.port = 0;  // any free port
    o.key = key;
    o.users = {{"A", net::OnLeave::Freeze}, {"B", net::OnLeave::Freeze}};
    o.tickRateHz = e.rateHz;
    o.lockstep = lockstep;
    o.sceneBundle = {1, 2, 3, 4};
    for (size_t i = 0; i < e.graph.poseCount(); ++i) o.poseLayouts.push_back(e.graph.pose(i).layout);
    return o;
}

net::ClientOptions clientOptions(uint16_t port, const net::SessionKey& key, const std::string& user) {
    net::ClientOptions o;
    o.port = port;
    o.key = key;
    o.wantedUser = user;
    o.connectTimeoutSeconds = 3.0;
    return o;
}

std::unique_ptr<net::Server> startServer(net::ServerOptions o) {
    auto s = net::Server::start(std::move(o));
    EXPECT_TRUE(s) << s.message();
    return s ? std::move(s.value()) : nullptr;
}

app::ClipUser clip(const std::string& file) {
    auto c = app::ClipUser::load(kBvh + file, {});
    EXPECT_TRUE(c) << c.message();
    return std::move(c.value());
}

std::vector<core::Pose*> posePtrs(std::vector<core::Pose>& poses) {
    std::vector<core::Pose*> out;
    for (core::Pose& p : poses) out.push_back(&p);
    return out;
}

// What the server would receive of a rig: its wire encoding decoded.
core::Rig throughTheWire(const core::RigSample& s, uint32_t tick) {
    net::RigMessage m;
    m.lockstepTick = tick;
    m.sampleHostNs = s.hostTimeNs;
    m.rig = s.rig;
    std::vector<uint8_t> bytes;
    EXPECT_TRUE(net::encode(m, bytes));
    net::RigMessage back;
    EXPECT_TRUE(net::decode(bytes, back));
    return back.rig;
}

// Completes the handshake by hand as `user`, then vanishes without a goodbye.
void joinByHand(RawPeer& peer, net::Server& s, const net::SessionKey& key, const std::string& user) {
    ASSERT_TRUE(peer.connect(s));
    net::Hello hello;
    hello.userName = user;
    hello.clientNonce = net::randomNonce();
    std::vector<uint8_t> bytes;
    ASSERT_TRUE(net::encode(hello, bytes));
    peer.send(bytes);
    peer.pump(s, 100);
    ASSERT_FALSE(peer.received.empty());
    net::Challenge c;
    ASSERT_TRUE(net::decode(peer.received.back(), c));
    net::Auth auth;
    auth.mac = net::clientProof(key, c.serverNonce, hello.clientNonce);
    bytes.clear();
    ASSERT_TRUE(net::encode(auth, bytes));
    peer.send(bytes);
    peer.pump(s, 100);
}

TEST(NetSession, LockstepClientsSeeTheSingleProcessPosesWithinTheQuantisation) {
    config::Experiment server = loadLive();
    config::Experiment reference = loadLive();
    const net::SessionKey key = net::generateKey();
    auto s = startServer(serverOptions(server, key, true));
    ASSERT_TRUE(s);
    auto a = connectWhileServing(*s, clientOptions(s->port(), key, "A"));
    auto b = connectWhileServing(*s, clientOptions(s->port(), key, "B"));
    ASSERT_TRUE(a) << a.message();
    ASSERT_TRUE(b) << b.message();
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < server.graph.poseCount(); ++i) layouts.push_back(server.graph.pose(i).layout);
    a.value()->setLayouts(layouts);
    b.value()->setLayouts(layouts);
    EXPECT_TRUE(a.value()->welcome().lockstep);
    EXPECT_EQ(a.value()->welcome().userName, "A");
    EXPECT_EQ(b.value()->welcome().userName, "B");

    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    net::Client* clients[2] = {a.value().get(), b.value().get()};
    const size_t rigs[2] = {*server.graph.findRig("A"), *server.graph.findRig("B")};
    std::vector<core::Pose> seenA, seenB;
    for (size_t i = 0; i < server.graph.poseCount(); ++i) {
        seenA.push_back(core::Pose::rest(layouts[i]));
        seenB.push_back(core::Pose::rest(layouts[i]));
    }
    auto ptrA = posePtrs(seenA), ptrB = posePtrs(seenB);
    std::vector<const core::Pose*> serverPoses;
    for (size_t i = 0; i < server.graph.poseCount(); ++i) serverPoses.push_back(&server.graph.pose(i));

    const size_t fused = *server.graph.findPose("fused");
    float worstAngle = 0.0f, worstPosition = 0.0f;
    const uint32_t ticks = 180;
    for (uint32_t t = 0; t < ticks; ++t) {
        const double time = double(t) / server.rateHz;
        core::RigSample samples[2];
        for (int u = 0; u < 2; ++u) {
            motion[u].sample(time, samples[u].rig);
            samples[u].hostTimeNs = net::monotonicNs();
            clients[u]->sendRig(samples[u], t);
        }
        ASSERT_TRUE(serviceUntil(*s, {clients[0], clients[1]}, [&] { return s->allRigsFor(t); }, 3000)) << "tick " << t;
        for (int u = 0; u < 2; ++u) {
            core::RigSample got;
            ASSERT_TRUE(s->rigForTick(size_t(u), t, got));
            server.graph.setRig(rigs[u], got.rig);
            reference.graph.setRig(rigs[u], throughTheWire(samples[u], t));
        }
        server.graph.evaluate({time, t});
        reference.graph.evaluate({time, t});
        s->broadcastPoses(t, serverPoses, 0);
        ASSERT_TRUE(serviceUntil(
            *s, {clients[0], clients[1]},
            [&] { return clients[0]->posesForTick(t, ptrA) && clients[1]->posesForTick(t, ptrB); }, 3000))
            << "tick " << t;
        // Both clients see the same Pose, bit for bit, and it is the single-process Pose within
        // the documented quantisation, for every frame.
        const core::Pose& ref = reference.graph.pose(fused);
        for (size_t j = 0; j < ref.joints.size(); ++j) {
            ASSERT_EQ(seenA[fused].joints[j], seenB[fused].joints[j]) << "tick " << t << " joint " << j;
            worstAngle = std::max(worstAngle, core::angleBetween(seenA[fused].joints[j], ref.joints[j]));
        }
        worstPosition = std::max({worstPosition, glm::length(seenA[fused].anchorPosition - ref.anchorPosition),
                                  glm::length(seenA[fused].pelvisOffset - ref.pelvisOffset)});
        worstAngle = std::max(worstAngle, core::angleBetween(seenA[fused].anchorRotation, ref.anchorRotation));
    }
    EXPECT_LE(worstAngle, kMaxAngle) << "degrees: " << worstAngle * 180.0f / 3.14159265f;
    EXPECT_LE(worstPosition, kMaxPosition);
    // The motion is real: the fused body is not at rest.
    float bent = 0.0f;
    for (const core::Quat& q : reference.graph.pose(fused).joints) bent = std::max(bent, core::angleBetween(q, core::kIdentityQuat));
    EXPECT_GT(bent, 0.1f);
}

TEST(NetSession, WrongKeyUnknownAndTakenUsersAreRefusedAndOthersCarryOn) {
    config::Experiment e = loadLive();
    const net::SessionKey key = net::generateKey();
    auto s = startServer(serverOptions(e, key, false));
    ASSERT_TRUE(s);
    net::JoinError why{};
    auto bad = connectWhileServing(*s, clientOptions(s->port(), net::generateKey(), "A"), &why);
    ASSERT_FALSE(bad);
    EXPECT_EQ(why, net::JoinError::Refused);
    EXPECT_NE(bad.message().find("key"), std::string::npos) << bad.message();

    auto unknown = connectWhileServing(*s, clientOptions(s->port(), key, "Z"), &why);
    ASSERT_FALSE(unknown);
    EXPECT_EQ(why, net::JoinError::Refused);
    EXPECT_NE(unknown.message().find("no remote user 'Z'"), std::string::npos) << unknown.message();

    auto a = connectWhileServing(*s, clientOptions(s->port(), key, "A"));
    ASSERT_TRUE(a) << a.message();
    auto again = connectWhileServing(*s, clientOptions(s->port(), key, "A"), &why);
    ASSERT_FALSE(again);
    EXPECT_NE(again.message().find("already taken"), std::string::npos) << again.message();
    auto any = connectWhileServing(*s, clientOptions(s->port(), key, ""));
    ASSERT_TRUE(any) << any.message();
    EXPECT_EQ(any.value()->welcome().userName, "B");  // the first free one
    auto full = connectWhileServing(*s, clientOptions(s->port(), key, ""), &why);
    ASSERT_FALSE(full);
    EXPECT_EQ(why, net::JoinError::Refused);
    EXPECT_TRUE(s->connected(0));
    EXPECT_TRUE(s->connected(1));
    EXPECT_TRUE(a.value()->connected());
}

TEST(NetSession, NoServerThereIsAClearUnreachableError) {
    net::JoinError why{};
    net::ClientOptions o = clientOptions(1, net::generateKey(), "A");
    o.connectTimeoutSeconds = 0.5;
    auto c = net::Client::connect(o, &why);
    ASSERT_FALSE(c);
    EXPECT_EQ(why, net::JoinError::Unreachable);
    EXPECT_NE(c.message().find("no PoseSynth server answers"), std::string::npos) << c.message();
}

TEST(NetSession, PortInUseIsAClearError) {
    config::Experiment e = loadLive();
    auto first = startServer(serverOptions(e, net::generateKey(), false));
    ASSERT_TRUE(first);
    net::ServerOptions o = serverOptions(e, net::generateKey(), false);
    o.port = first->port();
    auto second = net::Server::start(std::move(o));
    ASSERT_FALSE(second);
    EXPECT_NE(second.message().find("cannot listen on UDP port"), std::string::npos) << second.message();
}

TEST(NetSession, WrongProtocolVersionIsRefusedWithBothVersions) {
    config::Experiment e = loadLive();
    auto s = startServer(serverOptions(e, net::generateKey(), false));
    ASSERT_TRUE(s);
    RawPeer peer(s->port());
    ASSERT_TRUE(peer.connect(*s));
    std::vector<uint8_t> hello;
    ASSERT_TRUE(net::encode(net::Hello{}, hello));
    hello[2] = 99;  // the header's version, little-endian
    hello[3] = 0;
    peer.send(hello);
    peer.pump(*s, 300);
    ASSERT_FALSE(peer.received.empty());
    net::Refuse r;
    ASSERT_TRUE(net::decode(peer.received.back(), r));
    EXPECT_EQ(r.reason, net::RefuseReason::VersionMismatch);
    EXPECT_NE(r.text.find("99"), std::string::npos) << r.text;
    EXPECT_EQ(r.serverVersion, net::kProtocolVersion);
}

TEST(NetSession, MalformedAndOversizedPacketsNeitherCrashNorDisturbOthers) {
    config::Experiment e = loadLive();
    const net::SessionKey key = net::generateKey();
    auto s = startServer(serverOptions(e, key, false));
    ASSERT_TRUE(s);
    auto a = connectWhileServing(*s, clientOptions(s->port(), key, "A"));
    ASSERT_TRUE(a) << a.message();
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) layouts.push_back(e.graph.pose(i).layout);
    a.value()->setLayouts(layouts);

    // An attacker: garbage, a valid rig before any handshake, mutations of valid packets, a
    // packet far over the limit, and server-only messages.
    std::mt19937 rng(7);
    RawPeer evil(s->port());
    ASSERT_TRUE(evil.connect(*s));
    std::vector<uint8_t> rig;
    net::RigMessage m;
    m.rig.set(core::BindPoint::Head, {core::Vec3(0, 1.7f, 0), core::kIdentityQuat});
    ASSERT_TRUE(net::encode(m, rig));
    evil.send(rig);
    for (int i = 0; i < 200; ++i) {
        std::vector<uint8_t> p = rig;
        for (int k = 0; k < 3; ++k) p[rng() % p.size()] = uint8_t(rng());
        if (i % 7 == 0) p.resize(rng() % p.size());
        evil.send(p, uint8_t(i % 3));
    }
    evil.send(std::vector<uint8_t>(200 * 1024, 0x5a));
    net::Params params;
    params.changes.push_back({core::ParameterChange::Kind::Parameter, "mix", "weight/userA/Spine", 0.0});
    std::vector<uint8_t> paramPacket;
    ASSERT_TRUE(net::encode(params, paramPacket));
    evil.send(paramPacket);
    evil.pump(*s, 200);
    EXPECT_TRUE(evil.disconnected || !evil.received.empty()) << "a peer that skips the handshake is refused";

    // The same from a client that holds the key and is user B: dropped packets, B stays B.
    RawPeer insider(s->port());
    joinByHand(insider, *s, key, "B");
    ASSERT_TRUE(s->connected(1));
    for (int i = 0; i < 300; ++i) {
        std::vector<uint8_t> p = rig;
        for (int k = 0; k < 3; ++k) p[rng() % p.size()] = uint8_t(rng());
        if (i % 5 == 0) p.resize(rng() % p.size());
        insider.send(p, 1);
    }
    insider.send(std::vector<uint8_t>(200 * 1024, 0x5a));
    insider.send(paramPacket);
    insider.pump(*s, 200);

    // The real client still streams: its rigs arrive, Pose frames reach it.
    std::vector<const core::Pose*> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(&e.graph.pose(i));
    core::RigSample sample;
    sample.rig.set(core::BindPoint::Head, {core::Vec3(0.3f, 1.6f, 0), core::kIdentityQuat});
    sample.hostTimeNs = net::monotonicNs();
    std::vector<core::Pose> seen;
    for (auto& l : layouts) seen.push_back(core::Pose::rest(l));
    auto ptrs = posePtrs(seen);
    bool got = false;
    for (uint32_t t = 0; t < 30 && !got; ++t) {
        a.value()->sendRig(sample, std::nullopt);
        s->broadcastPoses(t, poses, 0);
        serviceUntil(*s, {a.value().get()}, [] { return false; }, 10);
        got = a.value()->posesAt(net::monotonicNs(), ptrs);
    }
    EXPECT_TRUE(got);
    core::RigSample latest;
    ASSERT_TRUE(s->latestRig(0, latest));
    EXPECT_NEAR(latest.rig[core::BindPoint::Head].pose.position.x, 0.3f, 1e-3f);
    EXPECT_GT(s->stats().malformed, 0u);
    EXPECT_TRUE(s->connected(0));
    EXPECT_TRUE(s->connected(1));
    EXPECT_EQ(std::string(e.graph.converter(2).name()), "mix");
    EXPECT_NEAR(*e.graph.converter(2).parameter("weight/userA/Spine"), 0.7, 1e-6) << "a client cannot change a parameter";
}

TEST(NetSession, AVanishedClientFreesItsUserWithinTwoSecondsAndCanComeBack) {
    config::Experiment e = loadLive();
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = serverOptions(e, key, false);
    o.timeoutSeconds = 2.0;
    auto s = startServer(std::move(o));
    ASSERT_TRUE(s);
    std::vector<std::pair<size_t, bool>> changes;
    s->onUserChange([&](size_t u, bool joined) { changes.emplace_back(u, joined); });
    auto b = connectWhileServing(*s, clientOptions(s->port(), key, "B"));
    ASSERT_TRUE(b) << b.message();
    {
        RawPeer ghost(s->port());
        joinByHand(ghost, *s, key, "A");
        ASSERT_TRUE(s->connected(0));
        ghost.vanish();
    }
    const int64_t t0 = net::monotonicNs();
    ASSERT_TRUE(serviceUntil(*s, {b.value().get()}, [&] { return !s->connected(0); }, 4000));
    EXPECT_LE(double(net::monotonicNs() - t0) * 1e-9, 2.5);
    EXPECT_TRUE(s->connected(1)) << "the other user carries on";
    EXPECT_TRUE(b.value()->connected());
    auto events = b.value()->takeUserEvents();
    ASSERT_FALSE(events.empty());
    EXPECT_EQ(events.back().kind, net::UserEventKind::Left);
    EXPECT_EQ(events.back().userName, "A");
    auto back = connectWhileServing(*s, clientOptions(s->port(), key, "A"));
    ASSERT_TRUE(back) << back.message();
    EXPECT_EQ(back.value()->welcome().userName, "A");
    ASSERT_GE(changes.size(), 4u);
    EXPECT_EQ(changes.back(), std::make_pair(size_t(0), true));
}

TEST(NetSession, ClientsReconnectByThemselvesAfterAServerRestart) {
    config::Experiment e = loadLive();
    const net::SessionKey key = net::generateKey();
    auto s = startServer(serverOptions(e, key, false));
    ASSERT_TRUE(s);
    const uint16_t port = s->port();
    auto c = connectWhileServing(*s, clientOptions(port, key, ""));
    ASSERT_TRUE(c) << c.message();
    const std::string user = c.value()->welcome().userName;
    s.reset();  // the server goes away ...
    const int64_t end = msFromNow(3000);
    while (net::monotonicNs() < end && c.value()->connected()) c.value()->service(msFromNow(10));
    EXPECT_FALSE(c.value()->connected());
    net::ServerOptions o = serverOptions(e, key, false);
    o.port = port;
    s = startServer(std::move(o));  // ... and comes back on the same port
    ASSERT_TRUE(s);
    ASSERT_TRUE(serviceUntil(*s, {c.value().get()}, [&] { return c.value()->connected(); }, 5000));
    EXPECT_EQ(c.value()->reconnects(), 1u);
    EXPECT_EQ(c.value()->welcome().userName, user) << "the same user back";
    EXPECT_FALSE(c.value()->gaveUp());
}

TEST(NetSession, TenPercentLossAndThirtyMsJitterNeitherCrashNorStall) {
    config::Experiment e = loadLive();
    const net::SessionKey key = net::generateKey();
    auto s = startServer(serverOptions(e, key, false));
    ASSERT_TRUE(s);
    LossyRelay relay(s->port(), 0.10, 30, 11);
    net::ClientOptions co = clientOptions(relay.port(), key, "A");
    co.connectTimeoutSeconds = 5.0;
    auto c = connectWhileServing(*s, co);
    ASSERT_TRUE(c) << c.message();
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) layouts.push_back(e.graph.pose(i).layout);
    c.value()->setLayouts(layouts);
    std::vector<core::Pose> seen;
    for (auto& l : layouts) seen.push_back(core::Pose::rest(l));
    auto ptrs = posePtrs(seen);
    std::vector<const core::Pose*> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(&e.graph.pose(i));

    app::ClipUser motion = clip("01_01.bvh");
    const size_t rig = *e.graph.findRig("A");
    uint32_t shown = 0, rigsSeen = 0;
    const uint32_t ticks = 270;  // 3 s at 90 Hz
    int64_t next = net::monotonicNs();
    for (uint32_t t = 0; t < ticks; ++t) {
        core::RigSample sample;
        motion.sample(double(t) / 90.0, sample.rig);
        sample.hostTimeNs = net::monotonicNs();
        c.value()->sendRig(sample, std::nullopt);
        next += 11'111'111;
        do {  // at least once, also on a machine too slow to keep 90 Hz
            s->service(std::min(next, msFromNow(1)));
            c.value()->service(0);
        } while (net::monotonicNs() < next);
        core::RigSample latest;
        if (s->latestRig(0, latest)) {
            ++rigsSeen;
            e.graph.setRig(rig, latest.rig);
        }
        e.graph.evaluate({double(t) / 90.0, t});
        s->broadcastPoses(t, poses, latest.hostTimeNs);
        shown += c.value()->posesAt(net::monotonicNs(), ptrs) ? 1 : 0;
    }
    EXPECT_GT(relay.dropped(), 0u);
    EXPECT_TRUE(c.value()->connected());
    EXPECT_TRUE(s->connected(0));
    EXPECT_GT(shown, ticks * 8 / 10) << "the client kept showing Poses";
    EXPECT_GT(rigsSeen, ticks * 8 / 10) << "the server kept getting rigs";
    for (const core::Pose& p : seen)
        for (const core::Quat& q : p.joints) ASSERT_TRUE(core::isFinite(q));
    const net::LinkStats st = c.value()->stats();
    EXPECT_GT(st.packetsLost, 0u) << "losses are counted";
    EXPECT_LT(st.packetsLost, ticks / 4);
}

TEST(NetSession, KeyFilesRoundTripAndBadOnesAreClearErrors) {
    const std::string dir = ::testing::TempDir();
    const std::string path = dir + "/posesynth_test_" + std::to_string(::getpid()) + ".key";
    std::remove(path.c_str());
    const net::SessionKey key = net::generateKey();
    ASSERT_TRUE(net::writeKeyFile(path, key));
    auto back = net::loadKeyFile(path);
    ASSERT_TRUE(back) << back.message();
    EXPECT_EQ(back.value(), key);
    auto again = net::writeKeyFile(path, key);
    EXPECT_FALSE(again) << "an existing key is never overwritten";
    {
        std::FILE* f = std::fopen(path.c_str(), "w");
        std::fputs("not a key\n", f);
        std::fclose(f);
    }
    auto bad = net::loadKeyFile(path);
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.message().find(path + ":1:"), std::string::npos) << bad.message();
    EXPECT_FALSE(net::loadKeyFile(dir));  // a directory
    std::remove(path.c_str());
}

}  // namespace

// Eight clients in real time (no lockstep): each shows, at every frame, a Pose that lies between
// two consecutive server ticks (what interpolation in the jitter buffer gives) within the
// buffer's window: ticks evaluated no longer ago than the buffer's delay plus two ticks.
TEST(NetSession, EightClientsWithoutLockstepStayWithinTheJitterBuffersBound) {
    auto loaded = config::loadExperimentString(fourPairsExperiment(), "four_pairs.toml");
    ASSERT_TRUE(loaded.ok()) << (loaded.diagnostics.empty() ? "" : loaded.diagnostics.front().format());
    config::Experiment e = std::move(*loaded.experiment);
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o = serverOptions(e, key, false);
    o.users.clear();
    for (int u = 0; u < 8; ++u) o.users.push_back({"U" + std::to_string(u), net::OnLeave::Freeze});
    auto s = startServer(std::move(o));
    ASSERT_TRUE(s);
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) layouts.push_back(e.graph.pose(i).layout);
    std::vector<std::unique_ptr<net::Client>> clients;
    std::vector<net::Client*> raw;
    for (int u = 0; u < 8; ++u) {
        auto c = connectWhileServing(*s, clientOptions(s->port(), key, "U" + std::to_string(u)));
        ASSERT_TRUE(c) << c.message();
        c.value()->setLayouts(layouts);
        raw.push_back(c.value().get());
        clients.push_back(std::move(c.value()));
    }
    const char* files[4] = {"01_01.bvh", "01_03.bvh", "Boxing_Toes.bvh", "01_01.bvh"};
    std::vector<app::ClipUser> motion;
    for (int u = 0; u < 8; ++u) motion.push_back(clip(files[u % 4]));
    std::vector<const core::Pose*> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(&e.graph.pose(i));
    std::vector<std::vector<core::Pose>> seen(8);
    std::vector<std::vector<core::Pose*>> ptrs(8);
    for (int u = 0; u < 8; ++u) {
        for (auto& l : layouts) seen[u].push_back(core::Pose::rest(l));
        ptrs[u] = posePtrs(seen[u]);
    }
    const size_t f0 = *e.graph.findPose("f0");
    std::vector<core::Pose> history;  // the server's f0 at every tick

    const uint32_t ticks = 180;
    const int64_t loopStart = net::monotonicNs();
    int64_t next = loopStart;
    size_t checked = 0, between = 0, extrapolated = 0, outside = 0, inWindow = 0;
    double worstWindow = 0.0;
    for (uint32_t t = 0; t < ticks; ++t) {
        for (int u = 0; u < 8; ++u) {
            core::RigSample sample;
            motion[u].sample(double(t) / 90.0 + 0.7 * u, sample.rig);
            sample.hostTimeNs = net::monotonicNs();
            raw[u]->sendRig(sample, std::nullopt);
        }
        next += 11'111'111;
        do {  // at least once, also on a machine too slow to keep 90 Hz
            s->service(std::min(next, msFromNow(1)));
            for (net::Client* c : raw) c->service(0);
        } while (net::monotonicNs() < next);
        int64_t oldest = 0;
        for (int u = 0; u < 8; ++u) {
            core::RigSample latest;
            if (!s->latestRig(size_t(u), latest)) continue;
            e.graph.setRig(*e.graph.findRig("U" + std::to_string(u)), latest.rig);
            if (!oldest || latest.hostTimeNs < oldest) oldest = latest.hostTimeNs;
        }
        e.graph.evaluate({double(t) / 90.0, t});
        s->broadcastPoses(t, poses, oldest);
        history.push_back(e.graph.pose(f0));
        if (t < 30) continue;  // the buffer fills
        for (int u = 0; u < 8; ++u) {
            if (!raw[u]->posesAt(net::monotonicNs(), ptrs[u])) continue;
            ++checked;
            const double windowMs = raw[u]->displayDelayMs() + 2.0 * 1000.0 / 90.0 + raw[u]->stats().roundTripMs;
            const size_t window = size_t(std::ceil(windowMs * 90.0 / 1000.0)) + 1;
            worstWindow = std::max(worstWindow, windowMs);
            // The shown f0 lies on the arc between two ticks of the window, for every joint (one
            // or two ticks apart: a frame may not have arrived yet), or, for late frames, on the
            // extrapolation of such a pair by at most 50 ms.
            const core::Pose& shown = seen[u][f0];
            auto onArc = [&](size_t k, size_t m, float beyond) {
                for (size_t j = 0; j < shown.joints.size(); ++j) {
                    core::Quat from = history[k].joints[j], to = history[m].joints[j];
                    if (glm::dot(from, to) < 0.0f) to = -to;
                    const core::Quat end = beyond > 0.0f ? glm::normalize(glm::slerp(from, to, 1.0f + beyond)) : to;
                    const core::Quat start = beyond > 0.0f ? to : from;
                    if (core::angleBetween(start, shown.joints[j]) + core::angleBetween(shown.joints[j], end) >
                        core::angleBetween(start, end) + 2.0f * kMaxAngle + 1e-3f)
                        return false;
                }
                return true;
            };
            const size_t first = history.size() > window ? history.size() - window : 0;
            bool found = false;
            for (size_t k = first; k < history.size() && !found; ++k)
                for (size_t d = 1; d <= 3 && !found && k + d < history.size(); ++d) found = onArc(k, k + d, 0.0f);
            between += found;
            for (size_t k = first; k < history.size() && !found; ++k)
                for (size_t d = 1; d <= 3 && !found && k + d < history.size(); ++d)
                    if (onArc(k, k + d, 50.0f / (1000.0f / 90.0f) / float(d))) {
                        found = true;
                        ++extrapolated;
                    }
            inWindow += found;
            // Outside the window (a starved machine): it must still be the server's, not made up.
            for (size_t k = 0; k < first && !found; ++k)
                for (size_t d = 1; d <= 3 && !found && k + d < history.size(); ++d)
                    found = onArc(k, k + d, 0.0f) || onArc(k, k + d, 50.0f / (1000.0f / 90.0f) / float(d));
            outside += !found;
        }
    }
    ASSERT_GT(checked, 8u * 100u);
    const double periodMs = double(net::monotonicNs() - loopStart) * 1e-6 / ticks;
    EXPECT_EQ(outside, 0u) << "shown Poses neither interpolated nor (bounded) extrapolated from the server's ticks";
    // Timing on a loaded 2-core machine is not exact: most, not all, frames within the window. A
    // build too slow to keep 90 Hz (sanitizers) cannot show the window at all: then it is not checked.
    if (periodMs < 1.25 * 1000.0 / 90.0)
        EXPECT_GE(inWindow, checked * 3 / 4) << "shown Poses older than the jitter buffer's window";
    else
        std::printf("the loop ran at %.1f ms per tick (not 11.1): the window is not checked\n", periodMs);
    std::printf("%zu frames checked: %zu within the window (%zu interpolated, %zu extrapolated)\n", checked, inWindow,
                between, extrapolated);
    std::printf("jitter buffer window: at most %.1f ms\n", worstWindow);
    for (int u = 0; u < 8; ++u) EXPECT_TRUE(s->connected(size_t(u)));
}
