#!/usr/bin/env bash
# keysmith set-up: installs the Debian packages the build and tests need, then
# configures and builds in ./build. Safe to run again; apt skips what is there.
#   bash scripts/setup.sh            # install + build
#   KEYSMITH_NO_APT=1 bash ...       # build only (packages already present)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config
  libeigen3-dev            # host linear algebra, sparse Cholesky
  libembree-dev            # Embree 3: closest points, ray-traced renders
  libopenimageio-dev       # PNG/EXR output of renders
  fonts-dejavu-core        # labels in contact sheets (OpenImageIO render_text)
  libtinygltf-dev nlohmann-json3-dev libstb-dev   # glTF 2.0 I/O
  libvulkan-dev mesa-vulkan-drivers vulkan-tools   # Vulkan loader, lavapipe (CPU driver)
  glslang-tools            # GLSL -> SPIR-V at build time
  libgtest-dev googletest  # unit tests
  python3                  # the bad-input corpus (tests/corpus)
  clang libclang-rt-14-dev # the sanitizer build and the fuzzers (scripts/sanitize.sh)
  libcli11-dev             # command-line parsing and help (tools/cli.cpp)
  slurm-wlm munge          # the cluster demo (scripts/slurm_demo.sh): a private single-node Slurm
  blender python3-numpy    # the Blender round trip (tests/blender): Blender 3.4 headless
  pybind11-dev python3-dev # the Python module (clients/python), for Debian's python3 (also Blender's)
  python3-jsonschema       # the reports against their schemas (docs/schemas, tests/validate_reports.py)
  dpkg-dev                 # the Debian package's dependencies (CPack runs dpkg-shlibdeps)
)

if [ -z "${KEYSMITH_NO_APT:-}" ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  missing=()
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
  # The glTF validator (npm gltf-validator) checks written GLBs in the tests.
  # Node.js may come from Debian (nodejs + npm) or be present already.
  if ! command -v npm >/dev/null 2>&1; then
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm
  fi
  # The glTF validator is an npm package; it is installed into tools/node_modules
  # (ignored by git) so no global state is touched.
  if [ ! -x tools/validator/node_modules/.bin/gltf_validator ] && [ ! -f tools/validator/node_modules/gltf-validator/package.json ]; then
    (cd tools/validator && npm install --no-audit --no-fund --silent) || \
      echo "warning: npm install of gltf-validator failed; the validator test will skip" >&2
  fi
  # three.js (npm) loads the outputs in tests/threejs.
  if [ ! -f tests/threejs/node_modules/three/package.json ]; then
    (cd tests/threejs && npm install --no-audit --no-fund --silent) || \
      echo "warning: npm install of three failed; the three.js test will skip" >&2
  fi
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
