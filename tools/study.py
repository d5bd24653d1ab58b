#!/usr/bin/env python3
"""The accuracy-versus-time study: uniform against discontinuity
meshes, solver tolerances and the reference path tracer, per scene.

Two measurements, each against its own truth:

  direct  `penumbra mesh --bounces 0` (emission plus exact direct light only),
          scored by `penumbra error`: the lit mesh's interpolated radiosity
          against exact direct light at seeded random points over the
          receivers (L1, L2, max relative to the mean exact B; the same in
          the penumbra).
  full    `penumbra render` (converged solve, display at --render-spp) and
          `penumbra reference` at increasing spp, scored by `penumbra
          compare` against a converged path-traced reference (cached under
          OUT/ref/): mean relative error per pixel and over 8x8 blocks.

Time is the wall time of each command, run one at a time with --threads
(default 1, so figures do not depend on what else the machine runs as much;
commands under two seconds run three times, the least time kept); the stage
timings of `--report` go into the CSV beside it.

Writes OUT/study.csv, OUT/study.md (tables), OUT/study.png and .svg (log-log
error against time, one panel per scene and measurement).
"""
import argparse
import csv
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENES = ["cornell_box", "table_room", "box_on_floor", "rotated_triangle"]
# Closed rooms: the solve is quadratic in the elements (about 25 s for the
# Cornell box's 6 700 at one thread), so their full sweeps stop at the
# default element size; direct-only runs have no solve and go finer.
ROOMS = {"cornell_box", "table_room"}
DEFAULT_TOLERANCE = 1e-3  # penumbra mesh --tolerance default
REPEAT_BELOW_S = 2.0
# The time axis: CPU seconds of the command at --threads 1, which is its wall
# time on an idle machine and, unlike wall time, does not grow with what else
# a shared machine runs. Wall times and the report's stage times are in the CSV.
TIME = "cpu_s"


def log(msg):
    print(msg, flush=True)


# ---------------------------------------------------------------------------
# Sweeps: max-edge values as multiples of the scene's default (size / 24).

def sweeps(scene, quick):
    room = scene in ROOMS
    if quick:
        return {
            "direct_uniform": [4, 2, 1],
            "direct_disc": [4, 2, 1],
            "direct_notrim": [2],
            "direct_adaptive": [(2, 2)],
            "full_uniform": [4, 2, 1.5],
            "full_disc": [3, 1.5],
            "full_notrim": [],
            "full_adaptive": [],
            "tolerances": [1e-1, 1e-3],
            "tolerance_edge": 1.5,
            "spp": [1, 4, 16],
            "budgets": [0.5, 1],
            "mesh_tolerances": [4e-3, 1e-3],
        }
    return {
        "direct_uniform": [4, 3, 2, 1.5, 1, 0.7, 0.5],
        "direct_disc": [4, 2, 1, 0.7, 0.5],
        "direct_notrim": [4, 2, 1, 0.5],
        # (max-edge multiple, adaptive passes)
        "direct_adaptive": [(4, 2), (2, 2), (1, 2), (2, 4)],
        "full_uniform": [4, 3, 2, 1.5, 1.2, 1] if room else [4, 3, 2, 1.5, 1, 0.7, 0.5],
        "full_disc": [3, 2, 1.5, 1] if room else [3, 2, 1, 0.7, 0.5],
        "full_notrim": [1.5] if room else [1],
        "full_adaptive": [(3, 2)] if room else [(2, 2), (1, 2)],
        "tolerances": [1e-1, 1e-2, 1e-3, 1e-4],
        "tolerance_edge": 1.5 if room else 1,
        # Squares: the pixel loop rounds spp up to side x side.
        "spp": [1, 4, 9, 16, 36, 64, 144, 256],
        # --vertices N as multiples of the default uniform mesh's vertex count,
        # for the budgeted discontinuity mesh and the uniform mesh alike.
        "budgets": [0.5, 1, 2, 4],
        "mesh_tolerances": [4e-3, 2e-3, 1e-3, 5e-4],
    }


def edge(d, m):
    return float(f"{d * m:.4g}")


# ---------------------------------------------------------------------------

class Runner:
    def __init__(self, args):
        self.args = args
        self.exe = str(Path(args.exe).resolve())
        self.out = Path(args.out)
        self.failures = []
        self.memo = {}
        # Hierarchical radiosity is newer than the study: used where present.
        help_text = subprocess.run([self.exe, "mesh", "--help"], capture_output=True, text=True).stdout
        self.hierarchical = "hierarchical" in help_text

    def run(self, cmd, what, timed=False):
        """Runs penumbra with `cmd`; returns (wall s, CPU s, stdout) or None.
        CPU is user + system time of the command (commands run one at a
        time, so the children's rusage delta is this one's). A timed command
        under REPEAT_BELOW_S of CPU is run up to three times and the fastest
        attempt kept (the output is deterministic), so sub-second points are
        not mostly scheduler noise."""
        wall = cpu = math.inf
        for attempt in range(3 if timed else 1):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            p = subprocess.run([self.exe] + cmd, capture_output=True, text=True)
            w = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            c = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            if c < cpu:
                wall, cpu = w, c
            if p.returncode != 0 or cpu >= REPEAT_BELOW_S:
                break
        if p.returncode != 0:
            err = (p.stderr.strip().splitlines() or ["(no message)"])[-1]
            log(f"    FAILED ({p.returncode}) {what}: {err}")
            self.failures.append(f"{what}: {err}")
            return None
        return wall, cpu, p.stdout

    def reference(self, scene, obj):
        a = self.args
        ref_dir = self.out / "ref"
        ref_dir.mkdir(parents=True, exist_ok=True)
        ref = ref_dir / f"{scene}_{a.width}x{a.height}_{a.ref_spp}spp_seed1.exr"
        if ref.exists():
            log(f"  reference: cached {ref}")
            return ref
        log(f"  reference: path tracing {a.ref_spp} spp at {a.width}x{a.height} (cached for later runs) ...")
        r = self.run(["reference", str(obj), "-o", str(ref), "--spp", str(a.ref_spp), "--seed", "1",
                      "--width", str(a.width), "--height", str(a.height), "--quiet"], f"{scene} reference")
        if r is None:
            return None
        log(f"  reference: {r[0]:.1f} s")
        return ref

    def compare(self, exr, ref):
        r = self.run(["compare", str(exr), str(ref)], f"compare {exr}")
        if r is None:
            return {}
        vals = {}
        for line in r[2].splitlines():
            k, _, v = line.partition(" ")
            if v.split():
                vals[k] = float(v.split()[0])  # "worst_8x8_block 0.36 at 80 64": the value first
        return {"img_err": vals.get("mean_relative_error"),
                "img_err_blocks": vals.get("mean_relative_error_8x8_blocks"),
                "img_ratio": vals.get("mean_ratio")}


def report_fields(path):
    j = json.loads(Path(path).read_text())
    t = j["timings_s"]
    return {"elements": j["counts"]["elements"], "vertices": j["counts"]["vertices"],
            "t_load": t["load"], "t_mesh": t["mesh"], "t_direct": t["direct"], "t_solve": t["solve"],
            "t_render": t["render"], "t_total": t["total"], "iterations": j["solver"]["iterations"],
            "residual": j["solver"]["residual"]}


def mesh_flags(row):
    f = ["--mesh", row["mesh"]]
    if row.get("solver"):
        f += ["--solver", row["solver"]]
    if row.get("max_edge"):
        f += ["--max-edge", repr(row["max_edge"])]
    if row["mesh"] == "discontinuity":  # explicit: the default number of passes may change
        f += ["--adaptive", str(row.get("adaptive") or 0)]
    if row.get("trim") is False:
        f += ["--no-trim"]
    if row.get("tolerance") and row["tolerance"] != DEFAULT_TOLERANCE:
        f += ["--tolerance", repr(row["tolerance"])]
    if row.get("vertex_budget"):
        f += ["--vertices", str(row["vertex_budget"])]
    if row.get("mesh_tolerance"):
        f += ["--mesh-tolerance", repr(row["mesh_tolerance"])]
    return f


def tag_of(row):
    parts = [row["kind"], row["mesh"], f"e{row.get('max_edge')}"]
    if row.get("solver") and row["solver"] != "shooting":
        parts.append(row["solver"])
    if row.get("adaptive"):
        parts.append(f"a{row['adaptive']}")
    if row.get("trim") is False:
        parts.append("notrim")
    if row.get("tolerance") and row["tolerance"] != DEFAULT_TOLERANCE:
        parts.append(f"t{row['tolerance']:g}")
    if row.get("vertex_budget"):
        parts.append(f"v{row['vertex_budget']}")
    if row.get("mesh_tolerance"):
        parts.append(f"mt{row['mesh_tolerance']:g}")
    if row.get("spp") and row["kind"] == "pathtracer":
        parts = [row["kind"], f"spp{row['spp']}"]
    return "_".join(parts)


def run_direct(R, scene, obj, row, work):
    a = R.args
    tag = tag_of(row)
    ply, rep, ej = work / f"{tag}.ply", work / f"{tag}.report.json", work / f"{tag}.error.json"
    r = R.run(["mesh", str(obj), "-o", str(ply), "--bounces", "0", "--report", str(rep), "--quiet",
               "--threads", str(a.threads)] + mesh_flags(row), f"{scene} {tag}", timed=True)
    if r is None:
        return None
    row["wall_s"], row["cpu_s"] = r[0], r[1]
    row.update(report_fields(rep))
    e = R.run(["error", str(obj), str(ply), "--points", str(a.points), "--seed", "1", "--json", str(ej), "--quiet"],
              f"{scene} {tag} error")
    if e is None:
        return None
    j = json.loads(ej.read_text())
    o, p = j["overall"], j["penumbra"]
    row.update({"l1": o["l1"], "l2": o["l2"], "max": o["max"], "points": o["points"],
                "pen_l1": p["l1"], "pen_l2": p["l2"], "pen_max": p["max"], "pen_points": p["points"],
                "mean_exact_B": j["mean_exact_B_W_m2"]})
    if not a.keep:
        ply.unlink(missing_ok=True)
    return row


def run_full(R, scene, obj, row, work, ref):
    a = R.args
    tag = tag_of(row)
    exr, rep = work / f"{tag}.exr", work / f"{tag}.report.json"
    r = R.run(["render", str(obj), "-o", str(exr), "--width", str(a.width), "--height", str(a.height),
               "--spp", str(a.render_spp), "--report", str(rep), "--quiet", "--threads", str(a.threads)]
              + mesh_flags(row), f"{scene} {tag}", timed=True)
    if r is None:
        return None
    row["wall_s"], row["cpu_s"] = r[0], r[1]
    row.update(report_fields(rep))
    row.update(R.compare(exr, ref))
    if not a.keep:
        exr.unlink(missing_ok=True)
    return row


def run_pathtracer(R, scene, obj, row, work, ref):
    a = R.args
    exr = work / f"{tag_of(row)}.exr"
    # Seed 2: the reference used seed 1, and shared samples would hide error.
    r = R.run(["reference", str(obj), "-o", str(exr), "--spp", str(row["spp"]), "--seed", "2", "--width",
               str(a.width), "--height", str(a.height), "--quiet", "--threads", str(a.threads)],
              f"{scene} path tracer {row['spp']} spp", timed=True)
    if r is None:
        return None
    row["wall_s"], row["cpu_s"] = r[0], r[1]
    side = math.ceil(math.sqrt(row["spp"]))  # the pixel loop stratifies on a square grid
    row["spp_effective"] = side * side
    row.update(R.compare(exr, ref))
    if not a.keep:
        exr.unlink(missing_ok=True)
    return row


def probe(R, scene, obj, work):
    """The scene's default max-edge (size / 24) and the vertex count of its
    uniform mesh there, from the report of a cheap uniform direct-only run."""
    rep, ply = work / "probe.report.json", work / "probe.ply"
    r = R.run(["mesh", str(obj), "-o", str(ply), "--bounces", "0", "--mesh", "uniform", "--report", str(rep),
               "--quiet"], f"{scene} probe")
    ply.unlink(missing_ok=True)
    if r is None:
        return None, None
    j = json.loads(rep.read_text())
    return j["mesh"]["max_edge"], j["counts"]["vertices"]


def plan(scene, d, v0, quick, hierarchical):
    s = sweeps(scene, quick)
    rows = []

    def add(kind, method, mesh, m=None, **kw):
        row = {"scene": scene, "kind": kind, "method": method, "mesh": mesh}
        if m is not None:
            row["max_edge"] = edge(d, m)
            row["edge_multiple"] = m
        row.update(kw)
        rows.append(row)

    for m in s["direct_uniform"]:
        add("direct", "uniform", "uniform", m)
    for m in s["direct_disc"]:
        add("direct", "discontinuity", "discontinuity", m)
    for m in s["direct_notrim"]:
        add("direct", "discontinuity --no-trim", "discontinuity", m, trim=False)
    for m, n in s["direct_adaptive"]:
        add("direct", f"discontinuity --adaptive {n}", "discontinuity", m, adaptive=n)
    for b in s["budgets"]:
        n = int(round(v0 * b))
        add("direct", "discontinuity --vertices", "discontinuity", vertex_budget=n)
        add("direct", "uniform --vertices", "uniform", vertex_budget=n)
    for t in s["mesh_tolerances"]:
        add("direct", "discontinuity --mesh-tolerance", "discontinuity", mesh_tolerance=t)
    # Full runs name their solver: progressive shooting (where --tolerance
    # applies), and hierarchical radiosity where the executable has it.
    for m in s["full_uniform"]:
        add("full", "uniform", "uniform", m, solver="shooting")
    for m in s["full_disc"]:
        add("full", "discontinuity", "discontinuity", m, solver="shooting")
    for m in s["full_notrim"]:
        add("full", "discontinuity --no-trim", "discontinuity", m, trim=False, solver="shooting")
    for m, n in s["full_adaptive"]:
        add("full", f"discontinuity --adaptive {n}", "discontinuity", m, adaptive=n, solver="shooting")
    for t in s["tolerances"]:
        add("full", f"discontinuity, --tolerance sweep (max-edge {edge(d, s['tolerance_edge']):g})",
            "discontinuity", s["tolerance_edge"], tolerance=t, solver="shooting")
    if hierarchical:
        for m in s["direct_uniform"]:
            add("full", "uniform, hierarchical solver", "uniform", m, solver="hierarchical")
        for m in s["direct_disc"]:
            add("full", "discontinuity, hierarchical solver", "discontinuity", m, solver="hierarchical")
    for spp in s["spp"]:
        add("pathtracer", "path tracer", "none", spp=spp)
    return rows


# ---------------------------------------------------------------------------
# Output: CSV, Markdown tables, plots.

COLUMNS = ["scene", "kind", "method", "mesh", "solver", "max_edge", "edge_multiple", "adaptive", "trim", "tolerance",
           "vertex_budget", "mesh_tolerance", "spp",
           "spp_effective", "elements", "vertices", "cpu_s", "wall_s", "t_load", "t_mesh", "t_direct", "t_solve", "t_render", "t_total",
           "iterations", "residual", "l1", "l2", "max", "pen_l1", "pen_l2", "pen_max", "points", "pen_points",
           "mean_exact_B", "img_err", "img_err_blocks", "img_ratio", "pt_seconds_at_equal_error"]


def pt_time_at(pt_rows, err, key="img_err"):
    """Path-tracer time reaching `err`, interpolated log-log on its
    curve; past its last point extrapolated at error ~ time^-1/2 (returned
    as a negative number to mark the extrapolation)."""
    pts = sorted((r[TIME], r[key]) for r in pt_rows if r.get(key))
    if not pts or err is None:
        return None
    for (t0, e0), (t1, e1) in zip(pts, pts[1:]):
        if e1 <= err <= e0 and e0 > e1:
            f = (math.log(err) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    t, e = pts[-1]
    if err < e:
        return -t * (e / err) ** 2
    return pts[0][0]


def fmt(v, spec=".3g"):
    if v is None or v == "":
        return "—"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def write_markdown(path, rows, args, machine):
    L = [f"# Accuracy versus time ({'quick' if args.quick else 'full'} run)", "",
         f"Machine: {machine}. Commands run one at a time at `--threads {args.threads}` under `nice`; time is "
         f"the command's CPU time (its wall time on an idle machine; wall times on the shared machine beside it); "
         f"images {args.width}x{args.height}, radiosity displayed at {args.render_spp} spp; "
         f"reference path tracer {args.ref_spp} spp (seed 1), the path-tracer curve at seed 2; "
         f"`penumbra error` at {args.points} points.", ""]
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    L += ["## Direct light only (`mesh --bounces 0`, scored by `penumbra error`)", "",
          "L1 / L2 / max: |B_mesh - B_exact| relative to the mean exact B over all points; "
          "penumbra: points where a light is partly visible.", "",
          "| scene | mesh | max-edge | elements | CPU s | wall s | L1 | L2 | max | penumbra L1 | penumbra L2 | penumbra points |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in scenes:
        for r in rows:
            if r["scene"] == s and r["kind"] == "direct" and "l1" in r:
                L.append(f"| {s} | {r['method']} | {fmt(r.get('max_edge'), '.4g')} | {r['elements']} | "
                         f"{fmt(r['cpu_s'], '.2f')} | {fmt(r['wall_s'], '.2f')} | {fmt(r['l1'])} | {fmt(r['l2'])} | {fmt(r['max'])} | "
                         f"{fmt(r['pen_l1'])} | {fmt(r['pen_l2'])} | {r['pen_points']} |")
    L += ["", "## Error per vertex", "",
          "Least-squares slope of log L1 against log vertices per direct-only curve (an optimal linear mesh "
          "of a smooth light approaches −1; uniform meshes −1 only where the light is smooth everywhere).", "",
          "| scene | mesh | runs | vertices | slope, all | slope, penumbra |", "|---|---|---|---|---|---|"]
    for s in scenes:
        for method, sel in direct_curves(rows, s).items():
            if len(sel) >= 2:
                L.append(f"| {s} | {method} | {len(sel)} | {sel[0]['vertices']}–{sel[-1]['vertices']} | "
                         f"{fmt(slope(sel, 'l1'), '.2f')} | {fmt(slope(sel, 'pen_l1'), '.2f')} |")
    L += ["", "## Full solution (`render`) and path tracer against the converged reference", "",
          "Image error: mean relative error per pixel (Σ|a − b| / Σ|b|) and over 8×8 blocks. "
          "PT CPU s at equal error: CPU time the path tracer needs for the same per-pixel error "
          "(interpolated on its curve; `~` extrapolated as error ∝ time^−1/2).", "",
          "| scene | method | max-edge | tolerance | spp | elements | CPU s | wall s | solve s (wall) | iterations | "
          "error per pixel | 8×8 blocks | mean ratio | PT CPU s at equal error |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in scenes:
        for r in rows:
            if r["scene"] != s or r["kind"] not in ("full", "pathtracer") or r.get("img_err") is None:
                continue
            pt = r.get("pt_seconds_at_equal_error")
            pts = "—" if pt is None or r["kind"] == "pathtracer" else (f"~{-pt:.3g}" if pt < 0 else f"{pt:.3g}")
            L.append(f"| {s} | {r['method']} | {fmt(r.get('max_edge'), '.4g')} | {fmt(r.get('tolerance'), 'g')} | "
                     f"{fmt(r.get('spp_effective'))} | {fmt(r.get('elements'))} | {fmt(r['cpu_s'], '.2f')} | {fmt(r['wall_s'], '.2f')} | "
                     f"{fmt(r.get('t_solve'), '.2f')} | {fmt(r.get('iterations'))} | {fmt(r['img_err'], '.4f')} | "
                     f"{fmt(r['img_err_blocks'], '.4f')} | {fmt(r['img_ratio'], '.4f')} | {pts} |")
    L += ["", "EEE events are skipped by the mesher (not traced), so the discontinuity meshes lack the curved "
          "boundaries of shadows cast by two occluder edges together.", ""]
    Path(path).write_text("\n".join(L))


STYLE = {
    "uniform": ("tab:blue", "o"),
    "uniform --vertices": ("tab:gray", "o"),
    "discontinuity --vertices": ("tab:brown", "*"),
    "discontinuity --mesh-tolerance": ("tab:purple", "X"),
    "discontinuity": ("tab:red", "s"),
    "discontinuity --no-trim": ("tab:orange", "v"),
    "path tracer": ("black", "x"),
}


def style(method):
    if method in STYLE:
        return STYLE[method]
    if "adaptive" in method:
        return ("tab:green", "^") if "2" in method else ("tab:olive", "P")
    if "tolerance" in method:
        return ("tab:purple", "D")
    if method.startswith("uniform, hierarchical"):
        return ("tab:cyan", "o")
    if method.startswith("discontinuity, hierarchical"):
        return ("tab:pink", "s")
    return ("gray", ".")


def refinement(r):
    """Curves join their points in order of refinement (coarse to fine),
    not of time, so noisy timings show as such."""
    num = lambda k, default: default if r.get(k) in (None, "") else float(r[k])
    return (-num("max_edge", 0), num("adaptive", 0), -num("tolerance", DEFAULT_TOLERANCE), num("vertex_budget", 0),
            -num("mesh_tolerance", 0), num("spp", 0))


def slope(rows, key):
    """Least-squares slope of log(key) against log(vertices): an optimal
    linear mesh of a smooth light approaches -1 (error ~ 1/N)."""
    pts = [(math.log(r["vertices"]), math.log(r[key])) for r in rows if r.get(key) and r.get("vertices")]
    if len(pts) < 2:
        return None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return None if sxx == 0 else sum((x - mx) * (y - my) for x, y in pts) / sxx


def direct_curves(rows, scene):
    """Direct-only rows of a scene by method, coarse to fine."""
    out = {}
    for r in sorted(rows, key=refinement):
        if r["scene"] == scene and r["kind"] == "direct" and r.get("l1"):
            out.setdefault(r["method"], []).append(r)
    return out


def plot_per_vertex(ax, rows, scene):
    """Error against vertices, each curve's fitted slope in its label."""
    for method, sel in direct_curves(rows, scene).items():
        if len(sel) < 2:
            continue
        col, mk = style(method)
        v = [r["vertices"] for r in sel]
        k, k_all = slope(sel, "pen_l1"), slope(sel, "l1")
        ax.plot(v, [r["l1"] for r in sel], marker=mk, color=col, lw=1.4, ms=5,
                label=f"{method}: all" + (f" (slope {k_all:.2f})" if k_all is not None else ""))
        ax.plot(v, [r["pen_l1"] for r in sel], marker=mk, color=col, ls="--", lw=1.0, ms=4, mfc="none",
                label=f"{method}: penumbra" + (f" ({k:.2f})" if k is not None else ""))
    ax.set_title(f"{scene}: direct only, error per vertex", fontsize=9)
    ax.set_xlabel("vertices of the lit mesh")
    ax.set_ylabel("L1 error / mean exact B")


def plot(rows, out_base, args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    fig, axes = plt.subplots(3, len(scenes), figsize=(4.6 * len(scenes), 12.9), squeeze=False)
    for c, s in enumerate(scenes):
        ax = axes[0][c]
        for method in dict.fromkeys(r["method"] for r in rows if r["scene"] == s and r["kind"] != "direct"):
            pts = [(r[TIME], r["img_err"]) for r in sorted(rows, key=refinement)
                   if r["scene"] == s and r["method"] == method and r["kind"] != "direct" and r.get("img_err")]
            if not pts:
                continue
            col, mk = style(method)
            ax.plot(*zip(*pts), marker=mk, color=col, label=method, lw=1.4, ms=5)
        ax.set_title(f"{s}: full solution vs path-traced reference", fontsize=9)
        ax.set_xlabel(f"CPU time of the command at --threads {args.threads} (s)")
        ax.set_ylabel("mean relative error per pixel")
        ax = axes[1][c]
        for method in dict.fromkeys(r["method"] for r in rows if r["scene"] == s and r["kind"] == "direct"):
            sel = [(r[TIME], r["l1"], r["pen_l1"]) for r in sorted(rows, key=refinement)
                   if r["scene"] == s and r["method"] == method and r["kind"] == "direct" and r.get("l1")]
            if not sel:
                continue
            col, mk = style(method)
            t, l1, pen = zip(*sel)
            ax.plot(t, l1, marker=mk, color=col, label=f"{method}: all", lw=1.4, ms=5)
            ax.plot(t, pen, marker=mk, color=col, ls="--", label=f"{method}: penumbra", lw=1.0, ms=4, mfc="none")
        ax.set_title(f"{s}: direct only vs exact direct light", fontsize=9)
        ax.set_xlabel(f"CPU time of mesh --bounces 0 at --threads {args.threads} (s)")
        ax.set_ylabel("L1 error / mean exact B")
        plot_per_vertex(axes[2][c], rows, s)
        for ax in (axes[0][c], axes[1][c], axes[2][c]):
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=6.5)
    fig.suptitle(f"Penumbra accuracy versus time ({'quick' if args.quick else 'full'} study, "
                 f"--threads {args.threads}; EEE events skipped by the mesher)", fontsize=11)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(f"{out_base}.{ext}", dpi=110)
    log(f"wrote {out_base}.png and {out_base}.svg")


def read_csv(path):
    """The rows of a study.csv, numbers as numbers, empty cells dropped."""
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row = {}
            for k, v in raw.items():
                if v == "":
                    continue
                try:
                    row[k] = int(v)
                except ValueError:
                    try:
                        row[k] = float(v)
                    except ValueError:
                        row[k] = {"True": True, "False": False}.get(v, v)
            rows.append(row)
    return rows


def machine():
    cpu = "unknown CPU"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    osname = ""
    try:
        for line in open("/etc/os-release"):
            if line.startswith("PRETTY_NAME="):
                osname = line.split("=", 1)[1].strip().strip('"')
    except OSError:
        pass
    return f"{os.cpu_count()}-core {cpu}, {osname}"


# ---------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a few points per curve (smoke run)")
    ap.add_argument("--scenes", default=",".join(DEFAULT_SCENES),
                    help="comma-separated scene names under scenes/ (or OBJ paths); default: %(default)s")
    ap.add_argument("--exe", default=os.environ.get("PENUMBRA", str(ROOT / "build" / "penumbra")),
                    help="the penumbra executable (default: $PENUMBRA or build/penumbra)")
    ap.add_argument("--out", default=str(ROOT / "out" / "study"), help="output folder (default: out/study)")
    ap.add_argument("--threads", type=int, default=1, help="--threads of every timed command (default 1)")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=128)
    ap.add_argument("--render-spp", type=int, default=16, help="display samples per pixel of render")
    ap.add_argument("--ref-spp", type=int, default=None, help="reference spp (default 4096; quick 1024)")
    ap.add_argument("--points", type=int, default=None, help="penumbra error points (default 20000; quick 5000)")
    ap.add_argument("--keep", action="store_true", help="keep the lit meshes and images of every run")
    ap.add_argument("--replot", action="store_true",
                    help="only redraw OUT/study.md and the plots from OUT/study.csv (pass the run's other options)")
    args = ap.parse_args()
    if args.ref_spp is None:
        args.ref_spp = 1024 if args.quick else 4096
    if args.points is None:
        args.points = 5000 if args.quick else 20000
    out = Path(args.out)
    if args.replot:
        rows = read_csv(out / "study.csv")
        write_markdown(out / "study.md", rows, args, machine())
        plot(rows, str(out / "study"), args)
        return
    if not Path(args.exe).exists():
        sys.exit(f"study: no executable at {args.exe} (build first: bash tools/build.sh, or pass --exe)")

    R = Runner(args)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    all_rows = []
    scenes = [s for s in args.scenes.split(",") if s]
    for si, name in enumerate(scenes):
        obj = Path(name) if name.endswith(".obj") else ROOT / "scenes" / f"{name}.obj"
        scene = obj.stem
        if not obj.exists():
            sys.exit(f"study: no scene {obj}")
        log(f"[{si + 1}/{len(scenes)}] {scene}")
        work = out / "runs" / scene
        work.mkdir(parents=True, exist_ok=True)
        d, v0 = probe(R, scene, obj, work)
        ref = R.reference(scene, obj)
        if d is None or ref is None:
            continue
        rows = plan(scene, d, v0, args.quick, R.hierarchical)
        log(f"  default max-edge {d:.4g}; {len(rows)} runs")
        for k, row in enumerate(rows):
            label = f"{row['kind']:10s} {row['method']}" + (f" max-edge {row['max_edge']:g}" if "max_edge" in row else "") \
                + (f" tolerance {row['tolerance']:g}" if row.get("tolerance") else "") \
                + (f" {row['spp']} spp" if row.get("spp") else "")
            key = (scene, tag_of(row))
            if key in R.memo:  # the same command in two curves (the default tolerance)
                done = dict(R.memo[key], method=row["method"], tolerance=row.get("tolerance"))
            elif row["kind"] == "direct":
                done = run_direct(R, scene, obj, dict(row), work)
            elif row["kind"] == "full":
                done = run_full(R, scene, obj, dict(row), work, ref)
            else:
                done = run_pathtracer(R, scene, obj, dict(row), work, ref)
            if done is None:
                continue
            R.memo[key] = done
            if done["kind"] == "direct":
                fig = f"L1 {done['l1']:.4g} penumbra L1 {done['pen_l1']:.4g} ({done['elements']} elements)"
            else:
                fig = f"image error {fmt(done.get('img_err'), '.4f')} blocks {fmt(done.get('img_err_blocks'), '.4f')}" \
                    + (f" ({done['elements']} elements)" if done.get("elements") else "")
            log(f"  [{k + 1}/{len(rows)}] {label}: {done['cpu_s']:.2f} s CPU ({done['wall_s']:.2f} s wall), {fig}")
            all_rows.append(done)
        pt = [r for r in all_rows if r["scene"] == scene and r["kind"] == "pathtracer"]
        for r in all_rows:
            if r["scene"] == scene and r["kind"] == "full":
                r["pt_seconds_at_equal_error"] = pt_time_at(pt, r.get("img_err"))
        log(f"  {scene} done; {time.perf_counter() - t_start:.0f} s so far")

    with open(out / "study.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in all_rows:
            w.writerow(r)
    log(f"wrote {out / 'study.csv'} ({len(all_rows)} rows)")
    write_markdown(out / "study.md", all_rows, args, machine())
    log(f"wrote {out / 'study.md'}")
    if all_rows:
        plot(all_rows, str(out / "study"), args)
    log(f"study finished in {time.perf_counter() - t_start:.0f} s")
    if R.failures:
        log(f"{len(R.failures)} runs failed:")
        for f in R.failures:
            log(f"  {f}")
        sys.exit(1)


if __name__ == "__main__":
    main()
