"""What the closed-form free flight (``run.ballistic_approach``) saves the paper's study.

For every shot of the study's grids (the map, 11 angles x 13 speeds, on each of its two
beds, and the two sub-surface series on one), fired from the paper's start (``--start-x
paper``, as ``dfem study`` does) into a settled bed: the free flight an impact computes in
closed form (:func:`dfem.impact.closed_form_flight`, up to ``run.approach_gap`` from the
bed), the whole-bed steps that flight would have cost (at the bed's stable step), and the
wall time they would have taken at the engine's measured cost per grain-step (the paper
bed's impact on 2 threads, ``benchmarks/results/engine_paper_AA.json``: the median of its
rounds). A computation, not a timing: it runs in seconds.

Writes benchmarks/results/flight.json and prints the table.

    python benchmarks/bench_flight.py [--bed benchmarks/beds/paper_AA.h5]
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "flight.json"
ENGINE = ROOT / "benchmarks" / "results" / "engine_paper_AA.json"


def main() -> int:
    from dfem.impact import aim_from_start, closed_form_flight
    from dfem.io import open_run
    from dfem.scene import from_toml
    from dfem.study import PAPER_MAP_ANGLES, PAPER_MAP_SPEEDS, PAPER_SERIES_ANGLES, PAPER_SERIES_SPEEDS
    from dfem.sweep import parse_values

    ap = argparse.ArgumentParser()
    ap.add_argument("--bed", type=Path, default=ROOT / "benchmarks" / "beds" / "paper_AA.h5")
    args = ap.parse_args()
    with open_run(args.bed) as b:
        scene, vertices, grains = from_toml(b.scene_text), b.grain_vertices(-1), int(b.summary["grains"])
        dt = float(b.summary["dt_s"])  # the bed's stable step, which its impacts keep (the grains set it)
    runs = json.loads(ENGINE.read_text())["runs"]
    ns = statistics.median(r["ns_per_grain_step"] for r in runs if r["threads"] == 2 and not r["grains_rigid"])
    start_x = 0.40625 * scene.bed.width  # dfem study --start-x paper
    grids = {"map (one bed)": (PAPER_MAP_ANGLES, PAPER_MAP_SPEEDS, 2), "series": (PAPER_SERIES_ANGLES, PAPER_SERIES_SPEEDS, 1)}
    rows, shots = [], []
    for name, (angles, speeds, beds) in grids.items():
        flights = []
        for a in parse_values(angles):
            for v in parse_values(speeds):
                sc = scene.copy()
                sc.projectile.angle_deg, sc.projectile.speed = float(a), float(v)
                sc.projectile.start_x, sc.projectile.aim_x = start_x, None
                _, (plan, *_) = aim_from_start(sc, vertices)
                f = closed_form_flight(sc, plan, vertices)
                flights.append(f)
                shots.append({"grid": name, "angle_deg": float(a), "speed_m_s": float(v), "flight_s": f})
        f = np.array(flights)
        rows.append({"grid": name, "beds": beds, "shots": len(f), "flight_min_s": float(f.min()), "flight_median_s": float(np.median(f)),
                     "flight_max_s": float(f.max()), "flight_sum_s": float(f.sum()), "steps_saved": float(f.sum() / dt),
                     "hours_saved": float(f.sum() / dt * grains * ns * 1e-9 / 3600)})
    total = {k: sum(r[k] * r["beds"] for r in rows) for k in ("shots", "flight_sum_s", "steps_saved", "hours_saved")}
    out = {"what": "free flight computed in closed form over the paper's study grids (benchmarks/bench_flight.py)",
           "bed": str(args.bed.relative_to(ROOT) if args.bed.is_relative_to(ROOT) else args.bed), "grains": grains, "dt_s": dt,
           "engine_ns_per_grain_step_2_threads": ns, "approach_gap_m": scene.run.approach_gap, "rows": rows, "study": total,
           "shots": shots}
    RESULTS.write_text(json.dumps(out, indent=1))
    print(f"bed {out['bed']}: {grains} grains, dt {dt:.3g} s, engine {ns:.0f} ns per grain-step on 2 threads")
    print(f"{'grid':16s} {'beds':>4s} {'shots':>5s} {'flight per shot (ms): min / median / max':>42s} {'sum (s)':>8s} "
          f"{'steps saved':>12s} {'hours saved':>11s}")
    for r in rows:
        spread = f"{r['flight_min_s'] * 1e3:.1f} / {r['flight_median_s'] * 1e3:.1f} / {r['flight_max_s'] * 1e3:.1f}"
        print(f"{r['grid']:16s} {r['beds']:4d} {r['shots']:5d} {spread:>42s} {r['flight_sum_s']:8.3f} {r['steps_saved']:12.3g} "
              f"{r['hours_saved']:11.2f}")
    print(f"{'study':16s} {'':4s} {total['shots']:5d} {'':>42s} {total['flight_sum_s']:8.3f} {total['steps_saved']:12.3g} "
          f"{total['hours_saved']:11.2f}")
    print(f"wrote {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
