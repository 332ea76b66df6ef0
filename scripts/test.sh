#!/usr/bin/env bash
# Runs every test: setup, configure (warnings are errors), build with -j2, ctest; then the unit
# tests again in an AddressSanitizer + UndefinedBehaviorSanitizer build (all but label "gpu").
#   scripts/test.sh            both builds
#   SKIP_SANITIZE=1 scripts/test.sh   only the normal build
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
jobs=${JOBS:-2}

bash scripts/setup.sh

echo "== build (RelWithDebInfo, -Werror) =="
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPOSESYNTH_WERROR=ON >/dev/null
cmake --build build -j"$jobs"
echo "== tests =="
ctest --test-dir build --output-on-failure -j"$jobs"

if [[ -z ${SKIP_SANITIZE:-} ]]; then
  echo "== build (ASan + UBSan, unit tests) =="
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DPOSESYNTH_WERROR=ON -DPOSESYNTH_SANITIZE=ON \
        -DPOSESYNTH_BENCHMARKS=OFF >/dev/null
  cmake --build build-asan -j"$jobs"
  # Tests labelled "gpu" (Vulkan on lavapipe, the OpenXR loader) run in the normal build only:
  # Mesa and the loaders keep allocations alive at exit, which LeakSanitizer would report.
  echo "== tests under ASan + UBSan (all but label gpu) =="
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs" -LE gpu
fi
