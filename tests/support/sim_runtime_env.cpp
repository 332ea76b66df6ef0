// For test binaries that run `posesynth run --headless` sessions in-process, without posesynth's
// main() whose start-up step would set it (app/cli.hpp): the loader loads the built simulated
// runtime. Set during static initialisation, before main() and before any thread exists.
#include <cstdlib>

namespace {
[[maybe_unused]] const bool kSimRuntimeSet = [] {
    return ::setenv("XR_RUNTIME_JSON", POSESYNTH_SIM_MANIFEST_PATH, 1) == 0;
}();
}  // namespace
