// A plugin that registers a fresh rig source kind, another one twice and one whose name is a
// built-in kind: the host must refuse the plugin as a whole (no kind registered).
#include "posesynth/config/plugin.hpp"

#include <memory>

namespace {

posesynth::core::Result<std::unique_ptr<posesynth::core::RigSource>> none(
    const posesynth::config::UserSpec&, const posesynth::config::PluginRigSourceContext&) {
    return std::unique_ptr<posesynth::core::RigSource>{};
}

void registerTypes(posesynth::config::PluginRegistrar& r) {
    r.addRigSource({"test_fresh_kind", "would be fine alone", {"speed"}}, none);
    r.addRigSource({"test_twice", "registered twice", {}}, none);
    r.addRigSource({"test_twice", "registered twice", {}}, none);
    r.addRigSource({"clip", "an impostor of the built-in clip source", {}}, none);
}

}  // namespace

POSESYNTH_PLUGIN(registerTypes)
