// A plugin as if built against another PoseSynth: its entry point answers another ABI version.
// It still tries to register a type, which the host must not accept.
#include "posesynth/config/plugin.hpp"

#include <memory>

extern "C" __attribute__((visibility("default"))) uint32_t posesynth_register_plugin(uint32_t,
                                                                                   posesynth_plugin_registry* registry) {
    auto& r = *static_cast<posesynth::config::PluginRegistrar*>(registry);
    r.add({"test_wrong_abi_type", "must never be registered", 1, 1,
           [](posesynth::config::ConverterSpec&) -> std::unique_ptr<posesynth::core::Converter> { return nullptr; }});
    return POSESYNTH_PLUGIN_ABI_VERSION + 1;
}
