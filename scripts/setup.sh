#!/usr/bin/env bash
# Installs the Debian packages difftop needs (only those missing), then configures and builds
# Release into build/ at the repository root. Idempotent and non-interactive.
#
#   scripts/setup.sh            # packages + configure + build
#   DIFFTOP_NATIVE=OFF scripts/setup.sh   # portable binary (no -march=native)
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
packages=(cmake g++ ninja-build lld pkg-config libpcl-dev libopencv-dev libeigen3-dev libbullet-dev
  libbullet-extras-dev libceres-dev libassimp-dev libyaml-cpp-dev libgtest-dev libgmock-dev
  libbenchmark-dev libegl-dev libgl-dev libosmesa6-dev libpng-dev libhdf5-dev libgl1-mesa-dri
  libegl-mesa0 libboost-dev nlohmann-json3-dev
  # The Python module (docs/python.md), its tests and examples/torch_bc.py, for /usr/bin/python3.
  pybind11-dev python3-dev python3-numpy python3-pytest python3-h5py python3-torch)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all Debian packages present"
fi

jobs="${DIFFTOP_JOBS:-$(nproc)}"
launcher=()
if command -v ccache >/dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DDIFFTOP_NATIVE="${DIFFTOP_NATIVE:-ON}" "${launcher[@]}" >/dev/null
cmake --build "$root/build" -j "$jobs"
echo "setup: built $root/build/difftop"
