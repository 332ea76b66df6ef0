// posesynth_net_relay: the lossy UDP relay of the session tests as a process, between real
// `posesynth serve` and `posesynth join` processes on loopback (tests/net/serve_join_lossy.sh):
//   posesynth_net_relay LISTEN_PORT SERVER_PORT LOSS JITTER_MS SECONDS [SEED]
//       [--bursts CHANCE MIN MAX] [--outage START_S DURATION_S] [--report FILE] [--report-after S]
// --report writes the datagram sizes forwarded each way (UDP payload bytes: ENet's header and
// every ENet command in the datagram) as "to_server N mean median" / "to_client ..." lines;
// --report-after counts only the datagrams after S seconds (the streams, not the join).
#include "session_harness.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

namespace {

void describe(std::ostream& out, const char* name, std::vector<size_t> sizes) {
    if (sizes.empty()) {
        out << name << " 0\n";
        return;
    }
    std::sort(sizes.begin(), sizes.end());
    double sum = 0;
    for (size_t s : sizes) sum += double(s);
    out << name << ' ' << sizes.size() << " mean " << sum / double(sizes.size()) << " median "
        << sizes[sizes.size() / 2] << " p10 " << sizes[sizes.size() / 10] << " p90 " << sizes[sizes.size() * 9 / 10]
        << '\n';
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 6) {
        std::fprintf(stderr,
                     "usage: %s LISTEN_PORT SERVER_PORT LOSS JITTER_MS SECONDS [SEED] [--bursts CHANCE MIN MAX] "
                     "[--outage START_S DURATION_S] [--report FILE]\n",
                     argv[0]);
        return 2;
    }
    const auto listen = uint16_t(std::atoi(argv[1]));
    const auto server = uint16_t(std::atoi(argv[2]));
    const double loss = std::atof(argv[3]);
    const int jitter = std::atoi(argv[4]);
    const double seconds = std::atof(argv[5]);
    int i = 6;
    uint32_t seed = 1;
    if (i < argc && argv[i][0] != '-') seed = uint32_t(std::atoi(argv[i++]));
    double burstChance = 0, outageStart = -1, outageLength = 0, reportAfter = 0;
    int burstMin = 0, burstMax = 0;
    std::string report;
    for (; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--bursts" && i + 3 < argc) {
            burstChance = std::atof(argv[++i]);
            burstMin = std::atoi(argv[++i]);
            burstMax = std::atoi(argv[++i]);
        } else if (a == "--outage" && i + 2 < argc) {
            outageStart = std::atof(argv[++i]);
            outageLength = std::atof(argv[++i]);
        } else if (a == "--report" && i + 1 < argc) {
            report = argv[++i];
        } else if (a == "--report-after" && i + 1 < argc) {
            reportAfter = std::atof(argv[++i]);
        } else {
            std::fprintf(stderr, "%s: unknown argument '%s'\n", argv[0], a.c_str());
            return 2;
        }
    }
    posesynth::test::LossyRelay relay(server, loss, jitter, seed, listen);
    if (relay.port() != listen) {
        std::fprintf(stderr, "%s: cannot listen on UDP port %u\n", argv[0], unsigned(listen));
        return 3;
    }
    if (burstChance > 0) relay.setBursts(burstChance, burstMin, burstMax);
    const auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
    bool blocked = false;
    size_t skip[2] = {0, 0};  // datagrams before --report-after
    bool skipped = reportAfter <= 0;
    while (elapsed() < seconds) {
        const double t = elapsed();
        if (!skipped && t >= reportAfter) {
            skip[0] = relay.sizesToServer().size();
            skip[1] = relay.sizesToClient().size();
            skipped = true;
        }
        const bool block = outageStart >= 0 && t >= outageStart && t < outageStart + outageLength;
        if (block != blocked) {
            relay.setBlocked(block);
            blocked = block;
            std::printf("relay: %s at %.2f s\n", block ? "outage begins" : "outage ends", t);
            std::fflush(stdout);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    std::printf("relay: %llu forwarded, %llu dropped (%llu bursts)\n", (unsigned long long)relay.forwarded(),
                (unsigned long long)relay.dropped(), (unsigned long long)relay.bursts());
    if (!report.empty()) {
        std::ofstream out(report);
        const auto toServer = relay.sizesToServer();
        const auto toClient = relay.sizesToClient();
        describe(out, "to_server",
                 std::vector<size_t>(toServer.begin() + ptrdiff_t(std::min(skip[0], toServer.size())), toServer.end()));
        describe(out, "to_client",
                 std::vector<size_t>(toClient.begin() + ptrdiff_t(std::min(skip[1], toClient.size())), toClient.end()));
    }
    return 0;
}
