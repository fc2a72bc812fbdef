#!/usr/bin/env bash
# Command 2 of the README: set up, build, and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cd build
ctest --output-on-failure -j "${JOBS:-$(nproc)}" "$@"
