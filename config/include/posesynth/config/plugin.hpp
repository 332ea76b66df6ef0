#pragma once
// Converter plugins: shared libraries that add converter types without rebuilding PoseSynth
// (paper §3.1: users write their own converters). An experiment file names them in
// `[plugins] paths = [...]`, or the command line with `--plugin PATH`.
//
// A plugin has one entry point, written with POSESYNTH_PLUGIN:
//
//     void registerTypes(posesynth::config::PluginRegistrar& r) {
//         r.add<MyMapper>("what it does", makeMyMapper);
//     }
//     POSESYNTH_PLUGIN(registerTypes)
//
// The host calls it with its plugin ABI version; the macro registers only when the plugin was
// built for that version and always answers with the version it was built for, so the host
// reports a mismatch instead of calling into code built against other class layouts. A plugin
// is built against these headers and links none of PoseSynth's libraries: the symbols it uses
// (core, config) come from the executable that loads it (docs/converters.md, "Plugins").

#include "posesynth/config/experiment.hpp"

#include <cstdint>
#include <string>
#include <vector>

// Bump when a type a plugin uses (Converter, ConverterSpec, the registry's Entry, Pose, Rig, ...)
// changes its layout or virtual functions.
#define POSESYNTH_PLUGIN_ABI_VERSION 3u

extern "C" {
// The registry handle a plugin's entry point receives; it is a posesynth::config::PluginRegistrar.
struct posesynth_plugin_registry {};
// The entry point's type. Returns the plugin ABI version the plugin was built for.
using posesynth_register_plugin_fn = uint32_t (*)(uint32_t hostAbiVersion, posesynth_plugin_registry* registry);
}

namespace posesynth::config {

inline constexpr uint32_t kPluginAbiVersion = POSESYNTH_PLUGIN_ABI_VERSION;
inline constexpr const char* kPluginEntryPoint = "posesynth_register_plugin";

// Collects the types one plugin registers. Nothing reaches the registry unless the whole plugin
// loads: right ABI, every name free.
class PluginRegistrar : public posesynth_plugin_registry {
public:
    // Same rules as ConverterRegistry::add: false for an empty name or factory, or a name taken
    // (in the registry or by this plugin); the loader then reports the name.
    bool add(ConverterRegistry::Entry entry);
    template <class T>
    bool add(std::string summary, ConverterFactory factory) {
        return add(ConverterRegistry::Entry{std::string(T::kTypeName), std::move(summary), T::kInputCount.min,
                                            T::kInputCount.max, std::move(factory)});
    }

private:
    friend class PluginLoader;
    PluginRegistrar(const ConverterRegistry& registry, std::string path) : registry_(registry), path_(std::move(path)) {}
    const ConverterRegistry& registry_;
    std::string path_;
    std::vector<ConverterRegistry::Entry> entries_;
    std::vector<std::string> rejected_;  // one message per refused type
};

// Loads the plugin at `path` (as given: resolve it first) into `registry`. Errors name the file:
// not found, not a loadable shared library (or a symbol it needs is missing), no entry point,
// another ABI version, a type name already taken, no type registered. A plugin already loaded
// from the same file into the same registry is not loaded again. Loaded plugins stay loaded for the process's lifetime
// (their converters' code lives in them).
core::Status loadPlugin(const std::string& path, ConverterRegistry& registry = ConverterRegistry::global());

// Where an experiment's `[plugins]` entry is looked for: `path` resolved against the experiment
// file's folder; if no file is there and `path` is a bare file name, the folders of the plugins
// that come with posesynth (pluginSearchDirs) are tried in order. Returns the first that exists,
// else the path resolved against the experiment's folder (whose load error says where it looked).
std::string findPlugin(const std::string& experimentFile, const std::string& path);
// The folders of the plugins that come with posesynth, found from the running executable:
// <its folder>/../plugins (a build folder's build/plugins) and <its folder>/../lib/posesynth/plugins
// (an install prefix).
std::vector<std::string> pluginSearchDirs();

// The plugin files loaded so far, in load order (absolute, normalised).
std::vector<std::string> loadedPlugins();

}  // namespace posesynth::config

// Defines the plugin's entry point around `registerFunction(posesynth::config::PluginRegistrar&)`.
#define POSESYNTH_PLUGIN(registerFunction)                                                                   \
    extern "C" __attribute__((visibility("default"))) uint32_t posesynth_register_plugin(                    \
        uint32_t hostAbiVersion, posesynth_plugin_registry* registry) {                                      \
        if (hostAbiVersion == POSESYNTH_PLUGIN_ABI_VERSION && registry)                                      \
            registerFunction(*static_cast<posesynth::config::PluginRegistrar*>(registry));                   \
        return POSESYNTH_PLUGIN_ABI_VERSION;                                                                 \
    }
