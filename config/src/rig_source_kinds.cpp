#include "posesynth/config/rig_source_kinds.hpp"

namespace posesynth::config {

RigSourceKinds& RigSourceKinds::global() {
    static RigSourceKinds* kinds = [] {
        auto* k = new RigSourceKinds();
        k->add({"headset", "this machine's OpenXR runtime: the headset, controllers and trackers", {}});
        k->add({"clip", "a motion-capture clip (BVH) replayed as the user's devices", {}, true});
        k->add({"remote", "a headset client of `posesynth serve`, over the network", {}});
        k->add({"none", "untracked: the user's body stays at rest", {}});
        return k;
    }();
    return *kinds;
}

bool RigSourceKinds::add(RigSourceKind kind) {
    if (kind.name.empty() || find(kind.name)) return false;
    kinds_.push_back(std::move(kind));
    return true;
}

const RigSourceKind* RigSourceKinds::find(std::string_view name) const {
    for (const RigSourceKind& k : kinds_)
        if (k.name == name) return &k;
    return nullptr;
}

std::string RigSourceKinds::quotedNames() const {
    std::string out;
    for (const RigSourceKind& k : kinds_) out += (out.empty() ? "\"" : ", \"") + k.name + "\"";
    return out;
}

}  // namespace posesynth::config
