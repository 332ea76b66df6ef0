#!/usr/bin/env bash
# hello_xr (Khronos sample, libopenxr-utils) against the simulated runtime on lavapipe: it must
# render frames (PNG captures), leave by itself when the runtime asks it to exit, and return 0.
# usage: hello_xr.sh HELLO_XR MANIFEST WORK_DIR [GRAPHICS (Vulkan2, Vulkan)]
set -u
hello_xr=$1 manifest=$2 work=$3 graphics=${4:-Vulkan2}
rm -rf "$work" && mkdir -p "$work"
export XR_RUNTIME_JSON=$manifest
export POSESYNTH_SIM_INJECT=exit@120 POSESYNTH_SIM_CAPTURE_DIR=$work/captures POSESYNTH_SIM_CAPTURE_EVERY=30
unset POSESYNTH_SIM_CONFIG POSESYNTH_SIM_MOTION POSESYNTH_SIM_FIXED_STEP POSESYNTH_SIM_UNAVAILABLE
# hello_xr quits on any key (a thread reads stdin): give it a stdin that stays open and silent.
mkfifo "$work/stdin"
sleep 150 > "$work/stdin" 2>/dev/null &
keeper=$!
timeout 120 "$hello_xr" -g "$graphics" -v < "$work/stdin" > "$work/hello_xr.log" 2>&1
rc=$?
kill "$keeper" 2>/dev/null
if [ $rc -ne 0 ]; then
  echo "hello_xr exited with $rc"; grep -v "Loader Message" "$work/hello_xr.log" | tail -40; exit 1
fi
if ! grep -q "XR_SESSION_STATE_IDLE->XR_SESSION_STATE_EXITING" "$work/hello_xr.log"; then
  echo "hello_xr did not reach EXITING"; grep -v "Loader Message" "$work/hello_xr.log" | tail -40; exit 1
fi
n=$(ls "$work/captures" 2>/dev/null | grep -c '^frame_[0-9]\{6\}_eye[01]\.png$')
if [ "$n" -lt 4 ]; then
  echo "expected at least 4 captured eye images, found $n"; exit 1
fi
echo "hello_xr -g $graphics: rc 0, EXITING reached, $n eye images captured"
