#pragma once
// Which OpenXR runtime a session asks for, and telling the Khronos loader at start-up.
//
// The loader reads XR_RUNTIME_JSON at xrCreateInstance; on desktop Linux nothing else can tell it
// which runtime to load. The environment is changed only at start-up, before any thread exists:
// runCli works out, right after parsing, the runtime the parsed command will ask for
// (startupRuntimeSetting) and hands it to main(), which sets XR_RUNTIME_JSON once. The session
// asks for the same runtime (wantedRuntime) and only checks that the loader will load it
// (xr::requireRuntime): a clear error when the environment names another one.
#include <string>

namespace posesynth::app {

struct RuntimeWish {
    enum class From { Loader = 0, CommandLine = 1, Experiment = 2, Headless = 3 };
    std::string nameOrPath;  // empty: whatever the loader loads (XR_RUNTIME_JSON / active_runtime.json)
    From from = From::Loader;
};

// In this order: the command line's --runtime, the experiment's [xr] runtime, "sim" for a
// headless run, else the loader's own choice.
RuntimeWish wantedRuntime(const std::string& commandLine, const std::string& experimentRuntime, bool headless);

// Start-up: the value XR_RUNTIME_JSON takes for a command with these options (the experiment
// file's [xr] runtime is read from the file, nothing else of it); empty when the loader's own
// choice stands, or when the runtime asked for is not found (the session then reports that, in
// its own words and after the checks that come first).
std::string startupRuntimeSetting(const std::string& commandLine, const std::string& experimentFile, bool headless);

}  // namespace posesynth::app
