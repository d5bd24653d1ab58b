#!/usr/bin/env bash
# Scaling of the whole mesh stage (mesh, direct light, solve), two ways:
#  1. the Scaling benchmarks of penumbra_bench: occluders under one light and
#     an unoccluded, finely tessellated room (each configuration in its own
#     process, peak memory measured), written to out/scaling.json;
#  2. tools/scaling.py: `penumbra mesh` on generated scenes of 10^2 to 10^4
#     polygons and more (a room of boxes, a tessellated sphere, a room under
#     many small lights; tools/gen_scene.py), written to out/scaling/.
# Both fit the growth exponent b of time ~ n^b by least squares in log-log.
#   bash tools/scaling.sh                  # both; builds if needed
#   bash tools/scaling.sh --scenes-only --boxes 300,1000,3000 --sphere '' --lights ''
#   bash tools/scaling.sh --bench-only
# Options after the first go to tools/scaling.py (see its --help).
set -euo pipefail
mode=both
case "${1:-}" in
  --scenes-only) mode=scenes; shift ;;
  --bench-only) mode=bench; shift ;;
esac
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${BUILD_DIR:-$root/build}"
[ -x "$build/penumbra_bench" ] || bash "$root/tools/build.sh"
mkdir -p "$root/out"
if [ "$mode" = scenes ]; then
  exec python3 "$root/tools/scaling.py" "$@"
fi
json="$root/out/scaling.json"
"$build/penumbra_bench" --benchmark_filter='Scaling' --benchmark_format=json --benchmark_out="$json" \
  --benchmark_out_format=json > /dev/null
python3 - "$json" <<'PY'
import json, math, sys
runs = json.load(open(sys.argv[1]))["benchmarks"]
def fit(xs, ys):
    lx = [math.log(x) for x in xs]; ly = [math.log(max(y, 1e-9)) for y in ys]
    n = len(lx); mx = sum(lx) / n; my = sum(ly) / n
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sxx if sxx > 0 else float("nan")
for family, key in (("BM_ScalingOccluders", "occluders"), ("BM_ScalingTessellatedRoom", "polygons")):
    rs = [r for r in runs if r["name"].startswith(family + "/")]
    if not rs:
        continue
    print(f"\n{family} (x = {key})")
    cols = ["polygons", "vertices", "partial_pairs", "segments", "links", "rays", "mesh_s", "direct_s", "solve_s", "peak_MB"]
    print(f"{key:>10} {'total_s':>9} " + " ".join(f"{c:>12}" for c in cols))
    xs = [r[key] for r in rs]
    for r, x in zip(rs, xs):
        print(f"{x:10.0f} {r['real_time'] / 1e3:9.3f} " + " ".join(f"{r[c]:12.4g}" for c in cols))
    print("growth exponents (time ~ x^b): total %.2f, mesh %.2f, direct %.2f, solve %.2f, peak memory %.2f" % (
        fit(xs, [r["real_time"] for r in rs]), fit(xs, [r["mesh_s"] for r in rs]),
        fit(xs, [r["direct_s"] for r in rs]), fit(xs, [r["solve_s"] for r in rs]),
        fit(xs, [r["peak_MB"] for r in rs])))
PY
if [ "$mode" = both ]; then
  python3 "$root/tools/scaling.py" "$@"
fi
