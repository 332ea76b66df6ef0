#!/usr/bin/env bash
# Runs the default experiment -- two simulated users in 70/30 co-embodiment -- end to end with no
# headset: PoseSynth's simulated OpenXR runtime (loaded by the Khronos loader, replaying a
# motion-capture clip as user A's headset and controllers), Vulkan on lavapipe. Writes PNG frames
# of both eyes and a spectator view to out/frames, every Pose to out/poses.csv, and the run
# summary to out/summary.json. Extra arguments go to `posesynth run` (e.g. --seconds 10, --window).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build -j"${JOBS:-2}" --target posesynth posesynth_xr_sim
length=(--seconds 5)
for arg in "$@"; do
  case "$arg" in --seconds|--seconds=*|--frames|--frames=*) length=() ;; esac
done
./build/bin/posesynth run config/experiments/coembodiment_weighted.toml --headless "${length[@]}" \
  --capture out/frames --summary out/summary.json --record out/poses.csv "$@"
