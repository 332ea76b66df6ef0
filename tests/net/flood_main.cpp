// posesynth_net_flood: stray traffic at a real `posesynth serve` (tests/net/serve_join_lossy.sh):
//   posesynth_net_flood PORT SECONDS [IDLE_CONNECTIONS] [FORGED_PER_BURST]
// keeps IDLE_CONNECTIONS (default 16) ENet connections that never say Hello (each back 100 ms
// after it is dropped) and sends FORGED_PER_BURST (default 5000) forged connection packets in
// 0.1 s every 0.5 s, for SECONDS; then prints what it sent.
#include "stray_traffic.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s PORT SECONDS [IDLE_CONNECTIONS] [FORGED_PER_BURST]\n", argv[0]);
        return 2;
    }
    const auto port = uint16_t(std::atoi(argv[1]));
    const double seconds = std::atof(argv[2]);
    const int idleCount = argc > 3 ? std::atoi(argv[3]) : 16;
    const int perBurst = argc > 4 ? std::atoi(argv[4]) : 5000;
    if (enet_initialize() != 0) return 3;
    uint64_t forged = 0, idle = 0;
    {
        posesynth::test::IdleConnections connections(port, idleCount);
        posesynth::test::ForgedFlood flood(port, perBurst, 100, 400);
        std::printf("flood: started\n");
        std::fflush(stdout);
        std::this_thread::sleep_for(std::chrono::milliseconds(int64_t(seconds * 1000)));
        forged = flood.sent();
        idle = connections.connects();
    }
    enet_deinitialize();
    std::printf("flood: %llu forged connection packets, %llu idle connections\n", (unsigned long long)forged,
                (unsigned long long)idle);
    return 0;
}
