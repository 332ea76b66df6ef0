#!/usr/bin/env bash
# Proves that scripts/check-sizes.sh catches what it claims to: a clean scratch tree passes; a long
# function, a long file and a stale allow-list entry each make it fail and name the place; a listed
# exception passes. Usage: size_check_selftest.sh CHECK_SCRIPT SCRATCH_DIR
set -euo pipefail
check=$1
work=$2
failures=0

function_of() {  # function_of NAME BODY_LINES: a C++ function whose body has that many lines
    echo "int $1() {"
    for ((i = 0; i < $2; i++)); do echo "    int v$i = $i; (void)v$i;"; done
    echo "    return 0;"
    echo "}"
}
fresh_tree() {
    rm -rf "$work"
    mkdir -p "$work/runtime/core/src" "$work/scripts"
    function_of shortOne 20 >"$work/runtime/core/src/a.cpp"
    : >"$work/scripts/size-allowlist.txt"
}
expect() {  # expect WHAT pass|fail [TEXT]: runs the check on the tree
    local what=$1 want=$2 text=${3:-} out rc=0
    out=$(bash "$check" "$work" 2>&1) || rc=$?
    if [[ $want == pass && $rc -ne 0 ]] || [[ $want == fail && $rc -eq 0 ]]; then
        echo "FAIL: $what: exit $rc"; echo "$out"; failures=$((failures + 1))
    elif [[ -n $text && $out != *"$text"* ]]; then
        echo "FAIL: $what: output lacks '$text'"; echo "$out"; failures=$((failures + 1))
    else
        echo "ok: $what"
    fi
}

fresh_tree
expect "clean tree" pass
function_of longOne 125 >>"$work/runtime/core/src/a.cpp"
expect "a 128-line function" fail "runtime/core/src/a.cpp:24: function longOne is 128 lines"
echo "function runtime/core/src/a.cpp longOne generated table, kept whole on purpose" >"$work/scripts/size-allowlist.txt"
expect "a listed long function" pass

fresh_tree
for ((i = 0; i < 801; i++)); do echo "// line $i"; done >"$work/runtime/core/src/b.cpp"
expect "an 801-line file" fail "runtime/core/src/b.cpp:1: file is 801 lines"

fresh_tree
echo "file runtime/core/src/a.cpp was long once" >"$work/scripts/size-allowlist.txt"
expect "a stale allow-list entry" fail "stale entry: runtime/core/src/a.cpp"

if ((failures > 0)); then echo "size_check_selftest: $failures failure(s)"; exit 1; fi
echo "size_check_selftest: all cases behave"
