#!/bin/sh
# Runs a test binary under `xvfb-run -a` (a virtual X display); exit 77 = skipped when xvfb-run is
# not installed (Debian: xvfb).
if ! command -v xvfb-run >/dev/null 2>&1; then
  echo "SKIPPED: xvfb-run not found (install the Debian package xvfb); window test not run"
  exit 77
fi
exec xvfb-run -a -s "-screen 0 640x480x24" "$@"
