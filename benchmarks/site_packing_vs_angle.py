"""Impact-site packing versus angle on a settled bed, with the paper's fixed start.

The paper fired every shot from one start 2.2 cm above the bed, so its sites move
about start_height / tan(angle) downrange with the angle, and explained bed AA
against bed BB by the packing of those sites (its Fig. 6: 0.74-0.76 below 45 deg).
The site packing is read from the bed before the impact, so this needs no impact:
each shot is aimed from the start exactly as ``dfem impact`` aims it
(:func:`dfem.impact.aim_from_start`, the scene's launch mode), and the site is the
analysis' own (:func:`dfem.analysis.impact_site_packing` on the bed's Set Voronoi).
Starts: the study's (``--start-x paper``) and, as replicates would, one and two
projectile radii either side.

    python benchmarks/site_packing_vs_angle.py BED [BED ...] [-o benchmarks/results/site_packing_vs_angle]

Writes ``<out>.json`` and ``<out>.png`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ANGLES = [20.0 + 5.0 * i for i in range(11)]


def site_packing(bed: Path, angles=ANGLES, offsets=(0, 1, -1, 2, -2)) -> dict:
    """Site packing (mean Set Voronoi packing of the site's grains) at each angle (deg) for
    starts at the study's start plus `offsets` projectile radii, on the bed file `bed`."""
    from dfem import paper
    from dfem.analysis import impact_site_packing, set_voronoi
    from dfem.impact import aim_from_start
    from dfem.io import open_run
    from dfem.scene import from_toml

    with open_run(bed) as b:
        scene = from_toml(b.scene_text)
        vertices = b.grain_vertices(-1)
        width = float(b.model.bin_width)
    t0 = time.monotonic()
    phi = set_voronoi(vertices, (0.0, width, 0.0))
    voronoi_s = time.monotonic() - t0
    r = 0.5 * scene.projectile.diameter
    start0 = paper.START_X_FRACTION * width
    rows = []
    for k in offsets:
        start = start0 + k * r
        for a in angles:
            sc = scene.copy()
            sc.projectile.aim_x, sc.projectile.start_x, sc.projectile.angle_deg = None, start, a
            try:
                aim, _ = aim_from_start(sc, vertices)
            except ValueError as e:
                rows.append({"start_x_m": start, "angle_deg": a, "aim_x_m": None, "site_packing": None, "error": str(e)})
                continue
            site = impact_site_packing(vertices, phi, aim, r, bin_bounds=(0.0, width, 0.0))
            rows.append({"start_x_m": start, "angle_deg": a, "aim_x_m": aim, "site_packing": site.mean_phi,
                         "site_grains": int(len(site.grains))})
    return {"bed": str(bed), "bed_label": Path(bed).stem, "launch_at": scene.projectile.launch_at,
            "start_height_m": scene.projectile.start_height, "radius_m": r, "study_start_x_m": start0,
            "voronoi_s": voronoi_s, "rows": rows}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("beds", nargs="+", type=Path)
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "benchmarks" / "results" / "site_packing_vs_angle")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = [site_packing(b) for b in args.beds]
    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4.2), squeeze=False)
    print(f"{'bed':>10} {'angle':>6} {'aim (study start)':>18} {'phi (study start)':>18} {'mean':>7} {'std':>7} {'min':>7} {'max':>7}")
    for res, ax in zip(results, axes[0]):
        by_angle = {}
        for row in res["rows"]:
            if row["site_packing"] is not None:
                by_angle.setdefault(row["angle_deg"], []).append(row)
        res["by_angle"] = []
        for a in sorted(by_angle):
            vals = np.array([r["site_packing"] for r in by_angle[a]])
            own = next((r for r in by_angle[a] if abs(r["start_x_m"] - res["study_start_x_m"]) < 1e-12), None)
            entry = {"angle_deg": a, "study_start_aim_x_m": own and own["aim_x_m"],
                     "study_start_site_packing": own and own["site_packing"], "mean": float(vals.mean()),
                     "std": float(vals.std(ddof=1)) if vals.size > 1 else None, "min": float(vals.min()),
                     "max": float(vals.max()), "starts": int(vals.size)}
            res["by_angle"].append(entry)
            print(f"{res['bed_label']:>10} {a:6.0f} {entry['study_start_aim_x_m'] or math.nan:18.4f} "
                  f"{entry['study_start_site_packing'] or math.nan:18.3f} {entry['mean']:7.3f} "
                  f"{entry['std'] or math.nan:7.3f} {entry['min']:7.3f} {entry['max']:7.3f}")
        starts = sorted({r["start_x_m"] for r in res["rows"]})
        for s in starts:
            pts = sorted((r["angle_deg"], r["site_packing"]) for r in res["rows"]
                         if r["start_x_m"] == s and r["site_packing"] is not None)
            if pts:
                own = abs(s - res["study_start_x_m"]) < 1e-12
                ax.plot(*zip(*pts), "o-" if own else ".-", lw=2 if own else 0.8, color="k" if own else "0.6",
                        label=f"start x = {s:.4f} m" + (" (the study's)" if own else ""))
        ax.axhspan(0.74, 0.76, color="tab:orange", alpha=0.2, label="paper, below 45 deg: 0.74-0.76")
        ax.set_xlabel("impact angle (deg)")
        ax.set_ylabel("impact-site packing fraction")
        ax.set_title(f"bed {res['bed_label']}: sites from a fixed start ({res['launch_at']} mode)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output.with_suffix(".png"), dpi=130)
    args.output.with_suffix(".json").write_text(json.dumps(results, indent=1))
    print(f"wrote {args.output.with_suffix('.json')} and .png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
