"""What accuracy costs in time on the study's own output: one reduced map per fidelity preset.

The same grid of impacts (angles x speeds x replicates, replicates aimed one
projectile radius apart) is swept on the shipped settled ``small`` bed at each
fidelity preset (``fidelity = "fast" | "balanced" | "reference"``, see
``dfem.scene.FIDELITY``), with :func:`dfem.sweep.sweep`. For each preset: the
sweep's wall time and the sum of the runs' wall times (one engine thread each),
the class agreement with ``reference`` (the fraction of runs, same cell and
replicate, with the same class), the crater-depth difference from
``reference`` per cell (mean over the replicates) in units of the replicate
scatter (the reference's replicate standard deviation pooled over the cells:
|difference| / scatter below 1 is within the ensemble's own spread), and the
rms difference of the same run (same cell, replicate and aim) in mm.

The issue's grid is the default (1-7 m/s by 1 x 20-70 degrees by 10, 3
replicates: 126 runs per preset, several CPU hours per preset on this machine).
A reduced grid is given on the command line; the run that was actually made is
written into the JSON (``grid``) and docs/accuracy.md.

Writes benchmarks/results/presets.json, a plot benchmarks/results/presets.png and
prints the table.

    python benchmarks/bench_presets.py [--angles 20:70:10] [--speeds 1:7:1] [--replicates 3]
        [--duration S] [--start-height M] [--workers N] [--keep DIR]
"""

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PRESETS = ("fast", "balanced", "reference")


def _f(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def compare(rows_by_preset: dict) -> dict:
    """Per preset: class agreement with reference and crater-depth differences per cell (m and
    in units of the reference's pooled replicate scatter)."""
    ref = {r["run_id"]: r for r in rows_by_preset["reference"] if r["status"] == "ok"}
    cells_ref: dict = {}
    for r in ref.values():
        cells_ref.setdefault((float(r["angle_deg"]), float(r["speed_m_s"])), []).append(_f(r["crater_depth_m"]))
    stds = [np.std([d for d in v if d is not None], ddof=1) for v in cells_ref.values() if sum(d is not None for d in v) >= 2]
    scatter = float(np.sqrt(np.mean(np.square(stds)))) if stds else float("nan")
    out = {"scatter_m": scatter, "presets": {}}
    for name, rows in rows_by_preset.items():
        ok = [r for r in rows if r["status"] == "ok"]
        both = [r for r in ok if r["run_id"] in ref]
        agree = sum(r["class"] == ref[r["run_id"]]["class"] for r in both)
        cells: dict = {}
        for r in ok:
            cells.setdefault((float(r["angle_deg"]), float(r["speed_m_s"])), []).append(_f(r["crater_depth_m"]))
        diffs = []
        for cell, depths in sorted(cells.items()):
            a = [d for d in depths if d is not None]
            b = [d for d in cells_ref.get(cell, []) if d is not None]
            if a and b:
                diffs.append({"angle_deg": cell[0], "speed_m_s": cell[1], "mean_depth_m": float(np.mean(a)),
                              "reference_mean_depth_m": float(np.mean(b)), "difference_m": float(np.mean(a) - np.mean(b)),
                              "difference_over_scatter": float((np.mean(a) - np.mean(b)) / scatter) if scatter > 0 else None})
        z = [abs(d["difference_over_scatter"]) for d in diffs if d["difference_over_scatter"] is not None]
        paired = [_f(r["crater_depth_m"]) - _f(ref[r["run_id"]]["crater_depth_m"]) for r in both
                  if _f(r["crater_depth_m"]) is not None and _f(ref[r["run_id"]]["crater_depth_m"]) is not None]
        walls = [float(r["wall_time_s"]) for r in rows if r.get("wall_time_s") is not None]
        bal = [_f(r["energy_balance_relative_max"]) for r in ok if _f(r["energy_balance_relative_max"]) is not None]
        out["presets"][name] = {
            "runs": len(rows), "ok": len(ok), "failed": len(rows) - len(ok),
            "classes": {c: sum(r["class"] == c for r in ok) for c in sorted({r["class"] for r in ok if r["class"]})},
            "class_agreement": agree / len(both) if both else None,
            "crater_depth_cells": diffs,
            "median_abs_difference_over_scatter": float(np.median(z)) if z else None,
            "max_abs_difference_over_scatter": float(np.max(z)) if z else None,
            # the same run (cell, replicate, aim) at this preset and at reference
            "paired_rms_difference_m": float(np.sqrt(np.mean(np.square(paired)))) if paired else None,
            "paired_max_abs_difference_m": float(np.max(np.abs(paired))) if paired else None,
            "run_wall_s_sum": float(np.sum(walls)), "run_wall_s_mean": float(np.mean(walls)) if walls else None,
            "energy_balance_max": float(np.max(bal)) if bal else None,
        }
    return out


def plot(result: dict, path: Path) -> None:
    """Crater depth at each preset against the reference's (per cell), and the time each preset took."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    colours = {"fast": "tab:orange", "balanced": "tab:blue", "reference": "tab:green"}
    lo, hi = math.inf, -math.inf
    for name, p in result["comparison"]["presets"].items():
        cells = p["crater_depth_cells"]
        x = [1e3 * c["reference_mean_depth_m"] for c in cells]
        y = [1e3 * c["mean_depth_m"] for c in cells]
        if x:
            lo, hi = min(lo, *x, *y), max(hi, *x, *y)
        ax.plot(x, y, "o", color=colours.get(name), label=name, alpha=0.8)
    if lo < hi:
        s = 1e3 * result["comparison"]["scatter_m"]
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        if s == s:
            ax.fill_between([lo, hi], [lo - s, hi - s], [lo + s, hi + s], color="0.85", label="± replicate scatter")
    ax.set_xlabel("reference crater depth, mm (cell mean)")
    ax.set_ylabel("preset crater depth, mm (cell mean)")
    ax.legend()
    names = list(result["comparison"]["presets"])
    walls = [result["comparison"]["presets"][n]["run_wall_s_mean"] or 0 for n in names]
    bars = bx.bar(names, walls, color=[colours.get(n) for n in names])
    for b, n in zip(bars, names):
        p = result["comparison"]["presets"][n]
        z = p["median_abs_difference_over_scatter"]
        agree = p["class_agreement"]
        bx.annotate(f"classes {100 * agree:.0f} %\n|Δdepth| {z:.2f} σ" if agree is not None and z is not None else "",
                    (b.get_x() + b.get_width() / 2, b.get_height()), ha="center", va="bottom", fontsize=8)
    bx.set_ylabel("wall time per run, s (one engine thread)")
    bx.set_ylim(0, 1.3 * max(walls + [1e-9]))
    g = result["grid"]
    fig.suptitle(f"small bed, {len(g['angles'])} angles x {len(g['speeds'])} speeds x {g['replicates']} replicates, "
                 f"{g['duration_s']:g} s impacts")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main():
    from dfem.cli import packaged_small_bed
    from dfem.scene import from_dict, preset
    from dfem.sweep import parse_values, read_results, sweep

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angles", default="20:70:10", help="degrees (default the issue's 20:70:10)")
    ap.add_argument("--speeds", default="1:7:1", help="m/s (default the issue's 1:7:1)")
    ap.add_argument("--replicates", type=int, default=3)
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--duration", type=float, help="s per impact (default the scene's run.duration)")
    ap.add_argument("--start-height", type=float, help="m above the surface at the start (default the scene's)")
    ap.add_argument("--frame-interval", type=float, default=0.05, help="s between frames (default 0.05: the row needs few)")
    ap.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    ap.add_argument("--scheduler", help="a running Dask scheduler instead")
    ap.add_argument("--keep", help="directory for the sweeps (kept; default a temporary one); rerunning resumes")
    ap.add_argument("-o", "--output", default=str(RESULTS / "presets.json"))
    ap.add_argument("--reanalyse", action="store_true",
                    help="recompute the comparison, table and plot from the rows already in --output (no runs)")
    args = ap.parse_args()
    out = Path(args.output)
    if args.reanalyse:
        result = json.loads(out.read_text())
        result["comparison"] = compare(result["rows"])
        _write(result, out, list(result["rows"]))
        return
    presets = [p.strip() for p in args.presets.split(",")]
    if "reference" not in presets:
        sys.exit("--presets: must include reference (the others are compared with it)")
    over = {"outputs": {"frame_interval": args.frame_interval}, "effects": {"stress_output": False}}
    if args.duration is not None:
        over["run"] = {"duration": args.duration}
    if args.start_height is not None:
        over["projectile"] = {"start_height": args.start_height}
    bed = packaged_small_bed()
    tmp = None if args.keep else tempfile.TemporaryDirectory()
    root = Path(args.keep or tmp.name)
    rows, sweeps = {}, {}
    try:
        for name in presets:
            scene = from_dict({**over, "fidelity": name}, base=preset("small"))
            t = time.monotonic()
            report = sweep([bed], args.angles, args.speeds, root / name, replicates=args.replicates, scene=scene,
                           scheduler=args.scheduler, n_workers=args.workers)
            sweeps[name] = {"wall_s": time.monotonic() - t, "ran": report.ran, "skipped": report.skipped,
                            "dt_safety": scene.numerics.dt_safety, "contact_resolution": scene.numerics.contact_resolution,
                            "local_damping": scene.numerics.local_damping, "refinement": scene.projectile.refinement,
                            "penalty_scale": scene.numerics.penalty_scale}
            rows[name] = read_results(root / name / "results.csv")
            print(f"{name}: {report.ok} ok, {report.failed} failed in {sweeps[name]['wall_s']:.0f} s", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    scene = from_dict(over, base=preset("small"))
    result = {
        "bed": "small (shipped, python/dfem/data/small_bed.h5)",
        "grid": {"angles": parse_values(args.angles, "angles"), "speeds": parse_values(args.speeds, "speeds"),
                 "replicates": args.replicates, "aim_spacing_m": 0.5 * scene.projectile.diameter,
                 "duration_s": scene.run.duration, "start_height_m": scene.projectile.start_height,
                 "frame_interval_s": scene.outputs.frame_interval},
        "sweeps": sweeps,
        "comparison": compare(rows),
        "rows": rows,
    }
    _write(result, out, presets)


def _nan(x):
    return float("nan") if x is None else x


def _write(result: dict, out: Path, presets: list) -> None:
    """Writes the JSON and the plot, prints the table."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    plot(result, out.with_suffix(".png"))
    sweeps = result["sweeps"]
    c = result["comparison"]
    print(f"\nreplicate scatter of the reference's crater depth: {1e3 * c['scatter_m']:.3f} mm")
    print(f"{'preset':10s} {'sweep s':>8s} {'s/run':>7s} {'x bal.':>7s} {'classes = ref':>14s} {'|Δdepth|/σ med':>15s} "
          f"{'max':>6s} {'same run rms mm':>16s} {'balance':>8s}")
    base = c["presets"].get("balanced", {}).get("run_wall_s_mean")
    for name in presets:
        p = c["presets"][name]
        ratio = p["run_wall_s_mean"] / base if base and p["run_wall_s_mean"] else float("nan")
        agree = "n/a" if p["class_agreement"] is None else f"{100 * p['class_agreement']:.0f} %"
        med = p["median_abs_difference_over_scatter"]
        mx = p["max_abs_difference_over_scatter"]
        print(f"{name:10s} {sweeps[name]['wall_s']:8.0f} {p['run_wall_s_mean'] or float('nan'):7.1f} {ratio:7.2f} {agree:>14s} "
              f"{med if med is not None else float('nan'):15.2f} {mx if mx is not None else float('nan'):6.2f} "
              f"{_nan(p['paired_rms_difference_m']) * 1e3:16.3f} {_nan(p['energy_balance_max']):8.1e}")
    print(f"written: {out}, {out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
