// A rig source plugin as built for plugin ABI 4 (before RigSourceKind::offline and the key check):
// its entry point answers 4, and it refers to the two-argument PluginRegistrar::addRigSource that
// ABI 4 plugins call, so the host must load it far enough (every symbol it needs still there) to
// refuse it by its version, not by a missing symbol.
#include "posesynth/config/plugin.hpp"

#include <memory>

namespace {

posesynth::core::Result<std::unique_ptr<posesynth::core::RigSource>> none(
    const posesynth::config::UserSpec&, const posesynth::config::PluginRigSourceContext&) {
    return std::unique_ptr<posesynth::core::RigSource>{};
}

constexpr uint32_t kBuiltFor = 4u;

}  // namespace

extern "C" __attribute__((visibility("default"))) uint32_t posesynth_register_plugin(
    uint32_t hostAbiVersion, posesynth_plugin_registry* registry) {
    if (hostAbiVersion == kBuiltFor && registry)
        static_cast<posesynth::config::PluginRegistrar*>(registry)->addRigSource(
            {"test_abi4_kind", "must never be registered", {}}, none);
    return kBuiltFor;
}
