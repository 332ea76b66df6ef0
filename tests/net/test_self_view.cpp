// The client's self view (docs/network.md, "Self view"), in one process on loopback:
// - self_view = "local": the client's own share of the bodies comes from its own rig of the same
//   frame (the graph evaluated on the client equals a single-process evaluation fed the same
//   rigs), the partner's from the rig the server relays (never the client's own);
// - self_view = "server": the client shows exactly the server's Poses (its own rig changes nothing);
// - lockstep: a frame waits at most its deadline for its tick, then shows the last Poses and
//   counts the miss;
// - the summary's network figures;
// - the adaptive jitter buffer deepens behind a jittery link (the lossy relay).
#include "session_fixtures.hpp"

#include "../unit/net/net_samples.hpp"

#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/net_client_view.hpp"
#include "posesynth/app/scene_bundle.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

using namespace posesynth;
using namespace posesynth::test;

namespace {

const std::string kBvh = "/usr/share/assimp/models/BVH/";

std::string liveText() {
    std::ifstream in(kLiveExperiment, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

app::SelfViewSection sectionOf(const config::Experiment& e, config::SessionSpec::SelfView view) {
    app::SelfViewSection s;
    s.selfView = view;
    s.experimentFile = kLiveExperiment;
    s.experimentText = liveText();
    for (size_t r = 0; r < e.graph.rigCount(); ++r) s.rigs.push_back(e.graph.rigName(r));
    return s;
}

// The client's scene, as `join` reads it from the bundle.
std::unique_ptr<config::Experiment> clientScene(const config::Experiment& e, const std::string& user) {
    auto bundle = app::makeSceneBundle(e, std::string());
    EXPECT_TRUE(bundle) << bundle.message();
    const std::string dir = (std::filesystem::temp_directory_path() / ("posesynth-selfview-" + user)).string();
    auto scene = app::readSceneBundle(bundle.value(), user, dir);
    EXPECT_TRUE(scene) << scene.message();
    return scene ? std::move(scene.value()) : nullptr;
}

app::ClipUser clip(const std::string& file) {
    auto c = app::ClipUser::load(kBvh + file, {});
    EXPECT_TRUE(c) << c.message();
    return std::move(c.value());
}

net::RigMessage relayed(const core::Rig& rig, int64_t sampleNs) {
    net::RigMessage m;
    m.sampleHostNs = sampleNs;
    m.rig = rig;
    return m;
}

bool samePoses(const core::Graph& a, const core::Graph& b, std::string& where) {
    for (size_t i = 0; i < a.poseCount(); ++i) {
        const core::Pose& pa = a.pose(i);
        const core::Pose& pb = b.pose(*b.findPose(a.poseName(i)));
        if (pa.anchorPosition != pb.anchorPosition || pa.anchorRotation != pb.anchorRotation ||
            pa.pelvisOffset != pb.pelvisOffset || pa.joints != pb.joints) {
            where = a.poseName(i);
            return false;
        }
    }
    return true;
}

double maxJointDifference(const core::Pose& a, const core::Pose& b) {
    double worst = 0.0;
    for (size_t j = 0; j < a.joints.size(); ++j)
        worst = std::max(worst,
                         double(glm::length(glm::vec4(a.joints[j].x - b.joints[j].x, a.joints[j].y - b.joints[j].y,
                                                      a.joints[j].z - b.joints[j].z, a.joints[j].w - b.joints[j].w))));
    return worst;
}

}  // namespace

// Own rig of frame f -> the shown Poses of frame f, exactly as a single-process run evaluates it;
// the partner's share from the relayed rig; a relayed copy of the client's own rig is ignored.
TEST(SelfView, LocalViewShowsTheOwnRigOnTheFrameItWasSampled) {
    config::Experiment reference = loadLiveExperiment();
    auto scene = clientScene(reference, "A");
    ASSERT_TRUE(scene);
    auto view = app::LocalView::create(sectionOf(reference, config::SessionSpec::SelfView::Local), *scene, "A");
    ASSERT_TRUE(view) << view.message();
    const size_t rigA = *reference.graph.findRig("A"), rigB = *reference.graph.findRig("B");
    ASSERT_EQ(view.value()->ownRig(), rigA);

    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    core::Rig a, b, stale;
    motion[0].sample(0.0, stale);
    net::RigRelay relay;
    relay.rigs.resize(2);
    for (uint64_t f = 0; f < 90; ++f) {
        const double t = double(f) / 90.0;
        motion[0].sample(t, a);
        motion[1].sample(t, b);
        // Single process: both rigs of frame f, then the graph.
        reference.graph.setRig(rigA, a);
        reference.graph.setRig(rigB, b);
        reference.graph.evaluate({t, f});
        // The client: its own rig of frame f, B's as relayed; the relay's A is an old one.
        core::RigSample own;
        own.rig = a;
        view.value()->setOwnRig(own);
        relay.tick = uint32_t(f);
        relay.rigs[0] = {uint8_t(rigA < rigB ? rigA : rigB), 0, relayed(rigA < rigB ? stale : b, 1)};
        relay.rigs[1] = {uint8_t(rigA < rigB ? rigB : rigA), 0, relayed(rigA < rigB ? b : stale, 1)};
        view.value()->evaluate(scene->graph, {t, f}, &relay);
        std::string where;
        ASSERT_TRUE(samePoses(scene->graph, reference.graph, where)) << "frame " << f << ": Pose " << where;
    }
    // The own body moved with the own rig (not the stale relayed one).
    config::Experiment stalePoses = loadLiveExperiment();
    stalePoses.graph.setRig(rigA, stale);
    stalePoses.graph.setRig(rigB, b);
    stalePoses.graph.evaluate({0.0, 0});
    const size_t userA = *scene->graph.findPose("userA");
    EXPECT_GT(maxJointDifference(scene->graph.pose(userA), stalePoses.graph.pose(*stalePoses.graph.findPose("userA"))),
              1e-3);
}

TEST(SelfView, ALocalViewThatCannotBeBuiltSaysWhy) {
    config::Experiment e = loadLiveExperiment();
    auto scene = clientScene(e, "A");
    ASSERT_TRUE(scene);
    auto section = sectionOf(e, config::SessionSpec::SelfView::Local);
    section.rigs = {"B", "A"};
    auto view = app::LocalView::create(section, *scene, "A");
    ASSERT_FALSE(view);
    EXPECT_NE(view.message().find("rig 0 is 'A' here, 'B' on the server"), std::string::npos) << view.message();
    section.experimentText = "version = 1\n[[converters]]\ntype = \"nope\"\n";
    EXPECT_FALSE(app::LocalView::create(section, *scene, "A"));
}

TEST(SelfView, TheSectionRidesAtTheEndOfTheBundle) {
    config::Experiment e = loadLiveExperiment();
    auto bundle = app::makeSceneBundle(e, std::string());
    ASSERT_TRUE(bundle);
    std::vector<uint8_t> bytes = bundle.value();
    app::appendSelfViewSection(bytes, sectionOf(e, config::SessionSpec::SelfView::Server));
    std::optional<app::SelfViewSection> section;
    const auto scene = app::splitSelfViewSection(bytes, section);
    ASSERT_TRUE(section);
    EXPECT_EQ(section->selfView, config::SessionSpec::SelfView::Server);
    EXPECT_EQ(section->experimentText, liveText());
    EXPECT_EQ(section->rigs, (std::vector<std::string>{"A", "B"}));
    EXPECT_TRUE(std::equal(scene.begin(), scene.end(), bundle.value().begin(), bundle.value().end()));
    // A bundle without one is left whole.
    const auto plain = app::splitSelfViewSection(bundle.value(), section);
    EXPECT_FALSE(section);
    EXPECT_EQ(plain.size(), bundle.value().size());
}

namespace {

// A server and clients A and B on loopback, with each client's scene.
struct Session {
    config::Experiment experiment = loadLiveExperiment();
    net::SessionKey key = net::generateKey();
    std::unique_ptr<net::Server> server;
    std::unique_ptr<net::Client> a, b;
    std::unique_ptr<config::Experiment> sceneA;
    std::vector<const core::Pose*> serverPoses;
    std::vector<core::RigSample> rigs;  // per graph rig: what the server "used"
    std::vector<net::RelayRig> relay;

    explicit Session(bool lockstep) {
        server = startLiveServer(liveServerOptions(experiment, key, lockstep));
        if (!server) return;
        auto ca = connectWhileServing(*server, liveClientOptions(server->port(), key, "A"));
        auto cb = connectWhileServing(*server, liveClientOptions(server->port(), key, "B"));
        EXPECT_TRUE(ca) << ca.message();
        EXPECT_TRUE(cb) << cb.message();
        if (!ca || !cb) return;
        a = std::move(ca.value());
        b = std::move(cb.value());
        a->setLayouts(layoutsOf(experiment));
        b->setLayouts(layoutsOf(experiment));
        sceneA = clientScene(experiment, "A");
        for (size_t i = 0; i < experiment.graph.poseCount(); ++i) serverPoses.push_back(&experiment.graph.pose(i));
        rigs.resize(experiment.graph.rigCount());
        for (size_t r = 0; r < rigs.size(); ++r) {
            net::RelayRig rr;
            rr.rigIndex = uint8_t(r);
            rr.remoteUser = experiment.graph.rigName(r) == "A" ? 0 : 1;
            rr.sample = &rigs[r];
            relay.push_back(rr);
        }
    }
    bool ok() const { return a && b && sceneA; }
    // The server's tick `t`: evaluate with the given rigs, send the Poses and the relay.
    void tick(uint32_t t, const core::Rig& rigA, const core::Rig& rigB, bool withRigs) {
        const size_t ra = *experiment.graph.findRig("A"), rb = *experiment.graph.findRig("B");
        const int64_t now = net::monotonicNs();
        rigs[ra].rig = rigA;
        rigs[rb].rig = rigB;
        rigs[ra].hostTimeNs = now - 3'000'000;
        rigs[rb].hostTimeNs = now - 5'000'000;
        experiment.graph.setRig(ra, rigA);
        experiment.graph.setRig(rb, rigB);
        experiment.graph.evaluate({double(t) / 90.0, t});
        server->broadcastPoses(t, serverPoses, now - 5'000'000);
        server->broadcastRigs(t, relay, withRigs);
    }
};

}  // namespace

// The relay reaches every client with each rig's age; with rigs, the partner's but never the
// receiver's own; a local view then shows the own body from the own rig of the frame.
TEST(SelfView, TheServerRelaysThePartnersRigButNotTheReceiversOwn) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    core::Rig ra, rb;
    for (uint32_t t = 0; t < 30; ++t) {
        motion[0].sample(double(t) / 90.0, ra);
        motion[1].sample(double(t) / 90.0, rb);
        s.tick(t, ra, rb, true);
        serviceUntil(
            *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 12);
    }
    const net::RigRelay* atA = s.a->relayAt(net::monotonicNs() + 1'000'000'000);
    ASSERT_NE(atA, nullptr);
    const size_t rigA = *s.experiment.graph.findRig("A"), rigB = *s.experiment.graph.findRig("B");
    ASSERT_EQ(atA->rigs.size(), 2u);
    for (const net::RelayedRig& r : atA->rigs) {
        EXPECT_NEAR(double(r.ageNs), r.rigIndex == rigA ? 3e6 : 5e6, 2e6);
        if (r.rigIndex == rigA) {
            EXPECT_FALSE(r.rig) << "client A was sent its own rig";
        }
        if (r.rigIndex == rigB) {
            ASSERT_TRUE(r.rig);
            EXPECT_NEAR(r.rig->rig[core::BindPoint::Head].pose.position.y, rb[core::BindPoint::Head].pose.position.y,
                        1e-3);
        }
    }
    const net::RigRelay* atB = s.b->relayForTick(atA->tick);
    ASSERT_NE(atB, nullptr);
    for (const net::RelayedRig& r : atB->rigs) EXPECT_EQ(bool(r.rig), r.rigIndex == rigA);

    // Client A's pump with a local view: the own body follows the own rig of this frame.
    auto view = app::LocalView::create(sectionOf(s.experiment, config::SessionSpec::SelfView::Local), *s.sceneA, "A");
    ASSERT_TRUE(view) << view.message();
    std::ostringstream out, err;
    app::NetClientPump pump(*s.a, *s.sceneA, {}, out, err);
    pump.setLocalView(std::move(view.value()), {"A", "B"}, "A");
    core::RigSample own;
    motion[0].sample(2.0, own.rig);  // far from what the server had
    const int64_t display = net::monotonicNs() + 8'000'000;
    own.hostTimeNs = display - 8'000'000;
    pump.ownRig(own);
    pump.fillPoses(s.sceneA->graph, {0.5, 100, display});
    const size_t userA = *s.sceneA->graph.findPose("userA");
    EXPECT_GT(
        maxJointDifference(s.sceneA->graph.pose(userA), s.experiment.graph.pose(*s.experiment.graph.findPose("userA"))),
        1e-3)
        << "the own body shows the server's (older) rig, not this frame's";
    nlohmann::json network;
    std::ostringstream printed;
    pump.summarize(printed, network);
    EXPECT_EQ(network["self_view"], "local");
    ASSERT_TRUE(network["own_motion_to_display_ms"].is_object()) << network.dump();
    EXPECT_NEAR(network["own_motion_to_display_ms"]["median"].get<double>(), 8.0, 0.2);
    ASSERT_TRUE(network["partner_pose_age_ms"].contains("B")) << network.dump();
    EXPECT_FALSE(network["partner_pose_age_ms"].contains("A"));
    EXPECT_GT(network["partner_pose_age_ms"]["B"]["median"].get<double>(), 0.0);
    const auto& buffer = network["jitter_buffer_ms"];
    ASSERT_TRUE(buffer.is_object()) << network.dump();
    EXPECT_GE(buffer["median"].get<double>(), buffer["min_ms"].get<double>() - 0.1);
    EXPECT_LE(buffer["median"].get<double>(), buffer["max_ms"].get<double>() + 0.1);
    EXPECT_TRUE(network["join_ms"].is_number());
}

// self_view = "server": exactly the Poses the client's jitter buffer holds from the server; the
// client's own rig changes nothing. Every user's share (the client's own too) has its age.
TEST(SelfView, ServerViewShowsExactlyTheServersPoses) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    core::Rig ra, rb;
    for (uint32_t t = 0; t < 30; ++t) {
        motion[0].sample(double(t) / 90.0, ra);
        motion[1].sample(double(t) / 90.0, rb);
        s.tick(t, ra, rb, false);
        serviceUntil(
            *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 12);
    }
    std::ostringstream out, err;
    app::NetClientPump pump(*s.a, *s.sceneA, {}, out, err);
    pump.setRigNames({"A", "B"}, "A");
    core::RigSample own;
    motion[0].sample(2.0, own.rig);
    own.hostTimeNs = net::monotonicNs();
    pump.ownRig(own);
    const int64_t display = net::monotonicNs() + 5'000'000;
    pump.fillPoses(s.sceneA->graph, {0.5, 100, display});
    std::vector<core::Pose> expected;
    for (size_t i = 0; i < s.sceneA->graph.poseCount(); ++i)
        expected.push_back(core::Pose::rest(s.sceneA->graph.pose(i).layout));
    std::vector<core::Pose*> ptrs;
    for (core::Pose& p : expected) ptrs.push_back(&p);
    ASSERT_TRUE(s.a->posesAt(display, ptrs));
    for (size_t i = 0; i < expected.size(); ++i) {
        EXPECT_EQ(s.sceneA->graph.pose(i).joints, expected[i].joints) << s.sceneA->graph.poseName(i);
        EXPECT_EQ(s.sceneA->graph.pose(i).anchorPosition, expected[i].anchorPosition);
    }
    nlohmann::json network;
    std::ostringstream printed;
    pump.summarize(printed, network);
    EXPECT_EQ(network["self_view"], "server");
    ASSERT_TRUE(network["own_motion_to_display_ms"].is_object()) << network.dump();
    ASSERT_TRUE(network["partner_pose_age_ms"]["B"].is_object()) << network.dump();
    // The server's tick uses rigs 3 ms (A) and 5 ms (B) old; then the jitter buffer's delay.
    EXPECT_GT(network["partner_pose_age_ms"]["B"]["median"].get<double>(),
              network["own_motion_to_display_ms"]["median"].get<double>());
}

// Lockstep: the frame waits for its tick until the deadline, then shows the last Poses (untouched)
// and counts the miss; the tick arriving later is shown by the frame that asks for it.
TEST(SelfView, LockstepWaitIsBoundedAndAMissShowsTheLastPoses) {
    Session s(true);
    ASSERT_TRUE(s.ok());
    std::vector<core::Pose> poses;
    for (size_t i = 0; i < s.experiment.graph.poseCount(); ++i)
        poses.push_back(core::Pose::rest(s.experiment.graph.pose(i).layout));
    poses[0].anchorPosition = {1.0f, 2.0f, 3.0f};
    std::vector<core::Pose*> ptrs;
    for (core::Pose& p : poses) ptrs.push_back(&p);
    const uint32_t tick = s.a->lockstepTick(0);
    EXPECT_FALSE(s.a->waitPosesForTick(tick, net::monotonicNs() + 11'000'000, ptrs));
    EXPECT_EQ(s.a->lockstepMisses(), 1u);
    EXPECT_EQ(s.a->lockstepTick(1), tick) << "a miss holds the tick: the next frame waits for it again";
    EXPECT_EQ(poses[0].anchorPosition, core::Vec3(1.0f, 2.0f, 3.0f));
    core::Rig rest;
    s.tick(tick, rest, rest, false);
    // Now it comes (the deadline is far: the call returns as soon as the frame is there).
    serviceUntil(
        *s.server, {s.b.get()}, [] { return false; }, 5);
    EXPECT_TRUE(s.a->waitPosesForTick(tick, net::monotonicNs() + 5'000'000'000, ptrs));
    EXPECT_EQ(s.a->lockstepMisses(), 1u);
    EXPECT_NE(poses[0].anchorPosition, core::Vec3(1.0f, 2.0f, 3.0f));

    // Through the pump, in real time: a frame whose tick did not come keeps the graph's Poses.
    std::ostringstream out, err;
    app::ClientViewOptions options;
    options.lockstep = true;
    app::NetClientPump pump(*s.a, *s.sceneA, options, out, err);
    s.sceneA->graph.setPose(0, poses[0]);
    const core::Pose before = s.sceneA->graph.pose(0);
    pump.fillPoses(s.sceneA->graph, {0.5, 2, 0});  // frame 2 (the held tick + 1): never evaluated
    EXPECT_EQ(s.sceneA->graph.pose(0).anchorPosition, before.anchorPosition);
    EXPECT_EQ(pump.lockstepMisses(), 2u);
    std::string reason;
    EXPECT_FALSE(pump.wantsExit(reason)) << reason;
    nlohmann::json network;
    std::ostringstream printed;
    pump.summarize(printed, network);
    EXPECT_EQ(network["own_motion_to_display_ms"], "not measured (lockstep)");
    EXPECT_EQ(network["partner_pose_age_ms"], "not measured (lockstep)");
    EXPECT_EQ(network["jitter_buffer_ms"], "not measured (lockstep)");
    EXPECT_EQ(network["lockstep_missed_frames"], 2u);
}

// Through the lossy relay (0-30 ms of random delay each way), the client's jitter buffer deepens
// well beyond a direct client's, which stays near one tick.
TEST(SelfView, TheJitterBufferDeepensBehindAJitteryLink) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    auto server = startLiveServer(liveServerOptions(e, key, false));
    ASSERT_TRUE(server);
    LossyRelay relay(server->port(), 0.0, 30, 7);
    auto direct = connectWhileServing(*server, liveClientOptions(server->port(), key, "A"));
    auto jittery = connectWhileServing(*server, liveClientOptions(relay.port(), key, "B"));
    ASSERT_TRUE(direct) << direct.message();
    ASSERT_TRUE(jittery) << jittery.message();
    direct.value()->setLayouts(layoutsOf(e));
    jittery.value()->setLayouts(layoutsOf(e));
    std::vector<const core::Pose*> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(&e.graph.pose(i));
    for (uint32_t t = 0; t < 200; ++t) {
        server->broadcastPoses(t, poses, net::monotonicNs());
        serviceUntil(
            *server, {direct.value().get(), jittery.value().get()}, [] { return false; }, 11);
    }
    const double clean = direct.value()->jitter().depthMs(), deep = jittery.value()->jitter().depthMs();
    std::printf("jitter buffer: direct %.1f ms, behind 0-30 ms of jitter %.1f ms\n", clean, deep);
    EXPECT_GE(clean, 1000.0 / 90.0 - 1e-9);
    EXPECT_GT(deep, clean + 10.0);
    EXPECT_NEAR(jittery.value()->displayDelayMs(), deep, 1e-6);
}

namespace {

// A rig sampled now whose head height says which one it is.
core::RigSample markedRig(float headY) {
    core::RigSample s;
    s.rig.set(core::BindPoint::Head, core::Transform{{0.0f, headY, 0.0f}, core::Quat(1, 0, 0, 0)});
    s.hostTimeNs = net::monotonicNs();
    return s;
}

float headOf(const net::RigMessage* m) {
    return m ? m->rig[core::BindPoint::Head].pose.position.y : -1.0f;
}

void forwardLiveRigs(Session& s) {
    std::vector<int> rigOfUser = {int(*s.experiment.graph.findRig("A")), int(*s.experiment.graph.findRig("B"))};
    s.server->setRigForwarding(rigOfUser);
}

// The server's tick as `serve` runs it: every user's newest rig, the Poses, the relay with rigs.
void serverTick(Session& s, uint32_t t) {
    for (size_t r = 0; r < s.rigs.size(); ++r) {
        const size_t user = s.experiment.graph.rigName(r) == "A" ? 0 : 1;
        if (s.server->latestRig(user, s.rigs[r])) s.experiment.graph.setRig(r, s.rigs[r].rig);
    }
    s.experiment.graph.evaluate({double(t) / 90.0, t});
    s.server->broadcastPoses(t, s.serverPoses, net::monotonicNs());
    s.server->broadcastRigs(t, s.relay, true);
}

}  // namespace

// Forward on arrival: a partner's rig reaches the other client without any server tick, the newest
// is picked, the sender never gets its own back; a tick then carries only the forwarded rig's age
// (a rig that was not forwarded since the last tick travels in the tick again).
TEST(SelfView, TheServerForwardsAPartnersRigAsItArrives) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    forwardLiveRigs(s);
    const uint8_t rigA = uint8_t(*s.experiment.graph.findRig("A"));
    for (int i = 0; i < 5; ++i) {
        s.a->sendRig(markedRig(1.0f + 0.125f * float(i)), std::nullopt);
        serviceUntil(
            *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 12);
    }
    serviceUntil(
        *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 30);
    EXPECT_EQ(s.b->relayForTick(0), nullptr) << "no tick was sent";
    ASSERT_NE(s.b->relayedRig(rigA, net::monotonicNs()), nullptr) << "A's rig was not forwarded to B";
    EXPECT_FLOAT_EQ(headOf(s.b->relayedRig(rigA, net::monotonicNs())), 1.5f) << "not the newest rig";
    EXPECT_EQ(s.a->relayedRig(rigA, net::monotonicNs()), nullptr) << "A was sent its own rig";
    ASSERT_NE(s.b->rigBuffer(rigA), nullptr);
    EXPECT_TRUE(s.b->rigBuffer(rigA)->measured());

    serverTick(s, 1);
    serviceUntil(
        *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 12);
    const net::RigRelay* tick1 = s.b->relayForTick(1);
    ASSERT_NE(tick1, nullptr);
    EXPECT_FALSE(tick1->forwarded);
    bool sawA = false;
    for (const net::RelayedRig& r : tick1->rigs)
        if (r.rigIndex == rigA) {
            sawA = true;
            EXPECT_FALSE(r.rig) << "the tick carried a rig that was forwarded already";
            EXPECT_GT(r.ageNs, 0);
        }
    EXPECT_TRUE(sawA);
    serverTick(s, 2);  // nothing new from A since tick 1: its (same) rig goes in the tick
    serviceUntil(
        *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 12);
    const net::RigRelay* tick2 = s.b->relayForTick(2);
    ASSERT_NE(tick2, nullptr);
    for (const net::RelayedRig& r : tick2->rigs)
        if (r.rigIndex == rigA) {
            ASSERT_TRUE(r.rig);
            EXPECT_FLOAT_EQ(r.rig->rig[core::BindPoint::Head].pose.position.y, 1.5f);
        }
}

// The pump picks the partner's rig at the latest point: one that arrived after the frame's
// pump() (held by the client's keepalive thread) is used by that frame's graph.
TEST(SelfView, APartnersRigThatArrivedDuringTheFrameIsUsedByIt) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    forwardLiveRigs(s);
    auto sceneB = clientScene(s.experiment, "B");
    ASSERT_TRUE(sceneB);
    auto view = app::LocalView::create(sectionOf(s.experiment, config::SessionSpec::SelfView::Local), *sceneB, "B");
    ASSERT_TRUE(view) << view.message();
    std::ostringstream out, err;
    app::NetClientPump pump(*s.b, *sceneB, {}, out, err);
    pump.setLocalView(std::move(view.value()), {"A", "B"}, "B");
    pump.pump(0);
    s.a->sendRig(markedRig(1.25f), std::nullopt);
    // The server forwards it; B's owner thread does not service meanwhile (the frame's wait).
    const int64_t end = net::monotonicNs() + 40'000'000;
    while (net::monotonicNs() < end) {
        s.server->service(net::monotonicNs() + 1'000'000);
        s.a->service(0);
    }
    pump.fillPoses(sceneB->graph, {0.5, 1, net::monotonicNs()});
    nlohmann::json network;
    std::ostringstream printed;
    pump.summarize(printed, network);
    ASSERT_TRUE(network["partner_pose_age_ms"]["A"].is_object()) << network.dump();
    EXPECT_EQ(network["partner_pose_age_ms"]["A"]["samples"], 1u);
    ASSERT_TRUE(network["rig_buffer_ms"]["A"].is_object()) << network.dump();
}

// Pose age per source user: a partner whose rig stops (its headset froze, or its client went with
// on_leave = "freeze") ages on its own, while the link's figures (its rigs' transit, the jitter
// buffer) stay what the link does: the freeze is not blamed on the link.
TEST(SelfView, AFrozenPartnerAgesAloneAndIsNotBlamedOnTheLink) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    forwardLiveRigs(s);
    auto view = app::LocalView::create(sectionOf(s.experiment, config::SessionSpec::SelfView::Local), *s.sceneA, "A");
    ASSERT_TRUE(view) << view.message();
    std::ostringstream out, err;
    app::NetClientPump pump(*s.a, *s.sceneA, {}, out, err);
    pump.setLocalView(std::move(view.value()), {"A", "B"}, "A");
    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    for (uint32_t t = 0; t < 90; ++t) {
        core::RigSample ra, rb;
        motion[0].sample(double(t) / 90.0, ra.rig);
        motion[1].sample(double(t) / 90.0, rb.rig);
        ra.hostTimeNs = rb.hostTimeNs = net::monotonicNs();
        s.a->sendRig(ra, std::nullopt);
        if (t < 10) s.b->sendRig(rb, std::nullopt);  // then B's headset freezes
        serviceUntil(
            *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 11);
        serverTick(s, t);
        pump.pump(0);
        pump.ownRig(ra);
        pump.fillPoses(s.sceneA->graph, {double(t) / 90.0, t, net::monotonicNs()});
    }
    nlohmann::json network;
    std::ostringstream printed;
    pump.summarize(printed, network);
    ASSERT_TRUE(network["partner_pose_age_ms"]["B"].is_object()) << network.dump();
    ASSERT_TRUE(network["rig_buffer_ms"]["B"].is_object()) << network.dump();
    const double ageB = network["partner_pose_age_ms"]["B"]["median"].get<double>();
    const double transitB = network["rig_buffer_ms"]["B"]["transit_ms"].get<double>();
    const double buffer = network["jitter_buffer_ms"]["median"].get<double>();
    // B froze after 10 of 90 frames (~110 ms in): half the frames show a rig > 300 ms old.
    EXPECT_GT(ageB, 250.0) << network.dump();
    EXPECT_LT(transitB, 50.0) << network.dump();
    EXPECT_LT(buffer, 60.0) << network.dump();
    EXPECT_NE(printed.str().find("user B's rigs: transit"), std::string::npos) << printed.str();
}

// Through the lossy relay (0-30 ms of random delay each way), the rig buffer for a partner's
// forwarded rigs takes the link's mean delay as its transit and holds its jitter, where a direct
// client's buffer holds next to nothing.
TEST(SelfView, TheRigBufferHoldsTheJitterOfAJitteryLink) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    auto server = startLiveServer(liveServerOptions(e, key, false));
    ASSERT_TRUE(server);
    const std::vector<int> rigOfUser = {int(*e.graph.findRig("A")), int(*e.graph.findRig("B"))};
    server->setRigForwarding(rigOfUser);
    LossyRelay relay(server->port(), 0.0, 30, 7);
    auto direct = connectWhileServing(*server, liveClientOptions(server->port(), key, "A"));
    auto jittery = connectWhileServing(*server, liveClientOptions(relay.port(), key, "B"));
    ASSERT_TRUE(direct) << direct.message();
    ASSERT_TRUE(jittery) << jittery.message();
    direct.value()->setLayouts(layoutsOf(e));
    jittery.value()->setLayouts(layoutsOf(e));
    app::ClipUser motion = clip("01_01.bvh");
    for (uint32_t t = 0; t < 200; ++t) {
        core::RigSample s;
        motion.sample(double(t) / 90.0, s.rig);
        s.hostTimeNs = net::monotonicNs();
        direct.value()->sendRig(s, std::nullopt);  // A's rigs: forwarded to B over the jittery link
        serviceUntil(
            *server, {direct.value().get(), jittery.value().get()}, [] { return false; }, 11);
    }
    const net::RigBufferEstimator* b = jittery.value()->rigBuffer(uint8_t(rigOfUser[0]));
    ASSERT_NE(b, nullptr);
    std::printf("rig buffer behind 0-30 ms of jitter: transit %.1f ms + hold %.1f ms\n", b->transitMs(), b->holdMs());
    EXPECT_GT(b->transitMs(), 5.0);  // the mean of 0-30 ms is 15
    EXPECT_GT(b->holdMs(), 5.0);
    EXPECT_LE(b->holdMs(), b->bounds().maxMs);
    EXPECT_EQ(direct.value()->rigBuffer(uint8_t(rigOfUser[0])), nullptr) << "A was sent its own rigs";
}

// The ages are measured on the client's estimate of the server's clock: a pong is timed when it
// arrived (the keepalive thread's time), not when a busy frame loop gets to it, so a client whose
// owner services only every 60 ms still measures the loopback's round trip and a near-zero offset
// (timed at handling, the round trip would read ~30 ms and the offset ~-15 ms).
TEST(SelfView, PongsAreTimedWhenTheyArriveNotWhenTheLoopGetsToThem) {
    config::Experiment e = loadLiveExperiment();
    const net::SessionKey key = net::generateKey();
    auto server = startLiveServer(liveServerOptions(e, key, false));
    ASSERT_TRUE(server);
    auto c = connectWhileServing(*server, liveClientOptions(server->port(), key, "A"));
    ASSERT_TRUE(c) << c.message();
    c.value()->setLayouts(layoutsOf(e));
    {
        ServerThread serving(*server);
        for (int i = 0; i < 40; ++i) {  // 2.4 s: a dozen pings
            c.value()->service(0);
            std::this_thread::sleep_for(std::chrono::milliseconds(60));
        }
    }
    const net::LinkStats st = c.value()->stats();
    std::printf("owner busy 60 ms at a time: round trip %.2f ms, offset %.2f ms\n", st.roundTripMs, st.clockOffsetMs);
    EXPECT_LT(st.roundTripMs, 12.0);
    EXPECT_LT(std::abs(st.clockOffsetMs), 6.0);
}

// A Pose frame larger than a datagram (12 Poses whose every joint turns each tick) goes in
// unreliable fragments like every stream packet: under loss such a frame is lost, never
// retransmitted (ENet sends a large packet reliably unless told otherwise, and its retransmissions
// held the frames after it back for seconds behind 20 % loss and 60 ms of jitter).
TEST(SelfView, PoseFramesLargerThanADatagramAreLostNotRetransmitted) {
    auto loaded = config::loadExperimentString(fourPairsExperiment(), "four_pairs.toml");
    ASSERT_TRUE(loaded.ok());
    config::Experiment& e = *loaded.experiment;
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o;
    o.port = 0;
    o.key = key;
    for (int u = 0; u < 8; ++u) o.users.push_back({"U" + std::to_string(u), net::OnLeave::Freeze});
    o.sceneBundle = {1};
    o.poseLayouts = layoutsOf(e);
    auto server = startLiveServer(o);
    ASSERT_TRUE(server);
    LossyRelay relay(server->port(), 0.25, 0, 3);
    auto c = connectWhileServing(*server, liveClientOptions(relay.port(), key, "U0"));
    ASSERT_TRUE(c) << c.message();
    c.value()->setLayouts(layoutsOf(e));
    std::vector<core::Pose> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(core::Pose::rest(e.graph.pose(i).layout));
    std::vector<const core::Pose*> ptrs;
    for (const core::Pose& p : poses) ptrs.push_back(&p);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> angle(-1.5f, 1.5f);
    for (uint32_t t = 0; t < 150; ++t) {
        for (core::Pose& p : poses)
            for (core::Quat& q : p.joints)
                q = glm::angleAxis(angle(rng), glm::normalize(core::Vec3(1.0f, 0.5f, 0.25f)));
        server->broadcastPoses(t, ptrs, net::monotonicNs());
        serviceUntil(
            *server, {c.value().get()}, [] { return false; }, 11);
    }
    serviceUntil(
        *server, {c.value().get()}, [] { return false; }, 500);  // what is in flight arrives
    const std::vector<size_t> sizes = relay.sizesToClient();
    const size_t full = size_t(std::count_if(sizes.begin(), sizes.end(), [](size_t s) { return s > 1200; }));
    const net::LinkStats st = c.value()->stats();
    std::printf("%zu datagrams over 1200 B to the client; %llu of 150 Pose frames lost\n", full,
                static_cast<unsigned long long>(st.packetsLost));
    ASSERT_GT(full, 100u) << "the frames were not larger than a datagram";
    EXPECT_GT(st.packetsLost, 20u) << "large frames were retransmitted (sent reliably)";
}

// The relay loses nothing the server used: client B's local view, fed A's rig as relayed (forwarded
// on arrival, compact hands) and its own rig as the server holds it, evaluates the live graph (IK
// with fingers, the fused body) to the server's Poses bit for bit, tick after tick.
TEST(SelfView, ALocalViewFromRelayedRigsEqualsTheServersEvaluation) {
    Session s(false);
    ASSERT_TRUE(s.ok());
    forwardLiveRigs(s);
    auto sceneB = clientScene(s.experiment, "B");
    ASSERT_TRUE(sceneB);
    auto view = app::LocalView::create(sectionOf(s.experiment, config::SessionSpec::SelfView::Local), *sceneB, "B");
    ASSERT_TRUE(view) << view.message();
    const size_t rigA = *s.experiment.graph.findRig("A"), rigB = *s.experiment.graph.findRig("B");
    app::ClipUser motion[2] = {clip("01_01.bvh"), clip("01_03.bvh")};
    std::vector<const net::RigMessage*> rigs(s.experiment.graph.rigCount(), nullptr);
    int64_t lastA = 0, lastB = 0;
    for (uint32_t t = 1; t <= 40; ++t) {
        // One tick interval between rigs, as at 90 Hz: the server's clock offset estimate moves by a
        // millisecond or two between pings, so rigs sampled closer than that could swap order on
        // the server's clock (the newest held would then be the older one).
        serviceUntil(
            *s.server, {s.a.get(), s.b.get()}, [] { return false; }, 11);
        core::RigSample sent[2];
        for (size_t u = 0; u < 2; ++u) {
            motion[u].sample(double(t) / 90.0, sent[u].rig);
            for (size_t side = 0; side < 2; ++side) {
                const float c = 0.3f + 0.015f * float(t) + 0.1f * float(side + u);
                const float curl[5] = {c, c + 0.05f, c + 0.1f, c - 0.05f, c};
                test::handInGrip(
                    sent[u].rig.points[size_t(side == 0 ? core::BindPoint::LeftHand : core::BindPoint::RightHand)].pose,
                    curl, side == 0 ? 1.0f : -1.0f, sent[u].rig.hands[side]);
            }
            sent[u].hostTimeNs = net::monotonicNs();
        }
        s.a->sendRig(sent[0], std::nullopt);
        s.b->sendRig(sent[1], std::nullopt);
        // Until the server holds both new rigs and B holds A's, forwarded.
        core::RigSample heldA, heldB;
        ASSERT_TRUE(serviceUntil(
            *s.server, {s.a.get(), s.b.get()},
            [&] {
                if (!s.server->latestRig(0, heldA) || !s.server->latestRig(1, heldB)) return false;
                const net::RigMessage* r = s.b->relayedRig(uint8_t(rigA), net::monotonicNs() + 10'000'000'000);
                return heldA.hostTimeNs != lastA && heldB.hostTimeNs != lastB && r &&
                       r->sampleHostNs == heldA.hostTimeNs;
            },
            5000))
            << "tick " << t << ": the server's rigs, or B's forwarded copy of A's, did not arrive";
        lastA = heldA.hostTimeNs;
        lastB = heldB.hostTimeNs;
        serverTick(s, t);  // the server's graph from the rigs it received
        const net::RigMessage* relayedA = s.b->relayedRig(uint8_t(rigA), net::monotonicNs() + 10'000'000'000);
        ASSERT_NE(relayedA, nullptr);
        ASSERT_EQ(relayedA->sampleHostNs, s.rigs[rigA].hostTimeNs) << "not the rig of the server's tick";
        EXPECT_TRUE(relayedA->compactHands);
        ASSERT_TRUE(relayedA->rig.hands[0].valid && relayedA->rig.hands[1].valid);
        core::RigSample own;
        own.rig = s.rigs[rigB].rig;  // B's own rig as the server decoded it
        view.value()->setOwnRig(own);
        rigs[rigA] = relayedA;
        view.value()->evaluate(sceneB->graph, {double(t) / 90.0, t}, rigs);
        std::string where;
        ASSERT_TRUE(samePoses(sceneB->graph, s.experiment.graph, where)) << "tick " << t << ": Pose " << where;
    }
}
