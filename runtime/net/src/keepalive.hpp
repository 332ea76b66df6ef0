#pragma once
// Keeps an ENet host's connections alive while its owner is busy elsewhere (start-up of the
// renderer, a slow frame): a thread services the host when the owner has not for 50 ms and keeps
// the events it gets for the owner's next service() call, so all session logic stays on the
// owner's thread. Every ENet call on the host is made under `mutex`.
#include "posesynth/core/clock.hpp"

#include <enet/enet.h>

#include <atomic>
#include <chrono>
#include <ctime>
#include <deque>
#include <mutex>
#include <thread>

namespace posesynth::net {

class Keepalive {
public:
    Keepalive(ENetHost* host, std::mutex& mutex) : host_(host), mutex_(mutex) {
        thread_ = std::thread([this] { loop(); });
    }
    ~Keepalive() {
        stop_ = true;
        thread_.join();
        for (ENetEvent& ev : pending_)  // received while the owner was away and never taken
            if (ev.type == ENET_EVENT_TYPE_RECEIVE) enet_packet_destroy(ev.packet);
    }
    Keepalive(const Keepalive&) = delete;
    Keepalive& operator=(const Keepalive&) = delete;

    // The owner serviced the host (call with the mutex held).
    void serviced() { last_ = nowNs(); }
    // Events received while the owner was away (call with the mutex held).
    bool take(ENetEvent& ev) {
        if (pending_.empty()) return false;
        ev = pending_.front();
        pending_.pop_front();
        return true;
    }

private:
    static int64_t nowNs() { return core::monotonicNs(); }
    void loop() {
        while (!stop_) {
            std::this_thread::sleep_for(std::chrono::milliseconds(10));
            if (nowNs() - last_ < 50'000'000) continue;
            std::lock_guard lock(mutex_);
            ENetEvent ev;
            while (pending_.size() < 4096 && enet_host_service(host_, &ev, 0) > 0) pending_.push_back(ev);
            enet_host_flush(host_);
        }
    }
    ENetHost* host_;
    std::mutex& mutex_;
    std::deque<ENetEvent> pending_;
    std::atomic<int64_t> last_{nowNs()};
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

}  // namespace posesynth::net
