#!/usr/bin/env bash
# Install the Debian packages DePAint needs (as root, on a fresh Debian 12 machine)
# and build it in ./build. Safe to run again: installed packages are skipped.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(build-essential cmake libeigen3-dev libcli11-dev libtomlplusplus-dev
          nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev gnuplot-nox
          openmpi-bin libopenmpi-dev openssh-client libcairo2-dev pkg-config
          zlib1g-dev libgif-dev libboost-math-dev
          # the multi-host test over network namespaces (tests/net, docs/mpi.md): ip, tc; bc for its timing case
          iproute2 bc
          # the Python package (docs/python.md), for Debian's /usr/bin/python3
          python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest
          python3-pip python3-setuptools python3-wheel
          # the sanitizer build and the libFuzzer targets (scripts/sanitize.sh)
          clang-14 libclang-rt-14-dev)
# Packages only some jobs need (scripts/test.sh: ffmpeg, so the MP4 render test runs).
read -r -a extra <<< "${DEPAINT_EXTRA_PACKAGES:-}"
PACKAGES+=("${extra[@]}")
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  if [[ $(id -u) -ne 0 ]]; then
    echo "setup: need root to apt-get install ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release > "$BUILD_DIR.configure.log" 2>&1 \
  || { cat "$BUILD_DIR.configure.log"; exit 1; }
cmake --build "$BUILD_DIR" -j "$JOBS"
