// Session benchmark on loopback (a report, not a test): eight clients in four co-embodied pairs
// at 90 Hz in real time, one process. Prints
//  - the server's CPU per tick (receive every rig, evaluate the graph, send every client its frame),
//  - the Pose age at display on the clients (a rig sampled on a client -> the Pose shown there),
//    against the same graph evaluated in one process (rig -> Pose in the same frame),
//  - the partner's rig age as a local self view uses it (docs/network.md, "Self view"): the
//    partner's rig sample -> the frame that evaluates with it, in two modes: "tick" (the rigs
//    travel in the server's tick, picked by the Pose frames' jitter buffer: before forwarding) and
//    "forward" (the server forwards each rig on arrival, picked by the rig buffer),
//  - bytes per second each way per client.
// The clients send their rigs at a phase within the server's tick that changes every tick, and
// look at a second such phase, as clients whose frames are not aligned with the server's are.
//   build/tests/posesynth_net_session_bench [seconds per mode] [tick|forward|both]
#include "session_harness.hpp"

#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/config/experiment.hpp"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <ctime>

using namespace posesynth;

namespace {

constexpr int kClients = 8;
constexpr int64_t kTickNs = 11'111'111;

double threadCpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

struct Bench {
    std::unique_ptr<config::Experiment> experiment;
    std::unique_ptr<net::Server> server;
    std::vector<std::unique_ptr<net::Client>> clients;
    std::vector<app::ClipUser> motion;
    std::vector<const core::Pose*> poses;
    std::vector<std::vector<core::Pose>> seen;
    std::vector<std::vector<core::Pose*>> ptrs;
    std::vector<core::RigSample> latest;
    std::vector<net::RelayRig> relay;
    std::vector<uint8_t> rigOf;  // the graph's rig of each user
    uint32_t tick = 0;
};

struct Figures {
    app::LogHistogram serverCpu, age, single, partner;
};

bool setUp(Bench& b) {
    auto loaded = config::loadExperimentString(test::fourPairsExperiment(), "four_pairs.toml");
    if (!loaded.ok()) return false;
    b.experiment = std::make_unique<config::Experiment>(std::move(*loaded.experiment));
    config::Experiment& e = *b.experiment;
    net::ServerOptions o;
    o.port = 0;
    o.key = net::generateKey();
    for (int u = 0; u < kClients; ++u) o.users.push_back({"U" + std::to_string(u), net::OnLeave::Freeze});
    o.sceneBundle = {1};
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) layouts.push_back(e.graph.pose(i).layout);
    o.poseLayouts = layouts;
    const net::SessionKey key = o.key;
    auto server = net::Server::start(std::move(o));
    if (!server) {
        std::fprintf(stderr, "%s\n", server.message().c_str());
        return false;
    }
    b.server = std::move(server.value());
    for (int u = 0; u < kClients; ++u) {
        net::ClientOptions co;
        co.port = b.server->port();
        co.key = key;
        co.wantedUser = "U" + std::to_string(u);
        auto c = test::connectWhileServing(*b.server, co);
        if (!c) {
            std::fprintf(stderr, "%s\n", c.message().c_str());
            return false;
        }
        c.value()->setLayouts(layouts);
        b.clients.push_back(std::move(c.value()));
    }
    const char* files[4] = {"01_01.bvh", "01_03.bvh", "Boxing_Toes.bvh", "01_01.bvh"};
    for (int u = 0; u < kClients; ++u)
        b.motion.push_back(
            std::move(app::ClipUser::load(std::string("/usr/share/assimp/models/BVH/") + files[u % 4], {}).value()));
    for (size_t i = 0; i < e.graph.poseCount(); ++i) b.poses.push_back(&e.graph.pose(i));
    b.seen.resize(kClients);
    b.ptrs.resize(kClients);
    for (int u = 0; u < kClients; ++u) {
        for (auto& l : layouts) b.seen[size_t(u)].push_back(core::Pose::rest(l));
        for (auto& p : b.seen[size_t(u)]) b.ptrs[size_t(u)].push_back(&p);
    }
    b.latest.resize(kClients);
    for (int u = 0; u < kClients; ++u) {
        b.rigOf.push_back(uint8_t(*e.graph.findRig("U" + std::to_string(u))));
        b.relay.push_back({b.rigOf.back(), u, &b.latest[size_t(u)]});
    }
    return true;
}

// Each client's pair partner's rig as its local view would use it now: its sample -> now.
void measurePartners(Bench& b, bool forward, app::LogHistogram& into) {
    const int64_t now = net::monotonicNs();
    for (int u = 0; u < kClients; ++u) {
        const net::Client& c = *b.clients[size_t(u)];
        const uint8_t rig = b.rigOf[size_t(u ^ 1)];
        const net::RigMessage* used = nullptr;
        if (forward) {
            used = c.relayedRig(rig, now);
        } else if (const net::RigRelay* r = c.relayAt(now)) {
            for (const net::RelayedRig& rr : r->rigs)
                if (rr.rigIndex == rig && rr.rig) used = &*rr.rig;
        }
        if (used) into.add(double(now - c.toLocalNs(used->sampleHostNs)) * 1e-6);
    }
}

void run(Bench& b, double seconds, bool forward, Figures& f) {
    std::vector<int> rigOfUser(kClients, -1);
    if (forward)
        for (int u = 0; u < kClients; ++u) rigOfUser[size_t(u)] = b.rigOf[size_t(u)];
    b.server->setRigForwarding(rigOfUser);
    const uint32_t ticks = uint32_t(seconds * 90.0);
    int64_t next = net::monotonicNs() + kTickNs;
    for (uint32_t n = 0; n < ticks; ++n, ++b.tick) {
        const uint32_t t = b.tick;
        const int64_t start = next - kTickNs;
        const int64_t sendAt = start + int64_t((double((t * 3) % 10) + 0.5) / 10.0 * double(kTickNs));
        const int64_t lookAt = start + int64_t((double((t * 7) % 10) + 0.5) / 10.0 * double(kTickNs));
        bool sent = false, looked = false;
        double cpu = 0.0;
        while (net::monotonicNs() < next) {
            const int64_t now = net::monotonicNs();
            if (!sent && now >= sendAt) {
                for (int u = 0; u < kClients; ++u) {
                    core::RigSample sample;
                    b.motion[size_t(u)].sample(double(t) / 90.0 + 0.7 * u, sample.rig);
                    sample.hostTimeNs = net::monotonicNs();
                    b.clients[size_t(u)]->sendRig(sample, std::nullopt);
                }
                sent = true;
            }
            if (!looked && now >= lookAt && n >= 30) {
                measurePartners(b, forward, f.partner);
                looked = true;
            }
            int64_t until = next;
            if (!sent) until = std::min(until, sendAt);
            if (!looked) until = std::min(until, lookAt);
            const double c0 = threadCpuMs();
            b.server->service(std::min(until, test::msFromNow(1)));
            cpu += threadCpuMs() - c0;
            for (auto& c : b.clients) c->service(0);
        }
        next += kTickNs;
        const double c0 = threadCpuMs();
        int64_t oldest = 0;
        for (int u = 0; u < kClients; ++u) {
            if (!b.server->latestRig(size_t(u), b.latest[size_t(u)])) continue;
            b.experiment->graph.setRig(b.rigOf[size_t(u)], b.latest[size_t(u)].rig);
            if (!oldest || b.latest[size_t(u)].hostTimeNs < oldest) oldest = b.latest[size_t(u)].hostTimeNs;
        }
        const int64_t e0 = net::monotonicNs();
        b.experiment->graph.evaluate({double(t) / 90.0, t});
        f.single.add(double(net::monotonicNs() - e0) * 1e-6);  // one process: the rig is shown in this frame
        b.server->broadcastPoses(t, b.poses, oldest);
        b.server->broadcastRigs(t, b.relay, true);
        cpu += threadCpuMs() - c0;
        f.serverCpu.add(cpu);
        if (n < 30) continue;
        for (int u = 0; u < kClients; ++u) {
            double a = -1.0;
            if (b.clients[size_t(u)]->posesAt(net::monotonicNs(), b.ptrs[size_t(u)], &a) && a >= 0.0) f.age.add(a);
        }
    }
}

void report(const Bench& b, const char* mode, const Figures& f, double seconds, const net::LinkStats& before) {
    const net::LinkStats st = b.clients[0]->stats();
    std::printf("-- %s: %.0f s\n", mode, seconds);
    std::printf("server CPU per tick (service + evaluate + send): median %.3f ms, p99 %.3f ms, max %.3f ms\n",
                f.serverCpu.quantile(0.5), f.serverCpu.quantile(0.99), f.serverCpu.max());
    std::printf(
        "rig sample -> Pose shown on a client (server view): median %.1f ms, p99 %.1f ms (jitter buffer %.1f ms)\n",
        f.age.quantile(0.5), f.age.quantile(0.99), b.clients[0]->displayDelayMs());
    std::printf("partner's rig sample -> used by a local self view: median %.1f ms, p99 %.1f ms (%zu samples)\n",
                f.partner.quantile(0.5), f.partner.quantile(0.99), size_t(f.partner.count()));
    if (const net::RigBufferEstimator* rb = b.clients[0]->rigBuffer(b.rigOf[1]))
        std::printf("client 0's rig buffer for its partner: transit %.2f ms + hold %.2f ms\n", rb->transitMs(),
                    rb->holdMs());
    std::printf("single process (rig -> Pose in the same frame, graph only): median %.3f ms, p99 %.3f ms\n",
                f.single.quantile(0.5), f.single.quantile(0.99));
    std::printf("client 0: %.0f B/s in, %.0f B/s out, round trip %.2f ms, %llu Pose frames lost\n",
                double(st.bytesReceived - before.bytesReceived) / seconds,
                double(st.bytesSent - before.bytesSent) / seconds, st.roundTripMs,
                static_cast<unsigned long long>(st.packetsLost - before.packetsLost));
}

}  // namespace

int main(int argc, char** argv) {
    const double seconds = argc > 1 ? std::atof(argv[1]) : 5.0;
    const char* mode = argc > 2 ? argv[2] : "both";
    if (std::strcmp(mode, "tick") && std::strcmp(mode, "forward") && std::strcmp(mode, "both")) {
        std::fprintf(stderr, "usage: %s [seconds per mode] [tick|forward|both]\n", argv[0]);
        return 2;
    }
    Bench b;
    if (!setUp(b)) return 1;
    std::printf("%d clients, 4 pairs, 90 Hz on loopback (one process)\n", kClients);
    for (const bool forward : {false, true}) {
        if (std::strcmp(mode, "both") && (std::strcmp(mode, "forward") == 0) != forward) continue;
        Figures f;
        const net::LinkStats before = b.clients[0]->stats();
        run(b, seconds, forward, f);
        report(b,
               forward ? "forward (rigs forwarded on arrival, rig buffer)" : "tick (rigs in the tick, jitter buffer)",
               f, seconds, before);
    }
    return 0;
}
