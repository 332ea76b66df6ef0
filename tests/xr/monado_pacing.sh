#!/usr/bin/env bash
# `posesynth run` in real time on a real Monado (monado-service + its IPC client): a report of
# pose-to-display (predicted display time − bind sampling, on the host clock) against half the
# display period, beside the frame's own work (CPU stages + `gpu`), as a benchmark-style line.
# Monado wakes the app from xrWaitFrame just in time from the frame times it measures, so the
# report shows how much of pose-to-display is the frame's own work and how much the runtime keeps
# for itself (xr/README.md, "Monado's pacing (measured)").
#
# It asserts what does not depend on the machine's speed: the run ends by itself (exit 0, exit
# reason "seconds"), every frame has a predicted display time on the host clock that goes forward,
# and pose-to-display and `gpu` are measured (Monado offers XR_KHR_convert_timespec_time) for most
# frames. The goal (≤ ½ period) is reported as met or missed, never asserted: timings on a shared
# machine are a benchmark, not a test.
#
# Optional: needs a Monado build, named by POSESYNTH_MONADO_SERVICE and POSESYNTH_MONADO_MANIFEST
# (see monado_service.sh, which starts the service), and skips (exit 77) without them.
# usage: monado_pacing.sh POSESYNTH_BINARY EXPERIMENT WORK_DIR [SECONDS]
set -u
binary=$1 experiment=$2 work=$3 seconds=${4:-10}
log="$work/run.log"
# shellcheck source=monado_service.sh source-path=SCRIPTDIR
. "$(dirname "$0")/monado_service.sh"
monado_setup

start_service
load=$(cut -d' ' -f1-3 /proc/loadavg)
"$binary" run "$experiment" --runtime "$manifest" --seconds "$seconds" \
  --summary "$work/summary.json" --record "$work/rec" > "$log" 2>&1 &
app_pid=$!
wait "$app_pid"
rc=$?
app_pid=""
[ $rc -eq 0 ] || fail "posesynth exited with $rc"
python3 - "$work" "$load" "$experiment" <<'PY' || fail "the summary or the recording is not as expected"
import csv, json, os, sys
work, load, experiment = sys.argv[1], sys.argv[2], os.path.basename(sys.argv[3])
s = json.load(open(work + "/summary.json"))
assert s["exit_reason"] == "seconds", f"exit_reason {s['exit_reason']!r}"
stages = s["stages"]
for name in ("pose_to_display", "gpu"):
    st = stages[name]
    assert st["measured"], f"{name} not measured: {st.get('unmeasured_reason')}"
    assert st["samples"] >= s["frames_submitted"] // 2, \
        f"{name}: {st['samples']} samples of {s['frames_submitted']} frames"
display = [int(r["display_time_ns"]) for r in csv.DictReader(open(work + "/rec/frames.csv"))]
assert display and all(display), "a frame without a predicted display time on the host clock"
steps = sorted((b - a) * 1e-6 for a, b in zip(display, display[1:]))
assert steps and steps[0] > 0, "the predicted display time does not go forward"
period = steps[len(steps) // 2]  # the display time's step between frames, median
# The CPU stages per frame: each stage's median times its samples per frame (`xr` has two, sampling
# the binds and submitting the frame).
frames = stages["frame"]["samples"]
cpu_names = [n for n in ("xr", "graph", "skinning", "render_cpu", "panel") if stages[n]["measured"]]
cpu = sum(stages[n]["median_ms"] * stages[n]["samples"] / frames for n in cpu_names)
gpu = stages["gpu"]["median_ms"]
p2d, p2d99 = stages["pose_to_display"]["median_ms"], stages["pose_to_display"]["p99_ms"]
half = period / 2
verdict = lambda v: "met" if v <= half else "missed"
print(f"BENCH monado pacing ({experiment}, {s['frames_submitted']} frames, load average {load}): "
      f"pose_to_display median {p2d:.2f} ms, p99 {p2d99:.2f} ms; display period {period:.2f} ms, "
      f"goal <= 1/2 period = {half:.2f} ms: median {verdict(p2d)}, p99 {verdict(p2d99)}; "
      f"frame's own work median {cpu + gpu:.2f} ms (CPU stages {cpu:.2f} + gpu {gpu:.2f}, gpu p99 "
      f"{stages['gpu']['p99_ms']:.2f}); pose_to_display - own work = {p2d - cpu - gpu:.2f} ms "
      f"(the runtime's margin and compositor time; where xrEndFrame waits for the GPU, as Monado's "
      f"does on lavapipe, the xr stage holds that wait too and own work counts it twice)")
PY
echo "PASS: pose-to-display measured on Monado and reported"
