#!/usr/bin/env bash
# Plants each kind of violation no_setenv.sh must catch in a scratch tree and checks that it does:
# the run-time setenv("XR_RUNTIME_JSON") library code had (xr/src/runtimes.cpp, issue 17), a
# ::unsetenv in the app, a putenv in the simulated runtime; and that main()'s start-up line passes.
# Usage: no_setenv_selftest.sh CHECK_SCRIPT SCRATCH_DIR
set -euo pipefail
check=${1:?usage: no_setenv_selftest.sh CHECK_SCRIPT SCRATCH_DIR}
scratch=${2:?usage: no_setenv_selftest.sh CHECK_SCRIPT SCRATCH_DIR}
rm -rf "$scratch"
plant() {  # FILE LINE: a tree with main()'s line and one planted line; the check must fail on it
    rm -rf "$scratch/tree"
    mkdir -p "$scratch/tree"/{runtime/app/src,avatars,config,xr/src,xr/sim/src,render}
    echo '        if (!m.empty()) ::setenv("XR_RUNTIME_JSON", m.c_str(), 1);' >"$scratch/tree/runtime/app/src/main.cpp"
    [[ -z $1 ]] && return 0
    echo "$2" >"$scratch/tree/$1"
}
plant "" ""
bash "$check" "$scratch/tree" >/dev/null || { echo "FAIL: main()'s start-up line was reported"; exit 1; }
fails=0
while IFS='|' read -r file line; do
    plant "$file" "$line"
    if out=$(bash "$check" "$scratch/tree" 2>&1); then
        echo "FAIL: not caught: $file: $line"
        fails=1
    elif ! grep -qF "$file" <<<"$out"; then
        echo "FAIL: caught, but the report does not name $file: $out"
        fails=1
    fi
done <<'PLANTS'
xr/src/runtimes.cpp|    if (::setenv("XR_RUNTIME_JSON", value.c_str(), 1) != 0)
runtime/app/src/run.cpp|    ::unsetenv("POSESYNTH_SIM_MOTION");
xr/sim/src/instance.cpp|    std::putenv(text);
runtime/app/src/main.cpp|    setenv("POSESYNTH_SIM_FIXED_STEP", "1", 1);
PLANTS
rm -rf "$scratch"
[[ $fails == 0 ]] && echo "no_setenv.sh catches every planted violation"
exit $fails
