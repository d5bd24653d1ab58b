#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tools/fuzz/ with clang (ASan + UBSan) into
# build-fuzz/ (or $FUZZ_BUILD_DIR) and runs each for $FUZZ_SECONDS (default 60)
# from the seed corpus in tests/fuzz_corpus/{obj,mtl,camera,ply,gltf,image}/.
#
#   bash tools/fuzz.sh                 # all harnesses, 60 s each
#   FUZZ_SECONDS=300 bash tools/fuzz.sh obj camera
#   bash tools/fuzz.sh --replay obj FILE...   # run saved inputs once (a crash reproduces)
#
# New corpus inputs go to $build/corpus/NAME (the seeds are never modified);
# crashing inputs to $build/artifacts/NAME/. Exit status 1 when any harness
# found a crash, a leak or a hang.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FUZZ_BUILD_DIR:-$root/build-fuzz}"
seconds="${FUZZ_SECONDS:-60}"
jobs="${JOBS:-1}"
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$root}"

# --- clang with the libFuzzer runtime ---------------------------------------------
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }
if ! command -v clang++ >/dev/null; then
  as_root apt-get update -q && as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q clang
fi
probe="$(mktemp -d)"
trap 'rm -rf "$probe"' EXIT
echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long) { return 0; }' > "$probe/p.cpp"
if ! clang++ -fsanitize=fuzzer "$probe/p.cpp" -o "$probe/p" 2>/dev/null; then
  as_root apt-get update -q && as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q libclang-rt-dev
fi

# --- build --------------------------------------------------------------------------
mkdir -p "$build"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DPENUMBRA_FUZZ=ON -DPENUMBRA_BUILD_TESTS=OFF -DPENUMBRA_BUILD_BENCHMARKS=OFF \
  > "$build/configure.log" 2>&1 || { cat "$build/configure.log"; exit 1; }
all=(obj mtl camera ply gltf image)
cmake --build "$build" -j "$jobs" --target "${all[@]/#/fuzz_}"

# The harnesses hand the loader files: they write them under here.
shm=/dev/shm; [ -w "$shm" ] || shm="${TMPDIR:-/tmp}"
export PENUMBRA_FUZZ_DIR="$(mktemp -d "$shm/penumbra-fuzz.XXXXXX")"
trap 'rm -rf "$probe" "$PENUMBRA_FUZZ_DIR"' EXIT
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

if [ "${1:-}" = "--replay" ]; then
  name="$2"; shift 2
  "$build/fuzz_$name" "$@"
  exit
fi

# --- run ----------------------------------------------------------------------------
names=("$@")
[ ${#names[@]} -gt 0 ] || names=("${all[@]}")
status=0
printf '\n%-8s %12s %8s %8s  %s\n' harness executions seconds crashes artifacts
for name in "${names[@]}"; do
  exe="$build/fuzz_$name"
  [ -x "$exe" ] || { echo "no harness fuzz_$name (have: ${all[*]})" >&2; exit 2; }
  corpus="$build/corpus/$name" artifacts="$build/artifacts/$name"
  mkdir -p "$corpus" "$artifacts"
  log="$build/fuzz_$name.log"
  # -timeout: one input taking 10 s is a hang; -max_len: scenes of a few KiB
  # reach every path of the readers, longer inputs only slow the search.
  rss=2048
  "$exe" "$corpus" "$root/tests/fuzz_corpus/$name" -dict="$root/tools/fuzz/$name.dict" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb="$rss" -max_len=8192 \
    -artifact_prefix="$artifacts/" -print_final_stats=1 > "$log" 2>&1 || true
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)"
  took="$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)"
  crashes="$(find "$artifacts" -type f | wc -l)"
  [ "$crashes" -eq 0 ] || status=1
  grep -q 'ERROR: libFuzzer\|==penumbra-fuzz== BUG\|runtime error' "$log" && status=1
  printf '%-8s %12s %8s %8s  %s   (%s exec/s; log %s)\n' "$name" "${execs:-0}" "$seconds" "$crashes" \
    "$artifacts" "${took:-0}" "$log"
done
[ "$status" -eq 0 ] || echo "fuzzing found problems: see the logs and artifacts above" >&2
exit "$status"
