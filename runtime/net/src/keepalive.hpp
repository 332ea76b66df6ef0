#pragma once
// Keeps an ENet host's connections alive while its owner is busy elsewhere (start-up of the
// renderer, a slow frame): a thread services the host when the owner has not for `idleMs` (50 ms;
// a client: 2 ms, so that each event carries its arrival time, not the time of the owner's next
// frame) and keeps the events it gets, with the time it got them, for the owner's next service()
// call, so all session logic stays on the owner's thread. Every ENet call on the host is made
// under `mutex`.
#include "posesynth/core/clock.hpp"

#include <enet/enet.h>

#include <atomic>
#include <chrono>
#include <ctime>
#include <deque>
#include <mutex>
#include <thread>
#include <utility>

namespace posesynth::net {

class Keepalive {
public:
    Keepalive(ENetHost* host, std::mutex& mutex, int idleMs = 50)
        : host_(host), mutex_(mutex), idleNs_(int64_t(idleMs) * 1'000'000), sleepMs_(idleMs < 10 ? 1 : 10) {
        thread_ = std::thread([this] { loop(); });
    }
    ~Keepalive() {
        stop_ = true;
        thread_.join();
        for (auto& [ev, at] : pending_)  // received while the owner was away and never taken
            if (ev.type == ENET_EVENT_TYPE_RECEIVE) enet_packet_destroy(ev.packet);
    }
    Keepalive(const Keepalive&) = delete;
    Keepalive& operator=(const Keepalive&) = delete;

    // The owner serviced the host (call with the mutex held).
    void serviced() { last_ = nowNs(); }
    // Events received while the owner was away (call with the mutex held).
    // `atNs`: when the thread received it (host monotonic).
    bool take(ENetEvent& ev, int64_t* atNs = nullptr) {
        if (pending_.empty()) return false;
        ev = pending_.front().first;
        if (atNs) *atNs = pending_.front().second;
        pending_.pop_front();
        return true;
    }

private:
    static int64_t nowNs() { return core::monotonicNs(); }
    void loop() {
        while (!stop_) {
            std::this_thread::sleep_for(std::chrono::milliseconds(sleepMs_));
            if (nowNs() - last_ < idleNs_) continue;
            std::lock_guard lock(mutex_);
            ENetEvent ev;
            while (pending_.size() < 4096 && enet_host_service(host_, &ev, 0) > 0) pending_.emplace_back(ev, nowNs());
            enet_host_flush(host_);
        }
    }
    ENetHost* host_;
    std::mutex& mutex_;
    int64_t idleNs_;
    int sleepMs_;
    std::deque<std::pair<ENetEvent, int64_t>> pending_;
    std::atomic<int64_t> last_{nowNs()};
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

}  // namespace posesynth::net
