#!/usr/bin/env bash
# The tests: set up, build (Release, with tests), run the whole suite with ctest,
# then a smoke run of every fuzz harness (FUZZ_SECONDS each, default 10;
# FUZZ_SECONDS=0 skips it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/tools/setup.sh"
bash "$root/tools/build.sh"
cd "${BUILD_DIR:-$root/build}"
ctest --output-on-failure -j "${JOBS:-$(nproc)}" "$@"
if [ "${FUZZ_SECONDS:-10}" != 0 ]; then
  JOBS="${JOBS:-$(nproc)}" FUZZ_SECONDS="${FUZZ_SECONDS:-10}" bash "$root/tools/fuzz.sh"
fi
