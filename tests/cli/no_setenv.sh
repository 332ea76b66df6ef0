#!/usr/bin/env bash
# The process environment is changed only at start-up, before any thread exists: no
# setenv/putenv/unsetenv/clearenv in non-test code, except posesynth's main()
# (runtime/app/src/main.cpp), which sets XR_RUNTIME_JSON once to the runtime the command line asks
# for (the Khronos loader 1.0.x has no other way to be told; app/cli.hpp, runCli's start-up step).
# Library code only reads the environment (xr::requireRuntime checks the loader's choice), and
# the simulated runtime's settings travel by a registered token (posesynth/xrsim/
# instance_settings.hpp), never by a variable.
# Usage: no_setenv.sh SOURCE_DIR
set -euo pipefail
root=${1:?usage: no_setenv.sh SOURCE_DIR}
cd "$root"
# Every call, also one written as ::setenv or std::setenv.
found=$(grep -rnE '(^|[^[:alnum:]_])(setenv|putenv|unsetenv|clearenv)[[:space:]]*\(' runtime avatars config xr render \
            --include='*.cpp' --include='*.hpp' --include='*.h' --include='*.c' --include='*.cc' |
        grep -vE '^runtime/app/src/main\.cpp:[0-9]+:.*setenv\("XR_RUNTIME_JSON"' || true)
if [[ -n $found ]]; then
    echo "environment changed outside start-up (only runtime/app/src/main.cpp may set XR_RUNTIME_JSON;"
    echo "pass settings explicitly instead):"
    echo "$found"
    exit 1
fi
echo "no setenv/putenv/unsetenv/clearenv outside tests (main()'s XR_RUNTIME_JSON at start-up excepted)"
