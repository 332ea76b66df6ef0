// The registry of rig sources (session_parts.hpp) and the list of every rig source built into the
// app: one file each in src/rig_sources/ and one line each below (docs/architecture.md, "How to
// add a rig source").
#include "posesynth/app/session_parts.hpp"

namespace posesynth::app {

// ---- every built-in rig source: one declaration and one call each -------------------------
void addHeadsetSource(RigSourceRegistry& registry);  // rig_sources/headset.cpp: "headset"
void addClipSource(RigSourceRegistry& registry);     // rig_sources/clip.cpp: "clip"

RigSourceRegistry RigSourceRegistry::builtin() {
    RigSourceRegistry r;
    addHeadsetSource(r);
    addClipSource(r);
    return r;
}
// ---------------------------------------------------------------------------------------------

void RigSourceRegistry::registerKinds() {
    [[maybe_unused]] static const bool once = [] {
        (void)builtin();
        return true;
    }();
}

void RigSourceRegistry::add(const config::RigSourceKind& kind, RigSourceFactory factory) {
    config::RigSourceKinds::global().add(kind);
    add(std::string_view(kind.name), std::move(factory));
}

void RigSourceRegistry::setForEveryKind(const RigSourceFactory& factory) {
    for (const config::RigSourceKind& kind : config::RigSourceKinds::global().kinds()) add(kind.name, factory);
}

core::Result<std::unique_ptr<core::RigSource>> RigSourceRegistry::create(const config::UserSpec& user,
                                                                         RigSourceContext& context) const {
    const auto it = factories_.find(user.kindName());
    if (it == factories_.end()) return std::unique_ptr<core::RigSource>{};
    return it->second(user, context);
}

}  // namespace posesynth::app
