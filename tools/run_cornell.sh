#!/usr/bin/env bash
# The main job: set up, build in Release, and run the Cornell box through the
# full pipeline. Writes out/cornell_box.{exr,png,ply} and out/cornell_box.report.json.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/tools/setup.sh"
bash "$root/tools/build.sh"
mkdir -p "$root/out"
"${BUILD_DIR:-$root/build}/penumbra" render "$root/scenes/cornell_box.obj" \
  -o "$root/out/cornell_box.exr" --png "$root/out/cornell_box.png" \
  --lit-mesh "$root/out/cornell_box.ply" --report "$root/out/cornell_box.report.json" "$@"
echo "wrote $root/out/cornell_box.{exr,png,ply,report.json}"
