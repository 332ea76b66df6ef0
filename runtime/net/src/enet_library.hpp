#pragma once
// ENet's library initialisation, paired: every Server and Client holds one EnetLibrary; the first
// to exist calls enet_initialize, the last to go calls enet_deinitialize. Internal to runtime/net.
#include <enet/enet.h>

#include <mutex>

namespace posesynth::net {

class EnetLibrary {
public:
    EnetLibrary() {
        std::lock_guard lock(mutex());
        if (users() == 0)
            ok_ = enet_initialize() == 0;
        else
            ok_ = true;
        if (ok_) ++users();
    }
    ~EnetLibrary() {
        if (!ok_) return;
        std::lock_guard lock(mutex());
        if (--users() == 0) enet_deinitialize();
    }
    EnetLibrary(const EnetLibrary&) = delete;
    EnetLibrary& operator=(const EnetLibrary&) = delete;
    bool ok() const { return ok_; }

private:
    static std::mutex& mutex() {
        static std::mutex m;
        return m;
    }
    static int& users() {
        static int n = 0;
        return n;
    }
    bool ok_ = false;
};

}  // namespace posesynth::net
