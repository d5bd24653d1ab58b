#!/usr/bin/env python3
"""Scaling of the whole `penumbra mesh` run on generated scenes.

Generates each scene with tools/gen_scene.py (a room of boxes, a tessellated
sphere on a floor, a room of boxes under many small lights) at increasing
polygon counts, runs `penumbra mesh --report` on it (default settings, one
run at a time) and records wall and CPU time, peak memory (the child's
rusage), the report's stage times, vertices and links. The growth exponent b
of time ~ polygons^b is fitted by least squares in log-log over the sizes of
each family from 300 polygons up. A run that exceeds --timeout is recorded
as such and ends its family.

Writes OUT/scaling.csv, OUT/scaling.md (the table and the exponents) and
OUT/scaling.svg (time against polygons, log-log).

  python3 tools/scaling.py                      # default sizes, out/scaling/
  python3 tools/scaling.py --boxes 300,1000 --sphere '' --lights ''
"""
import argparse, csv, json, math, os, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIELDS = ["kind", "polygons", "status", "wall_s", "cpu_s", "peak_MB", "mesh_s", "direct_s", "solve_s",
          "vertices", "elements", "links", "partial_pairs"]


def sizes(text):
    return [int(x) for x in text.split(",") if x.strip()]


def run_one(args, kind, n):
    base = os.path.join(args.out, f"{kind}_{n}")
    subprocess.run([sys.executable, os.path.join(ROOT, "tools", "gen_scene.py"), kind, str(n), base + ".obj"],
                   check=True, stdout=subprocess.DEVNULL)
    cmd = [args.penumbra, "mesh", base + ".obj", "-o", base + ".ply", "--report", base + ".json", "--quiet",
           "--threads", str(args.threads)]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd)
    status = "ok"
    while True:
        pid, code, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.monotonic() - t0 > args.timeout:
            proc.kill()
            pid, code, usage = os.wait4(proc.pid, 0)
            status = f"> {args.timeout:.0f} s"
            break
        time.sleep(0.05)
    wall = time.monotonic() - t0
    if status == "ok" and code != 0:
        status = f"exit {code >> 8 if code & 0xff == 0 else 'signal %d' % (code & 0x7f)}"
    row = {"kind": kind, "status": status, "wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
           "peak_MB": usage.ru_maxrss / 1024.0}
    with open(base + ".obj") as f:
        row["polygons"] = sum(1 for line in f if line.startswith("f "))
    if status == "ok":
        r = json.load(open(base + ".json"))
        t, c, s = r["timings_s"], r["counts"], r["solver"]
        row.update(mesh_s=t["mesh"], direct_s=t["direct"], solve_s=t["solve"], vertices=c["vertices"],
                   elements=c["elements"], links=s["links"], partial_pairs=c["pairs"]["partial"])
    for ext in (".ply",):  # the lit meshes are large and not needed after the run
        if os.path.exists(base + ext):
            os.remove(base + ext)
    return row


def fit(xs, ys):
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y and y > 0]
    if len(pts) < 2:
        return float("nan")
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx > 0 else float("nan")


def cell(v):
    if v is None or v == "":
        return "—"
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"
    return f"{v:,}" if isinstance(v, int) else str(v)


def table(rows):
    out = ["| scene | polygons | status | wall s | CPU s | peak MB | mesh s | direct s | solve s | vertices | links |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append("| " + " | ".join(cell(r.get(k)) for k in ["kind", "polygons", "status", "wall_s", "cpu_s", "peak_MB",
                                                              "mesh_s", "direct_s", "solve_s", "vertices", "links"]) + " |")
    out.append("")
    out.append("Growth exponents b of y ~ polygons^b, over the finished sizes from 300 polygons up:")
    out.append("")
    out.append("| scene | wall | CPU | mesh | direct | solve | peak memory | vertices | links |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for kind in dict.fromkeys(r["kind"] for r in rows):
        sel = [r for r in rows if r["kind"] == kind and r["status"] == "ok" and r["polygons"] >= 300]
        xs = [r["polygons"] for r in sel]
        fits = [fit(xs, [r.get(k) for r in sel])
                for k in ["wall_s", "cpu_s", "mesh_s", "direct_s", "solve_s", "peak_MB", "vertices", "links"]]
        out.append(f"| {kind} | " + " | ".join("—" if math.isnan(b) else f"{b:.2f}" for b in fits) + " |")
    return "\n".join(out) + "\n"


def svg(rows, path):
    """Wall time against polygons, log-log, one polyline per scene family."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return
    W, H, L, B = 640, 420, 70, 50
    xs = [r["polygons"] for r in ok]
    ys = [r["wall_s"] for r in ok]
    x0, x1 = math.floor(math.log10(min(xs))), math.ceil(math.log10(max(xs)) + 1e-9)
    y0, y1 = math.floor(math.log10(min(ys))), math.ceil(math.log10(max(ys)) + 1e-9)
    x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
    px = lambda x: L + (math.log10(x) - x0) / (x1 - x0) * (W - L - 20)
    py = lambda y: H - B - (math.log10(y) - y0) / (y1 - y0) * (H - B - 30)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
             f'<rect width="{W}" height="{H}" fill="white"/>',
             f'<text x="{W / 2}" y="18" text-anchor="middle">penumbra mesh: wall time against polygons (log-log)</text>']
    for e in range(x0, x1 + 1):
        parts.append(f'<line x1="{px(10 ** e)}" y1="30" x2="{px(10 ** e)}" y2="{H - B}" stroke="#ddd"/>')
        parts.append(f'<text x="{px(10 ** e)}" y="{H - B + 16}" text-anchor="middle">10^{e}</text>')
    for e in range(y0, y1 + 1):
        parts.append(f'<line x1="{L}" y1="{py(10 ** e)}" x2="{W - 20}" y2="{py(10 ** e)}" stroke="#ddd"/>')
        parts.append(f'<text x="{L - 6}" y="{py(10 ** e) + 4}" text-anchor="end">{10.0 ** e:g} s</text>')
    parts.append(f'<text x="{W / 2}" y="{H - 12}" text-anchor="middle">polygons</text>')
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    for i, kind in enumerate(dict.fromkeys(r["kind"] for r in ok)):
        pts = [(px(r["polygons"]), py(r["wall_s"])) for r in ok if r["kind"] == kind]
        c = colours[i % len(colours)]
        parts.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="' +
                     " ".join(f"{x:.1f},{y:.1f}" for x, y in pts) + '"/>')
        parts += [f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{c}"/>' for x, y in pts]
        parts.append(f'<text x="{L + 10}" y="{40 + 16 * i}" fill="{c}">{kind}</text>')
    parts.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(parts) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--boxes", type=sizes, default=sizes("100,300,1000,3000"))
    ap.add_argument("--sphere", type=sizes, default=sizes("300,1000,3000,10000"))
    ap.add_argument("--lights", type=sizes, default=sizes("300,1000"))
    ap.add_argument("--threads", type=int, default=0, help="penumbra --threads (0: all cores)")
    ap.add_argument("--timeout", type=float, default=600, help="seconds per run")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "scaling"))
    ap.add_argument("--penumbra", default=os.path.join(os.environ.get("BUILD_DIR", os.path.join(ROOT, "build")), "penumbra"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rows = []
    for kind, ns in (("boxes", args.boxes), ("sphere", args.sphere), ("lights", args.lights)):
        for n in ns:
            row = run_one(args, kind, n)
            rows.append(row)
            print(f"{kind:7s} {row['polygons']:7d} polygons: {row['status']}, {row['wall_s']:.1f} s wall, "
                  f"{row['peak_MB']:.0f} MB", file=sys.stderr, flush=True)
            if row["status"] != "ok":
                break
    with open(os.path.join(args.out, "scaling.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(rows)
    md = table(rows)
    with open(os.path.join(args.out, "scaling.md"), "w") as f:
        f.write(md)
    svg(rows, os.path.join(args.out, "scaling.svg"))
    print(md)


if __name__ == "__main__":
    main()
