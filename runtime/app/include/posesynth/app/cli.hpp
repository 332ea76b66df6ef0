#pragma once
// The posesynth command line. Exit codes: 0 success, 1 experiment or runtime error, 2 usage error,
// 3 network error (no server there, the server lost for good, a port in use), 4 refused by the
// server (wrong key, protocol version, unknown or taken user, session full).
#include <functional>
#include <iosfwd>
#include <string>

namespace posesynth::app {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitNetwork = 3;
inline constexpr int kExitRefused = 4;

// The start-up step, called once by runCli right after the command line is parsed and before
// anything else runs (no plugin loaded, no thread started): `runtimeManifest` is the value
// XR_RUNTIME_JSON must take for the Khronos loader to load the runtime the command asks for
// (--runtime, the experiment's [xr] runtime, "sim" when headless; runtime_choice.hpp), empty when
// the loader's own choice stands. posesynth's main() sets the variable there: the only place the
// process environment is changed. Without a start-up step (tests driving runCli in-process) the
// environment is left as it is, and a session whose runtime it does not name fails with a clear
// error.
using StartupFn = std::function<void(const std::string& runtimeManifest)>;

int runCli(int argc, const char* const* argv, std::ostream& out, std::ostream& err, const StartupFn& startup = {});

}  // namespace posesynth::app
