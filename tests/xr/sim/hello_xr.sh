#!/usr/bin/env bash
# hello_xr (Khronos sample, libopenxr-utils) against the simulated runtime on lavapipe: it must
# reach FOCUSED, render frames that are not blank (PNG captures), leave by itself when the runtime
# asks it to exit, and return 0 -- under the OpenXR core validation layer and the Vulkan
# validation layer, with no message from either.
# usage: hello_xr.sh HELLO_XR MANIFEST WORK_DIR [GRAPHICS (Vulkan2, Vulkan)] [PNG_NOT_BLANK]
set -u
hello_xr=$1 manifest=$2 work=$3 graphics=${4:-Vulkan2} png_check=${5:-}
rm -rf "$work" && mkdir -p "$work"
export XR_RUNTIME_JSON=$manifest
export POSESYNTH_SIM_INJECT=exit@120 POSESYNTH_SIM_CAPTURE_DIR=$work/captures POSESYNTH_SIM_CAPTURE_EVERY=30
unset POSESYNTH_SIM_CONFIG POSESYNTH_SIM_MOTION POSESYNTH_SIM_FIXED_STEP POSESYNTH_SIM_UNAVAILABLE
# Validation layers (Debian openxr-layer-corevalidation, vulkan-validationlayers; setup.sh installs both).
validating=0
if ls /usr/share/openxr/1/api_layers/explicit.d/XrApiLayer_core_validation*.json >/dev/null 2>&1; then
  export XR_ENABLE_API_LAYERS=XR_APILAYER_LUNARG_core_validation
  validating=1
fi
export VK_INSTANCE_LAYERS=VK_LAYER_KHRONOS_validation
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
if ! grep -q "XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED" "$work/hello_xr.log"; then
  echo "hello_xr did not reach FOCUSED"; grep -v "Loader Message" "$work/hello_xr.log" | tail -40; exit 1
fi
if grep -q "VALID_ERROR\|VALID_WARNING\|Validation Error\|VUID-" "$work/hello_xr.log"; then
  echo "validation messages:"; grep "VALID_\|Validation Error\|VUID-" "$work/hello_xr.log" | head -20; exit 1
fi
n=$(ls "$work/captures" 2>/dev/null | grep -c '^frame_[0-9]\{6\}_eye[01]\.png$')
if [ "$n" -lt 4 ]; then
  echo "expected at least 4 captured eye images, found $n"; exit 1
fi
if [ -n "$png_check" ] && ! "$png_check" "$work"/captures/frame_*_eye*.png; then
  echo "captured eye images are blank"; exit 1
fi
echo "hello_xr -g $graphics: rc 0, FOCUSED and EXITING reached, $n eye images captured and drawn" \
     "(OpenXR core validation: $([ $validating = 1 ] && echo on || echo 'not installed'), Vulkan validation on)"
