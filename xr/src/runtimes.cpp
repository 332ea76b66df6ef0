#include "posesynth/xr/runtimes.hpp"

#include "posesynth/core/file_read.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <set>
#include <sstream>
#include <system_error>

#ifndef POSESYNTH_SIM_MANIFEST_BUILD
#define POSESYNTH_SIM_MANIFEST_BUILD ""
#endif

namespace posesynth::xr {
namespace fs = std::filesystem;

namespace {

std::string envOr(const char* name, const std::string& fallback) {
    const char* v = std::getenv(name);
    return (v != nullptr && *v != '\0') ? std::string(v) : fallback;
}

std::vector<fs::path> splitPathList(const std::string& list) {
    std::vector<fs::path> out;
    std::string item;
    std::istringstream in(list);
    while (std::getline(in, item, ':')) {
        if (!item.empty()) out.emplace_back(item);
    }
    return out;
}

void addUnique(std::vector<fs::path>& list, const fs::path& p) {
    if (std::find(list.begin(), list.end(), p) == list.end()) list.push_back(p);
}

std::string lower(std::string_view s) {
    std::string out(s);
    for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

bool isFile(const fs::path& p) {
    std::error_code ec;
    return fs::is_regular_file(p, ec);
}

// The identity of a file for de-duplication: its canonical path when it exists.
std::string identity(const fs::path& p) {
    std::error_code ec;
    const fs::path c = fs::canonical(p, ec);
    return ec ? p.lexically_normal().string() : c.string();
}

fs::path exeDir() {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    return ec ? fs::path() : exe.parent_path();
}

// A bare library name (no '/') is looked up by dlopen in the linker's directories.
bool bareLibraryExists(const std::string& name) {
    std::vector<fs::path> dirs = splitPathList(envOr("LD_LIBRARY_PATH", ""));
    for (const char* d :
         {"/usr/local/lib", "/usr/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib", "/lib/x86_64-linux-gnu", "/lib"})
        dirs.emplace_back(d);
    for (const fs::path& d : dirs)
        if (isFile(d / name)) return true;
    return false;
}

}  // namespace

RuntimeSearchPaths defaultSearchPaths() {
    RuntimeSearchPaths p;
    const std::string home = envOr("HOME", "");
    const fs::path configHome = envOr("XDG_CONFIG_HOME", home.empty() ? std::string() : home + "/.config");
    const fs::path dataHome = envOr("XDG_DATA_HOME", home.empty() ? std::string() : home + "/.local/share");

    if (!configHome.empty()) addUnique(p.activeRuntimeFiles, configHome / "openxr/1/active_runtime.json");
    for (const fs::path& d : splitPathList(envOr("XDG_CONFIG_DIRS", "/etc/xdg")))
        addUnique(p.activeRuntimeFiles, d / "openxr/1/active_runtime.json");
    addUnique(p.activeRuntimeFiles, "/etc/openxr/1/active_runtime.json");

    std::vector<fs::path> shareDirs;
    if (!dataHome.empty()) addUnique(shareDirs, dataHome);
    for (const fs::path& d : splitPathList(envOr("XDG_DATA_DIRS", "/usr/local/share:/usr/share")))
        addUnique(shareDirs, d);
    addUnique(shareDirs, "/usr/local/share");
    addUnique(shareDirs, "/usr/share");
    for (const fs::path& d : shareDirs) addUnique(p.manifestDirs, d / "openxr/1");

    if (!home.empty()) {
        addUnique(p.steamVrManifests, fs::path(home) / ".steam/steam/steamapps/common/SteamVR/steamxr_linux64.json");
        addUnique(p.steamVrManifests,
                  fs::path(home) / ".local/share/Steam/steamapps/common/SteamVR/steamxr_linux64.json");
        addUnique(p.steamVrManifests, fs::path(home) / ".steam/root/steamapps/common/SteamVR/steamxr_linux64.json");
    }
    for (const fs::path& d : shareDirs) addUnique(p.monadoManifests, d / "openxr/1/openxr_monado.json");
    for (const char* d : {"/usr/lib/x86_64-linux-gnu/monado", "/usr/local/lib/monado", "/usr/lib/monado"})
        addUnique(p.monadoManifests, fs::path(d) / "openxr_monado.json");

    const std::string built = POSESYNTH_SIM_MANIFEST_BUILD;
    if (!built.empty()) addUnique(p.simManifests, built);
    const fs::path exe = exeDir();
    if (!exe.empty()) {
        addUnique(p.simManifests, (exe / "../xr/sim/posesynth_sim.json").lexically_normal());
        addUnique(p.simManifests, (exe / "../share/openxr/1/posesynth_sim.json").lexically_normal());
        addUnique(p.simManifests,
                  (exe / "xr/sim/posesynth_sim.json").lexically_normal());  // executables in the build root
    }
    return p;
}

core::Result<RuntimeInfo> readRuntimeManifest(const fs::path& manifest) {
    const std::string where = manifest.string();
    auto text = core::readFileBounded(manifest, core::kMaxManifestBytes, "runtime manifest");
    if (!text) {
        std::string reason = text.message();
        if (reason.starts_with(where + ": ")) reason.erase(0, where.size() + 2);
        return core::Result<RuntimeInfo>::failure(where + ": cannot open the runtime manifest: " + reason);
    }
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text.value());
    } catch (const nlohmann::json::parse_error& e) {
        // e.byte is the offset; report the line for people reading the file.
        const std::string& t = text.value();
        const size_t upTo = std::min<size_t>(e.byte > 0 ? e.byte - 1 : 0, t.size());
        const long line = 1 + std::count(t.begin(), t.begin() + static_cast<long>(upTo), '\n');
        return core::Result<RuntimeInfo>::failure(where + ":" + std::to_string(line) +
                                                  ": invalid JSON in the runtime manifest (" + e.what() + ")");
    } catch (const nlohmann::json::exception& e) {
        // e.g. a number outside the range of a double (1e999) is out_of_range, not parse_error.
        return core::Result<RuntimeInfo>::failure(where + ": invalid JSON in the runtime manifest (" + e.what() + ")");
    }
    if (!doc.is_object())
        return core::Result<RuntimeInfo>::failure(where + ": the runtime manifest is not a JSON object");
    if (!doc.contains("file_format_version") || !doc["file_format_version"].is_string())
        return core::Result<RuntimeInfo>::failure(where + ": field 'file_format_version' is missing or not a string");
    if (!doc.contains("runtime") || !doc["runtime"].is_object())
        return core::Result<RuntimeInfo>::failure(where + ": field 'runtime' is missing or not an object");
    const nlohmann::json& rt = doc["runtime"];
    if (!rt.contains("library_path") || !rt["library_path"].is_string() ||
        rt["library_path"].get<std::string>().empty())
        return core::Result<RuntimeInfo>::failure(where +
                                                  ": field 'runtime.library_path' is missing, empty or not a string");

    RuntimeInfo info;
    info.manifest = manifest;
    // A symlinked active_runtime.json is named after the file it points to.
    std::error_code ec;
    const fs::path target = fs::canonical(manifest, ec);
    const fs::path stemSource = ec ? manifest : target;
    if (rt.contains("name") && rt["name"].is_string() && !rt["name"].get<std::string>().empty())
        info.name = rt["name"].get<std::string>();
    else
        info.name = stemSource.stem().string();

    const std::string lib = rt["library_path"].get<std::string>();
    if (lib.find('/') == std::string::npos) {
        info.library = lib;
        info.libraryExists = bareLibraryExists(lib);
    } else {
        const fs::path libPath(lib);
        // The loader resolves relative paths against the manifest's real folder.
        info.library = libPath.is_absolute() ? libPath : (stemSource.parent_path() / libPath).lexically_normal();
        info.libraryExists = isFile(info.library);
    }
    return info;
}

std::optional<fs::path> activeRuntimeManifest(const RuntimeSearchPaths& paths) {
    const std::string env = envOr("XR_RUNTIME_JSON", "");
    if (!env.empty()) return fs::path(env);
    for (const fs::path& f : paths.activeRuntimeFiles)
        if (isFile(f)) return f;
    return std::nullopt;
}

std::optional<fs::path> simRuntimeManifest() {
    for (const fs::path& f : defaultSearchPaths().simManifests)
        if (isFile(f)) return f;
    return std::nullopt;
}

std::vector<RuntimeInfo> listRuntimes(const RuntimeSearchPaths& paths) {
    std::vector<RuntimeInfo> out;
    std::set<std::string> seen;
    std::string activeIdentity;

    // `mustExist`: a path the user named (XR_RUNTIME_JSON) is listed with its error even when it
    // is missing or not a file, so that a broken setting does not vanish without a word.
    auto add = [&](const fs::path& manifest, const std::string& origin, bool active, const char* forcedName,
                   bool mustExist = false) {
        if (!mustExist && !isFile(manifest)) return;
        const std::string id = identity(manifest);
        if (seen.count(id) != 0) {
            if (active)
                for (RuntimeInfo& r : out)
                    if (identity(r.manifest) == id) r.active = true;
            return;
        }
        seen.insert(id);
        core::Result<RuntimeInfo> read = readRuntimeManifest(manifest);
        RuntimeInfo info;
        if (read) {
            info = read.value();
        } else {
            info.manifest = manifest;
            info.name = manifest.stem().string();
            info.error = read.message();
        }
        if (forcedName != nullptr) info.name = forcedName;
        info.origin = origin;
        info.active = active;
        out.push_back(std::move(info));
    };

    // The active one first: $XR_RUNTIME_JSON, else the first active_runtime.json in loader order.
    const std::string env = envOr("XR_RUNTIME_JSON", "");
    if (!env.empty()) {
        add(env, "XR_RUNTIME_JSON", true, nullptr, true);
        activeIdentity = identity(env);
    }
    bool activeFileTaken = !env.empty();
    for (const fs::path& f : paths.activeRuntimeFiles) {
        if (!isFile(f)) continue;
        add(f, "active_runtime.json", !activeFileTaken, nullptr);
        if (!activeFileTaken) activeIdentity = identity(f);
        activeFileTaken = true;
    }

    // PoseSynth's simulated runtime: the first candidate that exists is "sim".
    for (const fs::path& f : paths.simManifests) {
        if (!isFile(f)) continue;
        const std::string id = identity(f);
        add(f, "PoseSynth simulated runtime", id == activeIdentity, "sim");
        for (RuntimeInfo& r : out)
            if (identity(r.manifest) == id) r.name = "sim";
        break;
    }
    for (const fs::path& f : paths.steamVrManifests) add(f, "SteamVR", identity(f) == activeIdentity, nullptr);
    for (const fs::path& f : paths.monadoManifests) add(f, "Monado", identity(f) == activeIdentity, nullptr);
    for (const fs::path& dir : paths.manifestDirs) {
        std::error_code ec;
        if (!fs::is_directory(dir, ec)) continue;
        std::vector<fs::path> files;
        // Incremented with an error code: an unreadable entry ends the listing instead of throwing.
        for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
            if (it->path().extension() == ".json" && it->path().filename() != "active_runtime.json")
                files.push_back(it->path());
        std::sort(files.begin(), files.end());
        for (const fs::path& f : files) add(f, "installed", identity(f) == activeIdentity, nullptr);
    }
    // An active_runtime.json copied (not linked) from a manifest without runtime.name would be
    // called "active_runtime": name it after the listed runtime with the same library instead.
    for (RuntimeInfo& r : out) {
        if (!r.active || r.manifest.stem() != "active_runtime" || r.name != "active_runtime" || r.library.empty())
            continue;
        for (const RuntimeInfo& other : out)
            if (&other != &r && other.error.empty() && identity(other.library) == identity(r.library)) {
                r.name = other.name;
                break;
            }
    }
    return out;
}

std::optional<RuntimeInfo> activeRuntime(const RuntimeSearchPaths& paths) {
    for (RuntimeInfo& r : listRuntimes(paths))
        if (r.active) return std::move(r);
    return std::nullopt;
}

core::Result<RuntimeInfo> findRuntime(std::string_view nameOrPath, const RuntimeSearchPaths& paths) {
    const std::vector<RuntimeInfo> all = listRuntimes(paths);
    const std::string wanted = lower(nameOrPath);
    for (const RuntimeInfo& r : all)
        if (lower(r.name) == wanted || lower(r.manifest.stem().string()) == wanted) {
            if (!r.error.empty()) return core::Result<RuntimeInfo>::failure(r.error);
            return r;
        }
    const fs::path asPath{std::string(nameOrPath)};
    if (nameOrPath.find('/') != std::string_view::npos || asPath.extension() == ".json") {
        if (!isFile(asPath))
            return core::Result<RuntimeInfo>::failure("runtime manifest '" + asPath.string() + "' does not exist");
        // A path to a manifest the list knows: the same runtime, under the same name (e.g. the
        // build tree's posesynth_sim.json is "sim", with everything the app does for it).
        for (const RuntimeInfo& r : all)
            if (r.error.empty() && identity(r.manifest) == identity(asPath)) {
                RuntimeInfo same = r;
                same.manifest = asPath;
                same.origin = "given path";
                return same;
            }
        core::Result<RuntimeInfo> read = readRuntimeManifest(asPath);
        if (read) read->origin = "given path";
        return read;
    }
    std::string known;
    for (const RuntimeInfo& r : all) {
        if (!known.empty()) known += ", ";
        known += r.name;
    }
    return core::Result<RuntimeInfo>::failure(
        "unknown OpenXR runtime '" + std::string(nameOrPath) + "'; known runtimes: " +
        (known.empty() ? std::string("none found") : known) + " (or give the path of a runtime manifest .json)");
}

std::string loaderSetting(const RuntimeInfo& runtime) {
    std::error_code ec;
    const fs::path absolute = fs::absolute(runtime.manifest, ec);
    return ec ? runtime.manifest.string() : absolute.string();
}

core::Status checkLoaderLoads(const RuntimeInfo& runtime) {
    // Only read: the environment is the program's start-up's to set (main(), before any thread).
    const std::string env = envOr("XR_RUNTIME_JSON", "");
    const std::optional<fs::path> active = activeRuntimeManifest();
    bool same = active && identity(*active) == identity(runtime.manifest);
    if (active && !same && !runtime.library.empty()) {
        // An active_runtime.json copied from the runtime's manifest loads the same library.
        core::Result<RuntimeInfo> loads = readRuntimeManifest(*active);
        same = loads && identity(loads->library) == identity(runtime.library);
    }
    if (same) return core::Status::ok();
    const std::string loads = !active
                                  ? std::string("no runtime (none is configured)")
                                  : active->string() + (env.empty() ? " (active_runtime.json)" : " (XR_RUNTIME_JSON)");
    return core::Status::error("runtime '" + runtime.name + "' (" + runtime.manifest.string() +
                               ") was asked for, but the OpenXR loader of this process will load " + loads +
                               ": the runtime is chosen once, at start-up (posesynth sets XR_RUNTIME_JSON from the "
                               "command line's --runtime, the experiment's [xr] runtime or --headless before anything "
                               "else runs; a program of your own sets XR_RUNTIME_JSON=" +
                               loaderSetting(runtime) + " before it starts any thread)");
}

core::Result<RuntimeInfo> requireRuntime(std::string_view nameOrPath) {
    if (nameOrPath.empty()) {
        RuntimeInfo keep;
        keep.name = "(loader default)";
        if (auto active = activeRuntimeManifest()) {
            if (auto read = readRuntimeManifest(*active)) keep = read.value();
            keep.manifest = *active;
        }
        keep.active = true;
        return keep;
    }
    core::Result<RuntimeInfo> found = findRuntime(nameOrPath);
    if (!found) return found;
    if (const core::Status loads = checkLoaderLoads(found.value()); !loads)
        return core::Result<RuntimeInfo>::failure(loads.message());
    found->active = true;
    return found;
}

std::string formatRuntimeList(const std::vector<RuntimeInfo>& runtimes) {
    std::ostringstream out;
    if (runtimes.empty()) out << "no OpenXR runtime found\n";
    for (const RuntimeInfo& r : runtimes) {
        out << (r.active ? "* " : "  ") << r.name << "\n      manifest: " << r.manifest.string() << " (" << r.origin
            << ")\n";
        if (!r.error.empty())
            out << "      error: " << r.error << "\n";
        else
            out << "      library:  " << r.library.string() << (r.libraryExists ? "" : "  [missing]") << "\n";
    }
    return out.str();
}

}  // namespace posesynth::xr
