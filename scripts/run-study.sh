#!/usr/bin/env bash
# Runs the example co-embodiment study (config/experiments/coembodiment_study.toml) for one
# participant end to end with no headset: the simulated runtime answers the in-headset
# questionnaires with scripted controller input. Writes study-data/sub-ID/ses-1/ (trials.csv,
# answers.csv, events.csv, protocol.json, the session recording). Usage:
#   scripts/run-study.sh [PARTICIPANT] [more `posesynth study` flags, e.g. --resume, --out DIR]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
participant=${1:-1}
shift || true
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j"${JOBS:-2}" --target posesynth posesynth_xr_sim
./build/bin/posesynth validate config/experiments/coembodiment_study.toml
./build/bin/posesynth study config/experiments/coembodiment_study.toml --participant "$participant" --headless "$@"
