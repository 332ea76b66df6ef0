#!/usr/bin/env bash
# Installs every Debian package PoseSynth needs. Idempotent: when everything is present it only
# checks (a second or so); it runs `apt-get update` only when something is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libglm-dev
  libtomlplusplus-dev
  libcli11-dev
  libgtest-dev libgmock-dev
  libbenchmark-dev
  assimp-testmodels   # CMU motion-capture clips: IK accuracy benchmark and BVH tests
  libopenxr-dev libopenxr-loader1 libopenxr-utils   # Khronos loader 1.0.20; hello_xr for tests
  openxr-layer-corevalidation                       # OpenXR core validation layer, on in tests
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers vulkan-tools
  glslang-tools glslang-dev   # shaders compiled at build time by glslangValidator
  libtinygltf-dev nlohmann-json3-dev libstb-dev
  libglfw3-dev xvfb xauth     # desktop window; tests run it under xvfb-run
  libimgui-dev                # the control panel (Dear ImGui 1.86 with its GLFW and Vulkan backends)
  libpng-dev
  libenet-dev libsodium-dev   # runtime/net: the transport and the session key
  universal-ctags             # scripts/check-sizes.sh: function lengths
  zlib1g-dev                  # runtime/recording: .csv.gz recordings
)
# Node.js and npm run the BIDS validator of the BIDS export test; a machine that has its own npm
# (e.g. NodeSource's nodejs) keeps it.
command -v npm >/dev/null 2>&1 || PACKAGES+=(nodejs npm)

# The BIDS validator (npm bids-validator 1.15.0, the 1.x line with BIDS-Motion) in a project-local,
# gitignored folder; the BIDS export test skips without it. Installed once; never at build time.
BIDS_VALIDATOR_VERSION=1.15.0
BIDS_VALIDATOR_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/build-tools/bids-validator"
install_bids_validator() {
  if [[ -x "$BIDS_VALIDATOR_DIR/node_modules/.bin/bids-validator" ]] &&
     grep -q "\"version\": \"$BIDS_VALIDATOR_VERSION\"" "$BIDS_VALIDATOR_DIR/node_modules/bids-validator/package.json" 2>/dev/null; then
    return 0
  fi
  echo "setup: installing bids-validator $BIDS_VALIDATOR_VERSION into $BIDS_VALIDATOR_DIR"
  mkdir -p "$BIDS_VALIDATOR_DIR"
  npm install --prefix "$BIDS_VALIDATOR_DIR" --no-audit --no-fund --loglevel=error \
    --fetch-retries=2 --fetch-retry-maxtimeout=20000 \
    "bids-validator@$BIDS_VALIDATOR_VERSION" ||
    echo "setup: warning: bids-validator could not be installed; the BIDS validator test will be skipped" >&2
}

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#PACKAGES[@]} packages present"
  install_bids_validator
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${SUDO[@]}" apt-get update -qq
"${SUDO[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
install_bids_validator
echo "setup: done"
