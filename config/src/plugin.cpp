// Loading converter plugins (plugin.hpp): dlopen, the entry point, the ABI check, and an
// all-or-nothing commit of the plugin's types into the registry and of its rig source kinds.
#include "posesynth/config/plugin.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <mutex>
#include <system_error>
#include <utility>

namespace posesynth::config {

namespace {

struct Loaded {
    std::mutex mutex;
    std::vector<std::pair<const ConverterRegistry*, std::string>> plugins;  // (into, file)
    std::vector<std::unique_ptr<PluginRigSource>> rigSources;               // never removed: stable
};

Loaded& loaded() {
    static Loaded* l = new Loaded();  // never destroyed: plugins stay loaded until the process ends
    return *l;
}

std::string takenBy(const ConverterRegistry::Entry& e) {
    return e.origin.empty() ? "a built-in type" : "plugin " + e.origin;
}

// Under Loaded::mutex.
const PluginRigSource* findRigSource(const Loaded& l, std::string_view kind) {
    for (const auto& r : l.rigSources)
        if (r->kind.name == kind) return r.get();
    return nullptr;
}

}  // namespace

std::vector<std::string> pluginSearchDirs() {
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec || exe.empty()) return {};
    const std::filesystem::path prefix = exe.parent_path().parent_path();
    return {(prefix / "plugins").string(), (prefix / "lib" / "posesynth" / "plugins").string()};
}

std::string findPlugin(const std::string& experimentFile, const std::string& path) {
    std::filesystem::path p(path);
    if (!p.is_absolute()) p = (std::filesystem::path(experimentFile).parent_path() / p).lexically_normal();
    std::error_code ec;
    if (std::filesystem::exists(p, ec) || std::filesystem::path(path).has_parent_path()) return p.string();
    for (const std::string& dir : pluginSearchDirs()) {
        const std::filesystem::path candidate = std::filesystem::path(dir) / path;
        if (std::filesystem::is_regular_file(candidate, ec)) return candidate.lexically_normal().string();
    }
    return p.string();
}

bool PluginRegistrar::add(ConverterRegistry::Entry entry) {
    if (entry.type.empty()) {
        rejected_.push_back("registers a converter type with an empty name");
        return false;
    }
    if (!entry.factory) {
        rejected_.push_back("registers converter type '" + entry.type + "' without a factory");
        return false;
    }
    if (const auto* existing = registry_.find(entry.type)) {
        rejected_.push_back("registers converter type '" + entry.type + "', a name already taken by " +
                            takenBy(*existing));
        return false;
    }
    for (const auto& e : entries_)
        if (e.type == entry.type) {
            rejected_.push_back("registers converter type '" + entry.type + "' twice");
            return false;
        }
    entry.origin = path_;
    entries_.push_back(std::move(entry));
    return true;
}

// Called from a plugin's entry point, while PluginLoader::load holds Loaded::mutex.
bool PluginRegistrar::addRigSource(RigSourceKind kind, PluginRigSourceFactory factory, PluginRigSourceCheck check) {
    const std::string what = "rig source kind '" + kind.name + "'";
    if (kind.name.empty()) {
        rejected_.push_back("registers a rig source kind with an empty name");
        return false;
    }
    if (!factory) {
        rejected_.push_back("registers " + what + " without a factory");
        return false;
    }
    for (const std::string& key : kind.keys)
        if (key.empty() || key == "source") {
            rejected_.push_back("registers " + what + " with the key '" + key +
                                "' (a kind's keys are its own fields of [users.NAME], beside source = \"" + kind.name +
                                "\")");
            return false;
        }
    for (const auto& r : rigSources_)
        if (r.kind.name == kind.name) {
            rejected_.push_back("registers " + what + " twice");
            return false;
        }
    if (const PluginRigSource* existing = findRigSource(loaded(), kind.name)) {
        if (existing->origin != path_) {
            rejected_.push_back("registers " + what + ", a name already taken by plugin " + existing->origin);
            return false;
        }
        ++rigSourcesLoadedBefore_;  // this file, loaded before (into another converter registry)
        return true;
    }
    if (RigSourceKinds::global().find(kind.name)) {
        rejected_.push_back("registers " + what + ", a name already taken by a built-in rig source kind");
        return false;
    }
    rigSources_.push_back({std::move(kind), std::move(factory), std::move(check), path_});
    return true;
}

bool PluginRegistrar::addRigSource(RigSourceKind kind, PluginRigSourceFactory factory) {
    return addRigSource(std::move(kind), std::move(factory), PluginRigSourceCheck{});
}

class PluginLoader {
public:
    static core::Status load(const std::string& given, ConverterRegistry& registry) {
        auto fail = [&](const std::string& file, const std::string& why) {
            return core::Status::error("plugin " + file + ": " + why);
        };
        std::error_code ec;
        const std::filesystem::path p(given);
        if (given.empty()) return core::Status::error("plugin path is empty");
        if (!std::filesystem::exists(p, ec)) return fail(given, "file not found");
        if (!std::filesystem::is_regular_file(p, ec)) return fail(given, "not a file");
        std::filesystem::path canonical = std::filesystem::canonical(p, ec);
        if (ec) canonical = std::filesystem::absolute(p).lexically_normal();
        const std::string file = canonical.string();

        Loaded& l = loaded();
        std::lock_guard lock(l.mutex);
        for (const auto& [into, done] : l.plugins)
            if (into == &registry && done == file) return core::Status::ok();

        // RTLD_NOW: a symbol the plugin needs and this program lacks is an error here, not a
        // crash at the first frame. The handle is never closed (see loadPlugin).
        void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (!handle) {
            const char* why = dlerror();
            return fail(file, std::string("cannot be loaded as a shared library: ") + (why ? why : "unknown error"));
        }
        dlerror();
        void* symbol = dlsym(handle, kPluginEntryPoint);
        if (!symbol)
            return fail(file, std::string("has no entry point '") + kPluginEntryPoint +
                                  "' (define it with POSESYNTH_PLUGIN; docs/converters.md, \"Plugins\")");
        const auto entryPoint = reinterpret_cast<posesynth_register_plugin_fn>(symbol);

        PluginRegistrar registrar(registry, file);
        const uint32_t pluginAbi = entryPoint(kPluginAbiVersion, &registrar);
        if (pluginAbi != kPluginAbiVersion)
            return fail(file, "was built for plugin ABI version " + std::to_string(pluginAbi) +
                                  "; this PoseSynth loads version " + std::to_string(kPluginAbiVersion) +
                                  " (rebuild the plugin against this PoseSynth's headers)");
        if (!registrar.rejected_.empty()) {
            std::string all;
            for (const std::string& r : registrar.rejected_) all += (all.empty() ? "" : "; ") + r;
            return fail(file, all + " (nothing from this plugin was registered)");
        }
        if (registrar.entries_.empty() && registrar.rigSources_.empty() && registrar.rigSourcesLoadedBefore_ == 0)
            return fail(file, "registers no converter type and no rig source kind");
        for (auto& e : registrar.entries_) registry.add(std::move(e));
        for (PluginRigSource& r : registrar.rigSources_) {
            RigSourceKinds::global().add(r.kind);
            l.rigSources.push_back(std::make_unique<PluginRigSource>(std::move(r)));
        }
        l.plugins.emplace_back(&registry, file);
        return core::Status::ok();
    }
};

core::Status loadPlugin(const std::string& path, ConverterRegistry& registry) {
    return PluginLoader::load(path, registry);
}

const PluginRigSource* pluginRigSource(std::string_view kind) {
    Loaded& l = loaded();
    std::lock_guard lock(l.mutex);
    return findRigSource(l, kind);
}

std::vector<std::string> loadedPlugins() {
    Loaded& l = loaded();
    std::lock_guard lock(l.mutex);
    std::vector<std::string> out;
    for (const auto& [into, file] : l.plugins)
        if (std::find(out.begin(), out.end(), file) == out.end()) out.push_back(file);
    return out;
}

}  // namespace posesynth::config
