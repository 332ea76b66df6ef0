#!/usr/bin/env bash
# `posesynth run` on a real Monado (monado-service + its IPC client) whose service is stopped and
# started again twice mid-run, first with SIGTERM, then with SIGKILL: the run must notice each loss,
# recover onto the new service (new XrInstance, Vulkan rebuilt through it, new session), keep
# submitting frames, keep its experiment clock going forward, and end by itself with exit code 0
# and runtime_recoveries 2.
#
# Optional: needs a Monado build, named by POSESYNTH_MONADO_SERVICE and POSESYNTH_MONADO_MANIFEST
# (see monado_service.sh, which starts and stops the service), and skips (exit 77) without them.
# usage: monado_restart.sh POSESYNTH_BINARY EXPERIMENT WORK_DIR [SECONDS]
set -u
binary=$1 experiment=$2 work=$3 seconds=${4:-25}
log="$work/run.log"
# shellcheck source=monado_service.sh source-path=SCRIPTDIR
. "$(dirname "$0")/monado_service.sh"
monado_setup

# Seconds to wait for `pattern` to appear `count` times in the run's log.
wait_for() {  # pattern count seconds
  local deadline=$((SECONDS + $3))
  local found
  while found=$(grep -c -- "$1" "$log" 2>/dev/null); [ "${found:-0}" -lt "$2" ]; do
    [ $SECONDS -ge $deadline ] && return 1
    kill -0 "$app_pid" 2>/dev/null || return 1
    sleep 0.2
  done
}
start_service
"$binary" run "$experiment" --runtime "$manifest" --seconds "$seconds" --runtime-timeout 60 \
  --summary "$work/summary.json" --record "$work/rec" > "$log" 2>&1 &
app_pid=$!
wait_for "session: FOCUSED" 1 60 || fail "the run did not reach FOCUSED on Monado"
sleep 3
for round in 1 2; do
  signal=$([ $round = 1 ] && echo TERM || echo KILL)
  stop_service "$signal"
  wait_for "runtime lost" $round 30 || fail "the run did not notice the loss after SIG$signal"
  sleep 3
  start_service
  wait_for "runtime back" $round 60 || fail "the run did not recover after the service came back (SIG$signal)"
  wait_for "session: FOCUSED" $((round + 1)) 30 || fail "no FOCUSED session after the recovery (SIG$signal)"
  echo "recovered after SIG$signal"
  sleep 3
done
wait "$app_pid"
rc=$?
app_pid=""
[ $rc -eq 0 ] || fail "posesynth exited with $rc"
python3 - "$work" <<'EOF' || fail "the summary or the recording is not as expected"
import csv, json, sys
work = sys.argv[1]
s = json.load(open(work + "/summary.json"))
assert s["runtime_recoveries"] == 2, f"runtime_recoveries {s['runtime_recoveries']}, expected 2"
assert s["exit_reason"] == "seconds", f"exit_reason {s['exit_reason']!r}"
rows = [(int(r["frame"]), float(r["time_s"])) for r in csv.DictReader(open(work + "/rec/frames.csv"))]
steps = [(b[0], b[1] - a[1]) for a, b in zip(rows, rows[1:])]
back = [f for f, d in steps if d <= 0]
assert not back, f"experiment time does not go forward at frames {back[:5]}"
gaps = sorted(steps, key=lambda x: -x[1])[:2]
after = sum(1 for f, _ in rows if f > max(g[0] for g in gaps))
assert after >= 10, f"only {after} frames after the second recovery"
print(f"submitted {s['frames_submitted']} frames, 2 recoveries; experiment time continued across them "
      f"(+{gaps[0][1]:.2f} s, +{gaps[1][1]:.2f} s), {after} frames after the second, ended at "
      f"{rows[-1][1]:.2f} s")
EOF
echo "PASS: posesynth recovered from monado-service stopped with SIGTERM and with SIGKILL"
