// A plugin that registers a fresh type and one whose name is taken by a built-in: the host must
// refuse the plugin as a whole (neither type registered).
#include "posesynth/config/plugin.hpp"

#include <memory>

namespace {

std::unique_ptr<posesynth::core::Converter> none(posesynth::config::ConverterSpec&) {
    return nullptr;
}

void registerTypes(posesynth::config::PluginRegistrar& r) {
    r.add({"test_taken_fresh", "would be fine alone", 1, 1, none});
    r.add({"mixer", "an impostor of the built-in mixer", 1, 1, none});
}

}  // namespace

POSESYNTH_PLUGIN(registerTypes)
