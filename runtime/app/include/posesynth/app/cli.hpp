#pragma once
// The posesynth command line. Exit codes: 0 success, 1 experiment or runtime error, 2 usage error,
// 3 network error (no server there, the server lost for good, a port in use), 4 refused by the
// server (wrong key, protocol version, unknown or taken user, session full).
#include <iosfwd>

namespace posesynth::app {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitNetwork = 3;
inline constexpr int kExitRefused = 4;

int runCli(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
