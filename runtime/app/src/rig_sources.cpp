// The registry of rig sources (session_parts.hpp) and the list of every rig source built into the
// app: one file each in src/rig_sources/ and one line each below (docs/architecture.md, "How to
// add a rig source").
#include "posesynth/app/session_parts.hpp"
#include "posesynth/config/plugin.hpp"

namespace posesynth::app {

// ---- every built-in rig source: one declaration and one call each -------------------------
void addHeadsetSource(RigSourceRegistry& registry);  // rig_sources/headset.cpp: "headset"
void addClipSource(RigSourceRegistry& registry);     // rig_sources/clip.cpp: "clip"

RigSourceRegistry RigSourceRegistry::builtin() {
    RigSourceRegistry r;
    addHeadsetSource(r);
    addClipSource(r);
    r.plugins_ = true;  // and every kind a converter plugin adds (config/plugin.hpp, addRigSource)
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

bool RigSourceRegistry::has(std::string_view kind) const {
    return factories_.find(kind) != factories_.end() || (plugins_ && config::pluginRigSource(kind));
}

bool RigSourceRegistry::worksOffline(std::string_view kind) {
    const config::RigSourceKind* k = config::RigSourceKinds::global().find(kind);
    return k && k->offline;
}

core::Result<std::unique_ptr<core::RigSource>> RigSourceRegistry::createOffline(const config::UserSpec& user,
                                                                                RigSourceContext& context) {
    if (!worksOffline(user.kindName())) return std::unique_ptr<core::RigSource>{};
    return builtin().create(user, context);
}

core::Result<std::unique_ptr<core::RigSource>> RigSourceRegistry::create(const config::UserSpec& user,
                                                                         RigSourceContext& context) const {
    const auto it = factories_.find(user.kindName());
    if (it != factories_.end()) return it->second(user, context);
    const config::PluginRigSource* plugin = plugins_ ? config::pluginRigSource(user.kindName()) : nullptr;
    if (!plugin) return std::unique_ptr<core::RigSource>{};
    // A plugin's factory sees no OpenXR (config::PluginRigSourceContext).
    const config::PluginRigSourceContext pluginContext{context.experiment};
    auto made = plugin->factory(user, pluginContext);
    if (made && !made.value())
        return core::Result<std::unique_ptr<core::RigSource>>::failure(
            "rig source kind '" + plugin->kind.name + "' of plugin " + plugin->origin + " made no source");
    return made;
}

}  // namespace posesynth::app
