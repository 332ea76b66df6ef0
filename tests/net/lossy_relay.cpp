#include "session_harness.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <queue>
#include <vector>

namespace posesynth::test {

namespace {

sockaddr_in loopback(uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
}

}  // namespace

LossyRelay::LossyRelay(uint16_t serverPort, double loss, int jitterMs, uint32_t seed, uint16_t listenPort)
    : serverPort_(serverPort), loss_(loss), jitterMs_(jitterMs), rng_(seed) {
    socket_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a = loopback(listenPort);
    ::bind(socket_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(socket_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { loop(); });
}

LossyRelay::~LossyRelay() {
    stop_ = true;
    thread_.join();
    ::close(socket_);
}

bool LossyRelay::lose(bool toClient) {
    if (blocked_) return true;
    std::uniform_real_distribution<double> coin(0.0, 1.0);
    int& left = burstLeft_[toClient ? 1 : 0];
    if (left > 0) {
        --left;
        return true;
    }
    if (burstChance_ > 0.0 && coin(rng_) < burstChance_) {
        std::uniform_int_distribution<int> run(burstMin_, std::max<int>(burstMin_, burstMax_));
        left = run(rng_) - 1;
        ++bursts_;
        return true;
    }
    return coin(rng_) < loss_;
}

std::vector<size_t> LossyRelay::sizesToServer() const {
    std::lock_guard lock(sizesMutex_);
    return sizes_[0];
}

std::vector<size_t> LossyRelay::sizesToClient() const {
    std::lock_guard lock(sizesMutex_);
    return sizes_[1];
}

// One socket: datagrams from the server's port go to the client, everything else to the server.
// Only loopback addresses are ever sent to.
void LossyRelay::loop() {
    struct Pending {
        int64_t due;
        uint64_t order;
        bool toClient;
        std::vector<uint8_t> bytes;
        bool operator>(const Pending& o) const { return due != o.due ? due > o.due : order > o.order; }
    };
    std::priority_queue<Pending, std::vector<Pending>, std::greater<>> queue;
    uint16_t clientPort = 0;
    uint64_t order = 0;
    std::uniform_int_distribution<int> delay(0, jitterMs_ * 1000);
    std::vector<uint8_t> buffer(65536);
    while (!stop_) {
        pollfd p{socket_, POLLIN, 0};
        ::poll(&p, 1, 1);
        while (true) {
            sockaddr_in from{};
            socklen_t len = sizeof from;
            const ssize_t n = ::recvfrom(socket_, buffer.data(), buffer.size(), MSG_DONTWAIT,
                                         reinterpret_cast<sockaddr*>(&from), &len);
            if (n <= 0) break;
            const bool fromServer = ntohs(from.sin_port) == serverPort_;
            if (!fromServer) clientPort = ntohs(from.sin_port);
            if (lose(fromServer)) {
                ++dropped_;
                continue;
            }
            queue.push({net::monotonicNs() + int64_t(delay(rng_)) * 1000, order++, fromServer,
                        std::vector<uint8_t>(buffer.begin(), buffer.begin() + n)});
        }
        const int64_t now = net::monotonicNs();
        while (!queue.empty() && queue.top().due <= now) {
            const Pending& d = queue.top();
            if (!d.toClient || clientPort) {
                const sockaddr_in to = loopback(d.toClient ? clientPort : serverPort_);
                ::sendto(socket_, d.bytes.data(), d.bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
                ++forwarded_;
                std::lock_guard lock(sizesMutex_);
                if (sizes_[d.toClient ? 1 : 0].size() < 1'000'000) sizes_[d.toClient ? 1 : 0].push_back(d.bytes.size());
            }
            queue.pop();
        }
    }
}

}  // namespace posesynth::test
