#!/bin/sh
# posesynth run with --window under Xvfb: the run must exit 0 and submit every frame.
# Usage: window_run.sh POSESYNTH EXPERIMENT FRAMES [WINDOW_VIEW]; exit 77 (skipped) without xvfb-run.
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "SKIPPED: xvfb-run not found (install the Debian package xvfb)"
  exit 77
fi
out=$(xvfb-run -a -s "-screen 0 1280x720x24" "$1" run "$2" --headless --window --window-view "${4:-spectator}" --frames "$3" 2>&1)
rc=$?
echo "$out"
[ "$rc" -eq 0 ] || { echo "FAILED: exit code $rc"; exit 1; }
echo "$out" | grep -q "frames submitted: $3 " || { echo "FAILED: not every frame was submitted"; exit 1; }
echo "$out" | grep -q "ended by frames" || { echo "FAILED: the run did not end by its frame count"; exit 1; }
