#!/usr/bin/env bash
# Runs the default experiment, two scripted users in 70/30 co-embodiment, with no headset:
# evaluates its converter graph for 5 s of experiment time at 90 Hz and writes every Pose to CSV.
# Extra arguments go to `posesynth evaluate` (e.g. --seconds 10 --poses fused).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j"${JOBS:-2}" --target posesynth
./build/bin/posesynth evaluate config/experiments/coembodiment_weighted.toml --csv out/coembodiment_weighted.csv "$@"
