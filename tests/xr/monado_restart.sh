#!/usr/bin/env bash
# `posesynth run` on a real Monado (monado-service + its IPC client) whose service is stopped and
# started again twice mid-run, first with SIGTERM, then with SIGKILL: the run must notice each loss,
# recover onto the new service (new XrInstance, Vulkan rebuilt through it, new session), keep
# submitting frames, keep its experiment clock going forward, and end by itself with exit code 0
# and runtime_recoveries 2.
#
# Optional: needs a Monado build, named by
#   POSESYNTH_MONADO_SERVICE=/path/to/monado/build/src/xrt/targets/service/monado-service
#   POSESYNTH_MONADO_MANIFEST=/path/to/monado/build/openxr_monado-dev.json
# and skips (exit 77, CTest SKIP_RETURN_CODE) saying why without them. The service runs with its
# own XDG_RUNTIME_DIR (a temporary folder), so a Monado already running on this machine is not
# touched; by default with Monado's simulated HMD and null compositor (SIMULATED_ENABLE=1,
# XRT_COMPOSITOR_NULL=1: no headset, no display), unless those variables are set already.
# usage: monado_restart.sh POSESYNTH_BINARY EXPERIMENT WORK_DIR [SECONDS]
set -u
binary=$1 experiment=$2 work=$3 seconds=${4:-25}
service=${POSESYNTH_MONADO_SERVICE:-} manifest=${POSESYNTH_MONADO_MANIFEST:-}
if [ -z "$service" ] || [ -z "$manifest" ]; then
  echo "SKIP: set POSESYNTH_MONADO_SERVICE (monado-service) and POSESYNTH_MONADO_MANIFEST" \
       "(openxr_monado-dev.json) to a Monado build to run this check"
  exit 77
fi
[ -x "$service" ] || { echo "POSESYNTH_MONADO_SERVICE=$service: not an executable file"; exit 1; }
[ -f "$manifest" ] || { echo "POSESYNTH_MONADO_MANIFEST=$manifest: no such file"; exit 1; }

rm -rf "$work" && mkdir -p "$work"
# A short path of its own (a socket path has at most 107 bytes).
XDG_RUNTIME_DIR=$(mktemp -d /tmp/posesynth-monado.XXXXXX) || { echo "cannot make a temporary folder"; exit 1; }
export XDG_RUNTIME_DIR SIMULATED_ENABLE=${SIMULATED_ENABLE:-1} XRT_COMPOSITOR_NULL=${XRT_COMPOSITOR_NULL:-1}
socket="$XDG_RUNTIME_DIR/monado_comp_ipc"
log="$work/run.log"
svc_pid="" app_pid="" keeper=""
cleanup() {
  [ -n "$app_pid" ] && kill -KILL "$app_pid" 2>/dev/null
  [ -n "$svc_pid" ] && kill -KILL "$svc_pid" 2>/dev/null
  [ -n "$keeper" ] && kill "$keeper" 2>/dev/null
  rm -rf "$XDG_RUNTIME_DIR"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*"
  echo "--- posesynth (last 40 lines, Monado's IPC errors left out)"
  grep -v "ipc_\|Please make sure\|It is called\|In build trees\|^#\|^###" "$log" 2>/dev/null | tail -40
  echo "--- monado-service (last 15 lines of $work/service$n.log)"
  tail -15 "$work/service$n.log" 2>/dev/null
  exit 1
}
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
# monado-service puts its stdin into its main loop (a regular file or /dev/null is refused): a
# FIFO that stays open and silent.
mkfifo "$work/stdin"
sleep 100000 > "$work/stdin" &
keeper=$!
n=0
start_service() {
  n=$((n + 1))
  "$service" < "$work/stdin" > "$work/service$n.log" 2>&1 &
  svc_pid=$!
  local deadline=$((SECONDS + 30)) retried=0
  until grep -q "The Monado service has started" "$work/service$n.log"; do  # its own line once it listens
    if grep -q "The Monado service has failed to start" "$work/service$n.log" || ! kill -0 "$svc_pid" 2>/dev/null; then
      wait "$svc_pid" 2>/dev/null
      # A Monado built without libbsd does not remove the socket its killed service left behind
      # and the new one fails to bind it; Monado's own message says to delete it.
      if [ $retried = 0 ] && grep -q "Could not bind socket" "$work/service$n.log"; then
        echo "note: monado-service could not bind the socket the stopped one left behind" \
             "(a Monado built without libbsd); removed it as Monado's message says, started again"
        rm -f "$socket"
        retried=1
        "$service" < "$work/stdin" > "$work/service$n.log" 2>&1 &
        svc_pid=$!
        continue
      fi
      fail "monado-service (start $n) did not start"
    fi
    [ $SECONDS -ge $deadline ] && fail "monado-service (start $n) was not up in 30 s"
    sleep 0.2
  done
}
stop_service() {  # signal
  kill -"$1" "$svc_pid"
  wait "$svc_pid" 2>/dev/null
  svc_pid=""
  echo "monado-service stopped with SIG$1"
}

start_service
"$binary" run "$experiment" --runtime "$manifest" --seconds "$seconds" --runtime-timeout 60 \
  --summary "$work/summary.json" --record "$work/rec" > "$log" 2>&1 &
app_pid=$!
wait_for "session: FOCUSED" 1 60 || fail "the run did not reach FOCUSED on Monado"
sleep 3
for round in 1 2; do
  signal=$([ $round = 1 ] && echo TERM || echo KILL)
  stop_service $signal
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
