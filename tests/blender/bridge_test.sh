#!/usr/bin/env bash
# The Blender bridge (CTest: blender_bridge), headless:
#  1. the Cornell box's lit mesh imported into Blender (PLY, and GLB), its
#     radiance driving an emission shader at the exposure the file records,
#     rendered by Cycles from the scene's camera, matches `penumbra render`
#     of the same lit mesh at the same exposure: mean relative difference over
#     8x8 blocks within 3 %;
#  2. Blender's active camera exported as camera JSON gives back the camera
#     that was imported (eye, direction, up, field of view, size).
# Usage: bridge_test.sh PENUMBRA SOURCE_DIR WORK_DIR. Exit 77 (skipped) without
# Blender (tools/setup.sh installs it).
set -euo pipefail
penumbra="$1" root="$2" work="$3"
command -v blender > /dev/null || { echo "SKIP: no blender"; exit 77; }
bridge="$root/tools/blender/penumbra_blender.py"
cam="$root/scenes/cornell_box.camera.json"
rm -rf "$work" && mkdir -p "$work"
"$penumbra" mesh "$root/scenes/cornell_box.obj" -o "$work/lit.ply" --quiet
"$penumbra" mesh "$root/scenes/cornell_box.obj" -o "$work/lit.glb" --unit mm --quiet
exposure=$(grep -a -m1 "^comment exposure" "$work/lit.ply" | awk '{print $3}')
echo "exposure recorded in lit.ply: $exposure"
"$penumbra" render "$work/lit.ply" -o "$work/penumbra.png" --camera "$cam" --width 128 --height 128 --spp 16 \
  --exposure "$exposure" --quiet
check() {  # NAME ERROR LIMIT
  echo "$1: mean relative difference over 8x8 blocks $2 (limit $3)"
  awk -v e="$2" -v l="$3" 'BEGIN { exit !(e <= l) }' || { echo "FAIL: $1"; exit 1; }
}
for lit in lit.ply lit.glb; do
  blender -b --python "$bridge" -- import "$work/$lit" --camera "$cam" --unit mm --width 128 --height 128 \
    --samples 16 --render "$work/blender_$lit.png" --save "$work/$lit.blend" > "$work/blender_$lit.log" 2>&1 \
    || { cat "$work/blender_$lit.log"; exit 1; }
  error=$("$penumbra" compare "$work/blender_$lit.png" "$work/penumbra.png" | awk '/8x8_blocks/ { print $2 }')
  check "Blender (Cycles) of $lit against penumbra render" "$error" 0.03
done
blender -b "$work/lit.ply.blend" --python "$bridge" -- export-camera "$work/exported.json" --unit mm \
  > "$work/export.log" 2>&1 || { cat "$work/export.log"; exit 1; }
python3 - "$cam" "$work/exported.json" <<'PY'
import json, math, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
def unit(v):
    n = math.sqrt(sum(x * x for x in v)); return [x / n for x in v]
da = unit([l - e for l, e in zip(a["look_at"], a["eye"])])
db = unit([l - e for l, e in zip(b["look_at"], b["eye"])])
checks = {
    "eye (mm)": max(abs(x - y) for x, y in zip(a["eye"], b["eye"])) < 1e-2,
    "direction": max(abs(x - y) for x, y in zip(da, db)) < 1e-6,
    "up": max(abs(x - y) for x, y in zip(unit(a["up"]), unit(b["up"]))) < 1e-6,
    "fov_y_deg": abs(a["fov_y_deg"] - b["fov_y_deg"]) < 1e-4,
    "size": (b["width"], b["height"]) == (128, 128),
}
for name, ok in checks.items():
    print(f"exported camera {name}: {'same' if ok else 'DIFFERENT'}")
sys.exit(0 if all(checks.values()) else 1)
PY
echo "PASS"
