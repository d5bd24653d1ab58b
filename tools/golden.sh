#!/usr/bin/env bash
# Regenerates the golden reference images of the artifact tests: for every
# scene of tests/golden/scenes.txt, tests/golden/NAME.exr (64x64, `penumbra
# reference`, $SPP samples per pixel, seed 1). In $OUT (default out/golden)
# it also writes what the tolerances of tests/artifacts/test_artifact_golden.cpp
# are judged by:
#   NAME.seed2.exr         a second reference (seed 2): the noise floor
#   NAME.render.exr/.png   the radiosity rendering the test makes
#   NAME.diff.png          its false-colour relative difference from the reference
#   NAME.bounces0.diff.png the same for a deliberately wrong rendering (--bounces 0)
# and prints `penumbra compare` for each. Usage:
#   bash tools/golden.sh [NAME...]      (PENUMBRA=path/to/penumbra, SPP=8192, THREADS=0)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exe="${PENUMBRA:-$root/build/penumbra}"
spp="${SPP:-8192}"
out="${OUT:-$root/out/golden}"
threads="${THREADS:-0}"
size=(--width 64 --height 64)
mkdir -p "$out"
[ -x "$exe" ] || { echo "golden.sh: no executable $exe (build first, or set PENUMBRA)" >&2; exit 1; }

while read -r name scene options; do
  case "$name" in ''|'#'*) continue ;; esac
  if [ $# -gt 0 ] && [[ " $* " != *" $name "* ]]; then continue; fi
  obj="$root/$scene"
  read -r -a opts <<< "$options"
  echo "== $name ($scene, render options: $options)"
  "$exe" reference "$obj" -o "$root/tests/golden/$name.exr" "${size[@]}" --spp "$spp" --seed 1 \
    --threads "$threads" --quiet
  "$exe" reference "$obj" -o "$out/$name.seed2.exr" "${size[@]}" --spp "$spp" --seed 2 \
    --threads "$threads" --quiet
  echo "-- noise floor: seed 2 against seed 1 (the stored reference)"
  "$exe" compare "$out/$name.seed2.exr" "$root/tests/golden/$name.exr" --diff "$out/$name.noise.diff.png" 2>/dev/null
  "$exe" render "$obj" -o "$out/$name.render.exr" --png "$out/$name.render.png" "${size[@]}" --spp 16 \
    "${opts[@]}" --threads "$threads" --quiet
  echo "-- radiosity rendering against the reference"
  "$exe" compare "$out/$name.render.exr" "$root/tests/golden/$name.exr" --diff "$out/$name.diff.png" 2>/dev/null
  "$exe" render "$obj" -o "$out/$name.bounces0.exr" "${size[@]}" --spp 16 "${opts[@]}" --bounces 0 \
    --threads "$threads" --quiet
  echo "-- deliberately wrong (--bounces 0) against the reference"
  "$exe" compare "$out/$name.bounces0.exr" "$root/tests/golden/$name.exr" --diff "$out/$name.bounces0.diff.png" \
    2>/dev/null
done < "$root/tests/golden/scenes.txt"
echo "golden.sh: references in tests/golden/, comparisons and difference images in $out"
