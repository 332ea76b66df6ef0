#!/usr/bin/env bash
# Proves that scripts/check-module-rules.sh catches what it claims to: a clean scratch tree passes,
# then each planted violation alone makes it fail and name the file and line.
# Usage: module_rules_selftest.sh CHECK_SCRIPT SCRATCH_DIR
set -euo pipefail
check=$1
work=$2
rm -rf "$work"
failures=0

plant() {  # plant FILE LINE...: writes the lines to FILE under the scratch tree
    local file=$work/tree/$1
    shift
    mkdir -p "$(dirname "$file")"
    printf '%s\n' "$@" >"$file"
}

make_clean_tree() {
    plant runtime/core/include/posesynth/core/pose.hpp '#pragma once' '#include <vector>' '#include <glm/vec3.hpp>'
    plant runtime/core/src/pose.cpp '#include "posesynth/core/pose.hpp"' '#include "detail.hpp"' '#  include <cmath>'
    plant runtime/core/src/detail.hpp '#pragma once'
    plant runtime/ik/src/solver.cpp '#include "posesynth/core/pose.hpp"'
    plant config/src/experiment.cpp '#include <toml++/toml.hpp>' '#include "posesynth/ik/ik_mapper.hpp"'
    plant xr/src/context.cpp '#include <openxr/openxr.h>' '#include <vulkan/vulkan.h>'
    plant render/src/renderer.cpp '#include <vulkan/vulkan.h>' '#include <GLFW/glfw3.h>' '#include "posesynth/avatars/model.hpp"'
    plant runtime/app/src/run.cpp '#include <openxr/openxr.h>' '#include "posesynth/xr/context.hpp"' '#include "posesynth/render/renderer.hpp"'
    plant tests/xr/test_sim.cpp '#include <openxr/openxr.h>' '#include "motion.hpp"'
    plant xr/sim/src/motion.hpp '#pragma once'
    plant xr/sim/src/motion.cpp '#include "motion.hpp"'
    plant avatars/src/gltf_detail.hpp '#pragma once'
}

# Built once, copied for each case.
make_clean_tree
mv "$work/tree" "$work/clean"
clean_tree() {
    rm -rf "$work/tree"
    cp -r "$work/clean" "$work/tree"
}

# expect_violation NAME FILE LINE TEXT...: plants FILE (replacing it) into a clean tree and expects
# the check to fail, naming FILE:LINE.
expect_violation() {
    local what=$1 file=$2 line=$3
    shift 3
    clean_tree
    plant "$file" "$@"
    local out rc=0
    out=$("$check" "$work/tree" 2>&1) || rc=$?
    if [[ $rc -eq 0 ]]; then
        echo "FAIL: $what: the check passed"
        failures=$((failures + 1))
    elif [[ $out != *"$file:$line:"* ]]; then
        echo "FAIL: $what: the output does not name $file:$line:"
        echo "$out"
        failures=$((failures + 1))
    else
        echo "ok: $what -> $(grep -F "$file:$line:" <<<"$out" | head -1)"
    fi
}

clean_tree
if ! out=$("$check" "$work/tree" 2>&1); then
    echo "FAIL: the clean tree does not pass:"
    echo "$out"
    failures=$((failures + 1))
else
    echo "ok: the clean tree passes"
fi

expect_violation "core includes a third-party header" runtime/core/src/pose.cpp 2 \
    '#include <vector>' '#include <toml++/toml.hpp>'
expect_violation "core includes a module above it" runtime/core/include/posesynth/core/pose.hpp 3 \
    '#pragma once' '#include <vector>' '#include "posesynth/ik/solver.hpp"'
expect_violation "core includes an unknown quoted header" runtime/core/src/pose.cpp 1 '#include "nothere.hpp"'
expect_violation "core includes a POSIX header" runtime/core/src/pose.cpp 1 '#include <unistd.h>'
expect_violation "OpenXR in config" config/src/experiment.cpp 2 '#include <string>' '#include <openxr/openxr.h>'
expect_violation "OpenXR in render" render/src/renderer.cpp 1 '#include "openxr/openxr_platform.h"'
expect_violation "Vulkan in avatars" avatars/src/model.cpp 1 '#include <vulkan/vulkan_core.h>'
expect_violation "GLFW in ik" runtime/ik/src/solver.cpp 1 '#include <GLFW/glfw3.h>'
expect_violation "OpenXR in a core unit test" tests/unit/core/test_pose.cpp 1 '#include <openxr/openxr.h>'
expect_violation "render includes config (sideways)" render/src/renderer.cpp 1 '#include "posesynth/config/experiment.hpp"'
expect_violation "net includes config" runtime/net/src/server.cpp 1 '#include "posesynth/config/experiment.hpp"'
expect_violation "xr includes render" xr/src/context.cpp 2 '#include <openxr/openxr.h>' '#include "posesynth/render/renderer.hpp"'
expect_violation "tomlread includes config (upward)" config/tomlread/src/reader.cpp 1 '#include "posesynth/config/experiment.hpp"'
expect_violation "xr/sim includes config (sideways)" xr/sim/src/motion.cpp 1 '#include "posesynth/config/experiment.hpp"'
expect_violation "app includes a private header of xr/sim" runtime/app/src/check.cpp 2 \
    '#include "posesynth/xr/context.hpp"' '#include "motion.hpp"'
expect_violation "app reaches into xr/sim/src by a relative path" runtime/app/src/check.cpp 1 \
    '#include "../../../xr/sim/src/motion.hpp"'
expect_violation "render includes a private header of avatars" render/src/renderer.cpp 1 '#include "gltf_detail.hpp"'

if ((failures > 0)); then
    echo "module_rules_selftest: $failures failure(s)"
    exit 1
fi
echo "module_rules_selftest: all planted violations caught"
