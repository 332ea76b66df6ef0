#pragma once
// Converter plugins: shared libraries that add converter types, and rig source kinds, without
// rebuilding PoseSynth (paper §3.1: users write their own converters). An experiment file names
// them in `[plugins] paths = [...]`, or the command line with `--plugin PATH`.
//
// A plugin has one entry point, written with POSESYNTH_PLUGIN:
//
//     void registerTypes(posesynth::config::PluginRegistrar& r) {
//         r.add<MyMapper>("what it does", makeMyMapper);
//         r.addRigSource({"my_tracker", "what drives the user's rig", {"its_key"}}, makeMyTracker, checkMyTracker);
//     }
//     POSESYNTH_PLUGIN(registerTypes)
//
// `[plugins]` is read before `[users]`, so a user of the same file may name a kind its plugin adds.
//
// The host calls it with its plugin ABI version; the macro registers only when the plugin was
// built for that version and always answers with the version it was built for, so the host
// reports a mismatch instead of calling into code built against other class layouts. A plugin
// is built against these headers and links none of PoseSynth's libraries: the symbols it uses
// (core, config) come from the executable that loads it (docs/converters.md, "Plugins").

#include "posesynth/config/experiment.hpp"
#include "posesynth/config/rig_source_kinds.hpp"
#include "posesynth/core/rig_source.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

// Bump when a type a plugin uses (Converter, ConverterSpec, the registry's Entry, Pose, Rig,
// RigSource, UserSpec, PluginRigSourceContext, ...) changes its layout or virtual functions.
// 4: rig source kinds (PluginRegistrar::addRigSource).
// 5: RigSourceKind::offline, a rig source kind's key check (PluginRigSourceCheck),
//    UserSpec::sourceOptionsWhere.
#define POSESYNTH_PLUGIN_ABI_VERSION 5u

extern "C" {
// The registry handle a plugin's entry point receives; it is a posesynth::config::PluginRegistrar.
struct posesynth_plugin_registry {};
// The entry point's type. Returns the plugin ABI version the plugin was built for.
using posesynth_register_plugin_fn = uint32_t (*)(uint32_t hostAbiVersion, posesynth_plugin_registry* registry);
}

namespace posesynth::config {

inline constexpr uint32_t kPluginAbiVersion = POSESYNTH_PLUGIN_ABI_VERSION;
inline constexpr const char* kPluginEntryPoint = "posesynth_register_plugin";

// What a plugin's rig source factory is given besides the user. No OpenXR: a plugin's source
// makes the rig from its own data (a plugin links none of PoseSynth's libraries).
struct PluginRigSourceContext {
    const Experiment* experiment = nullptr;  // the experiment the user is in (its file, rate, graph)
};
// Makes the source of one user whose `source` names the kind. The user's own keys (the kind's
// RigSourceKind::keys) are in user.sourceOptions as text; an error (a bad value, naming the key)
// stops the session before its first frame, reported with the experiment file and the user.
using PluginRigSourceFactory = std::function<core::Result<std::unique_ptr<core::RigSource>>(
    const UserSpec& user, const PluginRigSourceContext& context)>;

// One problem with a user's keys of a kind: `key` is one of the kind's keys (the diagnostic is
// put at the line where the user's table writes it), or empty for the user's table as a whole
// (e.g. a key that must be written and is not); `message` says what is wrong and names the key.
struct RigSourceKeyError {
    std::string key;
    std::string message;
};
// Checks a user's keys of the kind (user.sourceOptions) without making the source: what the
// factory would refuse, all of it. Every command's experiment check calls it while the file is
// loaded (posesynth validate, run, evaluate, serve, replay), so a bad value is reported at its
// file, line and key before any session starts. Must be cheap and touch no device. Empty: fine.
using PluginRigSourceCheck = std::function<std::vector<RigSourceKeyError>(const UserSpec& user)>;

// A rig source kind a loaded plugin added, with its factory and key check.
struct PluginRigSource {
    RigSourceKind kind;
    PluginRigSourceFactory factory;
    PluginRigSourceCheck check;  // may be empty: the keys are then checked by the factory alone
    std::string origin;          // the plugin file
};

// Collects the types and rig source kinds one plugin registers. Nothing reaches the registries
// unless the whole plugin loads: right ABI, every name free.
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

    // A rig source kind: experiment files may then write source = "kind.name" in [users.NAME],
    // with the kind's own keys (kind.keys) beside it. False (and the load fails, naming it) for an
    // empty name or factory, a key the loader reads itself ("source", "clip", ...), or a kind
    // taken (a built-in kind, the app's, another plugin's) or registered twice by this plugin.
    // kind.offline (default false) is the plugin's promise that its source needs nothing live
    // (its rig depends on the sample request and the user's keys only): evaluate and offline
    // replays then drive the user with it. `check` (optional) checks a user's keys up front.
    bool addRigSource(RigSourceKind kind, PluginRigSourceFactory factory, PluginRigSourceCheck check);
    // (Out of line, as in ABI 4: a plugin built for another version still loads far enough for
    // its entry point to report that version.)
    bool addRigSource(RigSourceKind kind, PluginRigSourceFactory factory);

private:
    friend class PluginLoader;
    PluginRegistrar(const ConverterRegistry& registry, std::string path)
        : registry_(registry), path_(std::move(path)) {}
    const ConverterRegistry& registry_;
    std::string path_;
    std::vector<ConverterRegistry::Entry> entries_;
    std::vector<PluginRigSource> rigSources_;
    size_t rigSourcesLoadedBefore_ = 0;  // kinds of this file, from an earlier load into another registry
    std::vector<std::string> rejected_;  // one message per refused type or kind
};

// Loads the plugin at `path` (as given: resolve it first) into `registry`; its rig source kinds
// join RigSourceKinds::global() and pluginRigSource(). Errors name the file: not found, not a
// loadable shared library (or a symbol it needs is missing), no entry point, another ABI version,
// a type name or kind already taken, nothing registered. A plugin already loaded from the same
// file into the same registry is not loaded again (into another registry: its converter types
// only, its kinds are there already). Loaded plugins stay loaded for the process's lifetime
// (their converters' and sources' code lives in them).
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

// The rig source kind `kind` a loaded plugin added; null when none did. Plugins load at start-up
// and while experiment files are read (before any session runs); the entries stay valid for the
// process's lifetime.
const PluginRigSource* pluginRigSource(std::string_view kind);

}  // namespace posesynth::config

// Defines the plugin's entry point around `registerFunction(posesynth::config::PluginRegistrar&)`.
#define POSESYNTH_PLUGIN(registerFunction)                                                 \
    extern "C" __attribute__((visibility("default"))) uint32_t posesynth_register_plugin(  \
        uint32_t hostAbiVersion, posesynth_plugin_registry* registry) {                    \
        if (hostAbiVersion == POSESYNTH_PLUGIN_ABI_VERSION && registry)                    \
            registerFunction(*static_cast<posesynth::config::PluginRegistrar*>(registry)); \
        return POSESYNTH_PLUGIN_ABI_VERSION;                                               \
    }
