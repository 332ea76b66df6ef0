#pragma once
// The posesynth command line. Exit codes: 0 success, 1 experiment or runtime error, 2 usage error.
#include <iosfwd>

namespace posesynth::app {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

int runCli(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace posesynth::app
