# shellcheck shell=bash disable=SC2154  # work and log: set by the sourcing script
# Sourced by the optional Monado checks (monado_restart.sh, monado_pacing.sh): a real monado-service
# of a Monado build, with its own XDG_RUNTIME_DIR (a temporary folder), so a Monado already running
# on this machine is not touched; by default with Monado's simulated HMD and null compositor
# (SIMULATED_ENABLE=1, XRT_COMPOSITOR_NULL=1: no headset, no display), unless those variables are
# set already. Needs
#   POSESYNTH_MONADO_SERVICE=/path/to/monado/build/src/xrt/targets/service/monado-service
#   POSESYNTH_MONADO_MANIFEST=/path/to/monado/build/openxr_monado-dev.json
# and skips (exit 77, CTest SKIP_RETURN_CODE) saying why without them.
# The caller sets `work` (its folder, made afresh here) and `log` (the run's log, for fail) and
# keeps `app_pid` (killed on exit) up to date; then calls monado_setup and start_service.
service=${POSESYNTH_MONADO_SERVICE:-} manifest=${POSESYNTH_MONADO_MANIFEST:-}
svc_pid="" app_pid="" keeper="" n=0

monado_setup() {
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
  trap monado_cleanup EXIT
  # monado-service puts its stdin into its main loop (a regular file or /dev/null is refused): a
  # FIFO that stays open and silent.
  mkfifo "$work/stdin"
  sleep 100000 > "$work/stdin" &
  keeper=$!
}

monado_cleanup() {
  [ -n "$app_pid" ] && kill -KILL "$app_pid" 2>/dev/null
  [ -n "$svc_pid" ] && kill -KILL "$svc_pid" 2>/dev/null
  [ -n "$keeper" ] && kill "$keeper" 2>/dev/null
  rm -rf "$XDG_RUNTIME_DIR"
}

fail() {
  echo "FAIL: $*"
  echo "--- posesynth (last 40 lines, Monado's IPC errors left out)"
  grep -v "ipc_\|Please make sure\|It is called\|In build trees\|^#\|^###" "$log" 2>/dev/null | tail -40
  echo "--- monado-service (last 15 lines of $work/service$n.log)"
  tail -15 "$work/service$n.log" 2>/dev/null
  exit 1
}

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
