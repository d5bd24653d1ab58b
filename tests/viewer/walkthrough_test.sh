#!/usr/bin/env bash
# The lit mesh in the tools people use (CTest: walkthrough):
#  1. glTF files from `penumbra mesh` (binary and JSON; guessed and stated
#     units; +Y and +Z up; with and without a camera) pass the Khronos glTF
#     validator with no error and no warning;
#  2. the browser walkthrough (tools/viewer) in headless Chromium draws the
#     Cornell box from the file's camera, and from ?camera=, as `penumbra
#     render` draws the same lit mesh after the same exposure and sRGB
#     encoding: mean relative difference over 8x8 blocks within 2 %;
#  3. holding W walks: the picture changes.
# Usage: walkthrough_test.sh PENUMBRA SOURCE_DIR WORK_DIR. Exit 77 (skipped)
# when Node's packages or Chromium are missing (tools/setup.sh installs them).
set -euo pipefail
penumbra="$1" root="$2" work="$3"
viewer="$root/tools/viewer"
if [ ! -d "$viewer/node_modules/three" ] || [ ! -d "$viewer/node_modules/gltf-validator" ]; then
  echo "SKIP: $viewer/node_modules is missing (npm ci --prefix tools/viewer)"; exit 77
fi
if ! command -v "${CHROMIUM:-/usr/bin/chromium}" > /dev/null; then echo "SKIP: no Chromium"; exit 77; fi
rm -rf "$work" && mkdir -p "$work"
scenes="$root/scenes"

"$penumbra" mesh "$scenes/cornell_box.obj" -o "$work/cornell.glb" --quiet
"$penumbra" mesh "$scenes/cornell_box.obj" -o "$work/cornell.ply" --quiet
"$penumbra" mesh "$scenes/cornell_box.obj" -o "$work/cornell.gltf" --unit mm --quiet
"$penumbra" mesh "$scenes/table_room.obj" -o "$work/table_zup.glb" --unit cm --up z --quiet
cp "$scenes/box_on_floor.obj" "$scenes/box_on_floor.mtl" "$work/"   # no camera beside it
"$penumbra" mesh "$work/box_on_floor.obj" -o "$work/box_no_camera.gltf" --quiet
node "$viewer/validate.mjs" "$work"/*.glb "$work"/*.gltf

exposure=$(node -e '
  const b = require("fs").readFileSync(process.argv[1]);
  console.log(JSON.parse(b.subarray(20, 20 + b.readUInt32LE(12))).asset.extras.exposure);' "$work/cornell.glb")
echo "exposure recorded in cornell.glb: $exposure"
"$penumbra" render "$work/cornell.ply" -o "$work/penumbra.png" --camera "$scenes/cornell_box.camera.json" \
  --width 256 --height 256 --spp 16 --exposure "$exposure" --quiet

block_error() { "$penumbra" compare "$1" "$2" | awk '/^mean_relative_error_8x8_blocks/ { print $2 }'; }
check() {  # NAME ERROR LIMIT: passes when ERROR <= LIMIT
  echo "$1: mean relative difference over 8x8 blocks $2 (limit $3)"
  awk -v e="$2" -v l="$3" 'BEGIN { exit !(e <= l) }' || { echo "FAIL: $1"; exit 1; }
}
node "$viewer/screenshot.mjs" "$work/cornell.glb" "$work/browser.png" 256 256
check "browser, the file's camera" "$(block_error "$work/browser.png" "$work/penumbra.png")" 0.02
cp "$scenes/cornell_box.camera.json" "$work/cam.json"
node "$viewer/screenshot.mjs" "$work/cornell.glb" "$work/browser_json.png" 256 256 "$work/cam.json"
check "browser, ?camera=CAM.json" "$(block_error "$work/browser_json.png" "$work/penumbra.png")" 0.02
WALK=KeyW:400 node "$viewer/screenshot.mjs" "$work/cornell.glb" "$work/walked.png" 256 256
moved=$(block_error "$work/walked.png" "$work/browser.png")
echo "after holding W for 0.4 s the picture differs by $moved"
awk -v e="$moved" 'BEGIN { exit !(e > 0.05) }' || { echo "FAIL: holding W did not move the camera"; exit 1; }
echo "PASS"
