#!/usr/bin/env bash
# No environment variable is set at run time as a channel between parts of PoseSynth (the
# simulated runtime's settings are named by the instance's engine name, posesynth/xrsim/
# instance_settings.hpp): no setenv/putenv/unsetenv/clearenv in non-test code, except the one
# line that tells the Khronos loader which runtime to load (XR_RUNTIME_JSON: loader 1.0.20 has
# no other way to be told; xr/src/runtimes.cpp, selectRuntime).
# Usage: no_setenv.sh SOURCE_DIR
set -euo pipefail
root=${1:?usage: no_setenv.sh SOURCE_DIR}
cd "$root"
found=$(grep -rnE '\b(setenv|putenv|unsetenv|clearenv)[[:space:]]*\(' runtime avatars config xr render \
            --include='*.cpp' --include='*.hpp' --include='*.h' --include='*.c' |
        grep -vE '^xr/src/runtimes\.cpp:[0-9]+:.*setenv\("XR_RUNTIME_JSON"' || true)
if [[ -n $found ]]; then
    echo "environment changed at run time (pass settings explicitly instead):"
    echo "$found"
    exit 1
fi
echo "no setenv/putenv/unsetenv/clearenv outside tests (XR_RUNTIME_JSON for the loader excepted)"
