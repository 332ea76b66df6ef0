#pragma once
// Which OpenXR runtime the Khronos loader will use, and choosing another one.
//
// The loader (Linux) takes the runtime from $XR_RUNTIME_JSON if set, else from the first
// active_runtime.json in $XDG_CONFIG_HOME/openxr/1 (default ~/.config/openxr/1), then each
// $XDG_CONFIG_DIRS entry (default /etc/xdg) + /openxr/1, then /etc/openxr/1. listRuntimes() reports
// that one plus every other manifest it can find (installed manifests in the share directories,
// SteamVR's and Monado's usual places, and PoseSynth's own simulated runtime "sim", which is found
// in the build tree or next to the executable without being installed). No OpenXR types here.

#include "posesynth/core/result.hpp"

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace posesynth::xr {

struct RuntimeInfo {
    std::string name;                // runtime.name from the manifest, else the file stem; "sim" for ours
    std::filesystem::path manifest;  // the manifest file as found (may be a symlink)
    std::filesystem::path library;   // runtime.library_path resolved against the manifest's folder
    bool active = false;             // the loader would pick it (XR_RUNTIME_JSON or active_runtime.json)
    bool libraryExists = false;      // the library file is there (bare names: found in the linker's dirs)
    std::string origin;              // where it was found: "XR_RUNTIME_JSON", "active_runtime.json",
                                     // "installed", "SteamVR", "Monado", "PoseSynth build tree", ...
    std::string error;               // non-empty: the manifest could not be read (names the file)
};

// Every directory the discovery looks in, derived from the environment (HOME, XDG_*). Exposed so
// the search is testable and so `posesynth runtimes` can print where it looked.
struct RuntimeSearchPaths {
    std::vector<std::filesystem::path> activeRuntimeFiles;  // active_runtime.json candidates, loader order
    std::vector<std::filesystem::path> manifestDirs;        // folders whose *.json are runtime manifests
    std::vector<std::filesystem::path> steamVrManifests;    // steamxr_linux64.json candidates
    std::vector<std::filesystem::path> monadoManifests;     // openxr_monado.json candidates
    std::vector<std::filesystem::path> simManifests;        // PoseSynth's simulated runtime candidates
};
RuntimeSearchPaths defaultSearchPaths();

// Reads one manifest (file_format_version, runtime.library_path, optional runtime.name). Errors
// name the file and the field.
core::Result<RuntimeInfo> readRuntimeManifest(const std::filesystem::path& manifest);

// Every runtime found, the active one first if any; duplicates (one file reached through several
// paths or symlinks) appear once. Manifests that fail to parse are listed with `error` set.
std::vector<RuntimeInfo> listRuntimes(const RuntimeSearchPaths& paths);
inline std::vector<RuntimeInfo> listRuntimes() {
    return listRuntimes(defaultSearchPaths());
}

// The manifest the loader will use now ($XR_RUNTIME_JSON, else the first active_runtime.json).
std::optional<std::filesystem::path> activeRuntimeManifest(const RuntimeSearchPaths& paths);
inline std::optional<std::filesystem::path> activeRuntimeManifest() {
    return activeRuntimeManifest(defaultSearchPaths());
}

// The runtime the loader will use now, as listRuntimes() lists it (the same name `posesynth
// runtimes` prints: the manifest's runtime.name, "sim" for ours, ...); nullopt when none is configured.
std::optional<RuntimeInfo> activeRuntime(const RuntimeSearchPaths& paths);
inline std::optional<RuntimeInfo> activeRuntime() {
    return activeRuntime(defaultSearchPaths());
}

// The simulated runtime's manifest, if one is found (build tree first, then next to the executable).
std::optional<std::filesystem::path> simRuntimeManifest();

// A runtime by name (case-insensitive: "sim", "SteamVR", "Monado", a manifest's runtime.name or
// file stem) or by the path of a manifest file. The error lists the known names.
core::Result<RuntimeInfo> findRuntime(std::string_view nameOrPath, const RuntimeSearchPaths& paths);
inline core::Result<RuntimeInfo> findRuntime(std::string_view nameOrPath) {
    return findRuntime(nameOrPath, defaultSearchPaths());
}

// The runtime the loader reads at xrCreateInstance is named by XR_RUNTIME_JSON (Debian 12's
// loader 1.0.x has no other way to be told on desktop Linux). The process environment is changed
// only at start-up, before any thread exists: posesynth's main() sets XR_RUNTIME_JSON once, to
// loaderSetting() of the runtime the command line asks for (app/cli.hpp, runCli's start-up step).
// Library code reads it and checks, never sets it.

// The value XR_RUNTIME_JSON must have for the loader to load `runtime`: its manifest, absolute.
std::string loaderSetting(const RuntimeInfo& runtime);

// Whether the loader will load `runtime` ($XR_RUNTIME_JSON, else the first active_runtime.json,
// names its manifest, or a copy of it naming the same library). The error names what it would
// load instead (or that none is configured) and how to choose at start-up.
core::Status checkLoaderLoads(const RuntimeInfo& runtime);

// findRuntime, then checks that the loader will load that runtime ($XR_RUNTIME_JSON, else the
// first active_runtime.json, names its manifest, or a copy of it naming the same library): when
// it would load another one (or none), an error names both and says how to choose at start-up.
// Call before creating an xr::Context. An empty string: whatever the loader will load.
core::Result<RuntimeInfo> requireRuntime(std::string_view nameOrPath);

// A readable table of runtimes (what `posesynth runtimes` prints).
std::string formatRuntimeList(const std::vector<RuntimeInfo>& runtimes);

}  // namespace posesynth::xr
