# Shared by scripts/demo and scripts/test: install what is missing, configure and build.
# Quiet unless something fails; idempotent (a second run installs nothing and rebuilds nothing).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${VDBMARCH_BUILD:-$root/build}

packages=(cmake g++ ninja-build ccache libtbb-dev libopenexr-dev libpng-dev zlib1g-dev python3-imath
  nlohmann-json3-dev libcli11-dev libfmt-dev libgtest-dev libbenchmark-dev
  libopenvdb-dev libnanovdb-dev libboost-iostreams-dev libopenvdb-tools libassimp-dev assimp-testmodels)

install_missing() {
  local missing=()
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "installing: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo=sudo
  local log; log=$(mktemp)
  if ! { $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
    cat "$log" >&2; rm -f "$log"; echo "package installation failed" >&2; exit 1
  fi
  rm -f "$log"
}

# configure_and_build TARGET [CMAKE_OPTION...]: configures $build (again where the options
# change) and builds TARGET (all: everything).
configure_and_build() {
  local target=$1; shift
  local log; log=$(mktemp)
  local launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_CUDA_COMPILER_LAUNCHER=ccache)
  if ! cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" "$@" >"$log" 2>&1; then
    cat "$log" >&2; rm -f "$log"; echo "cmake configure failed" >&2; exit 1
  fi
  if ! cmake --build "$build" --target "$target" >"$log" 2>&1; then
    grep -E "error|Error|FAILED" -A5 "$log" | head -80 >&2; rm -f "$log"; echo "build failed (full log: rerun cmake --build $build)" >&2; exit 1
  fi
  rm -f "$log"
}

# Whether nvcc is here (the CUDA backend is then built), and whether a CUDA device is.
have_nvcc() { command -v nvcc >/dev/null || [ -x /usr/local/cuda/bin/nvcc ]; }
have_cuda_device() { [ -e /dev/nvidia0 ] || nvidia-smi -L >/dev/null 2>&1; }
