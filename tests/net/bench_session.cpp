// Session benchmark on loopback (a report, not a test): eight clients in four co-embodied pairs
// at 90 Hz in real time, one process. Prints
//  - the server's CPU per tick (receive every rig, evaluate the graph, send every client its frame),
//  - the Pose age at display on the clients (a rig sampled on a client -> the Pose shown there),
//    against the same graph evaluated in one process (rig -> Pose in the same frame),
//  - bytes per second each way per client.
//   build/tests/posesynth_net_session_bench [seconds]
#include "session_harness.hpp"

#include "posesynth/app/clip_user.hpp"
#include "posesynth/app/frame_stats.hpp"
#include "posesynth/config/experiment.hpp"

#include <algorithm>
#include <cstdio>
#include <ctime>

using namespace posesynth;

namespace {

double threadCpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

}  // namespace

int main(int argc, char** argv) {
    const double seconds = argc > 1 ? std::atof(argv[1]) : 5.0;
    auto loaded = config::loadExperimentString(test::fourPairsExperiment(), "four_pairs.toml");
    if (!loaded.ok()) return 1;
    config::Experiment e = std::move(*loaded.experiment);
    const net::SessionKey key = net::generateKey();
    net::ServerOptions o;
    o.port = 0;
    o.key = key;
    for (int u = 0; u < 8; ++u) o.users.push_back({"U" + std::to_string(u), net::OnLeave::Freeze});
    o.sceneBundle = {1};
    std::vector<core::LayoutPtr> layouts;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) layouts.push_back(e.graph.pose(i).layout);
    o.poseLayouts = layouts;
    auto server = net::Server::start(std::move(o));
    if (!server) {
        std::fprintf(stderr, "%s\n", server.message().c_str());
        return 1;
    }
    net::Server& s = *server.value();
    std::vector<std::unique_ptr<net::Client>> clients;
    for (int u = 0; u < 8; ++u) {
        net::ClientOptions co;
        co.port = s.port();
        co.key = key;
        co.wantedUser = "U" + std::to_string(u);
        auto c = test::connectWhileServing(s, co);
        if (!c) {
            std::fprintf(stderr, "%s\n", c.message().c_str());
            return 1;
        }
        c.value()->setLayouts(layouts);
        clients.push_back(std::move(c.value()));
    }
    const char* files[4] = {"01_01.bvh", "01_03.bvh", "Boxing_Toes.bvh", "01_01.bvh"};
    std::vector<app::ClipUser> motion;
    for (int u = 0; u < 8; ++u) motion.push_back(std::move(app::ClipUser::load(std::string("/usr/share/assimp/models/BVH/") + files[u % 4], {}).value()));
    std::vector<const core::Pose*> poses;
    for (size_t i = 0; i < e.graph.poseCount(); ++i) poses.push_back(&e.graph.pose(i));
    std::vector<std::vector<core::Pose>> seen(8);
    std::vector<std::vector<core::Pose*>> ptrs(8);
    for (int u = 0; u < 8; ++u) {
        for (auto& l : layouts) seen[u].push_back(core::Pose::rest(l));
        for (auto& p : seen[u]) ptrs[u].push_back(&p);
    }
    app::LogHistogram serverCpu, age, single;
    const uint32_t ticks = uint32_t(seconds * 90.0);
    int64_t next = net::monotonicNs();
    for (uint32_t t = 0; t < ticks; ++t) {
        for (int u = 0; u < 8; ++u) {
            core::RigSample sample;
            motion[size_t(u)].sample(double(t) / 90.0 + 0.7 * u, sample.rig);
            sample.hostTimeNs = net::monotonicNs();
            clients[size_t(u)]->sendRig(sample, std::nullopt);
        }
        next += 11'111'111;
        double cpu = 0.0;
        while (net::monotonicNs() < next) {
            const double c0 = threadCpuMs();
            s.service(std::min(next, test::msFromNow(1)));
            cpu += threadCpuMs() - c0;
            for (auto& c : clients) c->service(0);
        }
        const double c0 = threadCpuMs();
        int64_t oldest = 0;
        for (int u = 0; u < 8; ++u) {
            core::RigSample latest;
            if (!s.latestRig(size_t(u), latest)) continue;
            e.graph.setRig(size_t(u), latest.rig);
            if (!oldest || latest.hostTimeNs < oldest) oldest = latest.hostTimeNs;
        }
        const int64_t e0 = net::monotonicNs();
        e.graph.evaluate({double(t) / 90.0, t});
        single.add(double(net::monotonicNs() - e0) * 1e-6);  // one process: the rig is shown in this frame
        s.broadcastPoses(t, poses, oldest);
        cpu += threadCpuMs() - c0;
        serverCpu.add(cpu);
        if (t < 30) continue;
        for (int u = 0; u < 8; ++u) {
            double a = -1.0;
            if (clients[size_t(u)]->posesAt(net::monotonicNs(), ptrs[size_t(u)], &a) && a >= 0.0) age.add(a);
        }
    }
    const net::LinkStats st = clients[0]->stats();
    std::printf("8 clients, 4 pairs, %u ticks at 90 Hz on loopback (one process)\n", ticks);
    std::printf("server CPU per tick (service + evaluate + send): median %.3f ms, p99 %.3f ms, max %.3f ms\n",
                serverCpu.quantile(0.5), serverCpu.quantile(0.99), serverCpu.max());
    std::printf("rig sample -> Pose shown on a client: median %.1f ms, p99 %.1f ms (jitter buffer delay %.1f ms)\n",
                age.quantile(0.5), age.quantile(0.99), clients[0]->displayDelayMs());
    std::printf("single process (rig -> Pose in the same frame, graph only): median %.3f ms, p99 %.3f ms\n",
                single.quantile(0.5), single.quantile(0.99));
    std::printf("added by the network: median %.1f ms, p99 %.1f ms\n", age.quantile(0.5) - single.quantile(0.5),
                age.quantile(0.99) - single.quantile(0.99));
    std::printf("client 0: %.0f B/s in, %.0f B/s out, round trip %.2f ms, %llu Pose frames lost\n",
                double(st.bytesReceived) / seconds, double(st.bytesSent) / seconds, st.roundTripMs,
                static_cast<unsigned long long>(st.packetsLost));
    return 0;
}
