"""Set Voronoi: speed on the paper-sized bed, accuracy against exact answers.

Run:  PYTHONPATH=python python benchmarks/bench_packing.py [--quick]

1. Speed. A synthetic bed like the paper's (sec. 2): ~8,500 right triangles with
   3 mm legs filling 0.32 m x 0.16 m (two triangles per lattice cell, a square
   split along its diagonal with a 0.09 mm gap, tilted by up to 7 deg, packing
   ~0.74), tessellated with the defaults and at other spacings, one thread.
   Target: < 10 s at the defaults.
2. Accuracy on a tiling: one triangle per node of a square lattice, phi known
   analytically ((a^2/2) / L^2). By symmetry the answer is exact at any
   spacing; the table shows it is (errors ~1e-15).
3. Accuracy against the exact Set Voronoi, where the spacing does matter:
   randomly oriented triangles (with gaps, and grown until they touch), the
   exact cells rasterised from the definition (each pixel belongs to the grain
   whose boundary is nearest). RMS and max relative cell-area error versus
   spacing and shrink factor.

Writes benchmarks/results/packing.json (atomically) and prints tables.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, honestly
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import shapely  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "python"))

from dfem.analysis import defaults, grain_areas, set_voronoi  # noqa: E402
from dfem.analysis.geometry import grain_centroids, sample_edges  # noqa: E402

LEG = defaults.GRAIN_LEG
RESULTS = os.path.join(os.path.dirname(__file__), "results", "packing.json")


def paper_bed(seed=0, leg=LEG, width=defaults.BED_LENGTH, depth=defaults.BED_DEPTH):
    """~8,500 right triangles in width x depth: pairs forming split squares, jittered and tilted."""
    rng = np.random.default_rng(seed)
    nx, ny = int(width / (leg * 1.155)), int(depth / (leg * 1.155))
    cx, cy = width / nx, depth / ny
    ij = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), -1).reshape(-1, 2)
    d = 0.03 * leg / (2 * np.sqrt(2)) * np.array([1.0, 1.0])
    lower = np.array([[0, 0], [leg, 0], [0, leg]]) - d
    upper = np.array([[leg, leg], [0, leg], [leg, 0]]) + d
    pair = np.stack([lower, upper]) - leg / 2
    th = rng.uniform(-0.12, 0.12, len(ij))
    rot = np.stack([np.cos(th), -np.sin(th), np.sin(th), np.cos(th)], -1).reshape(-1, 2, 2)
    centre = (ij + 0.5) * [cx, cy] + rng.uniform(-1, 1, (len(ij), 2)) * 0.02 * leg
    v = np.einsum("nij,pkj->npki", rot, pair) + centre[:, None, None, :]
    return v.reshape(-1, 3, 2), (0.0, width, 0.0)


def time_it(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def speed(repeat, fractions):
    v, bounds = paper_bed()
    rows = []
    for frac in fractions:
        t, res = time_it(lambda: set_voronoi(v, bounds, spacing=frac * LEG), repeat)
        rows.append({
            "spacing_fraction": frac, "spacing_m": frac * LEG, "n_points": int(res.points.shape[0]),
            "seconds": t, "phi_mean": float(np.mean(res.phi[res.valid])), "phi_std": float(np.std(res.phi[res.valid])),
            "n_flagged": int(res.at_surface.sum()), "n_neighbour_pairs": int(len(res.neighbours)),
            "default": bool(np.isclose(frac, defaults.SET_VORONOI_SPACING_FRACTION)),
        })
    return {"n_grains": int(len(v)), "bin_bounds": list(bounds), "bulk_phi": float(grain_areas(v).sum() / (
        (bounds[1] - bounds[0]) * v[:, :, 1].max())), "repeat": repeat, "runs": rows}


def tiling(fractions):
    pitch, nx, ny = 1.3 * LEG, 20, 12
    tri = np.array([[0.0, 0.0], [LEG, 0.0], [0.0, LEG]])
    ij = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), -1).reshape(-1, 2)
    v = tri[None] + (ij * pitch + 0.1 * LEG)[:, None, :]
    inner = (ij[:, 0] > 0) & (ij[:, 0] < nx - 1) & (ij[:, 1] > 0) & (ij[:, 1] < ny - 2)
    expected = 0.5 * LEG**2 / pitch**2
    rows = []
    for frac in fractions:
        res = set_voronoi(v, (0.0, nx * pitch, 0.0), spacing=frac * LEG)
        err = res.phi[inner] / expected - 1
        rows.append({"spacing_fraction": frac, "max_rel_error": float(np.abs(err).max()), "n_grains": int(inner.sum())})
    return {"phi_exact": expected, "runs": rows}


def random_bed(rng, nx, ny, pitch, min_gap):
    base = np.array([[0.0, 0.0], [LEG, 0.0], [0.0, LEG]]) - LEG / 3
    polys, out = [], []
    for i in range(nx):
        for j in range(ny):
            while True:
                th = rng.uniform(0, 2 * np.pi)
                rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
                t = base @ rot.T + (np.array([i, j]) + 0.5 + rng.uniform(-0.2, 0.2, 2)) * pitch
                p = shapely.Polygon(t)
                if t.min() > min_gap and t[:, 0].max() < nx * pitch - min_gap and all(p.distance(q) > min_gap
                                                                                     for q in polys):
                    polys.append(p)
                    out.append(t)
                    break
    return np.array(out)


def grow_until_touching(v):
    """Scale each grain about its centroid until it touches its nearest neighbour (bisection)."""
    v = v.copy()
    c = grain_centroids(v)
    for i in range(len(v)):
        near = [shapely.Polygon(v[j]) for j in range(len(v)) if j != i and np.linalg.norm(c[j] - c[i]) < 3 * LEG]
        lo, hi = 1.0, 1.6
        for _ in range(40):
            f = 0.5 * (lo + hi)
            p = shapely.Polygon(c[i] + f * (v[i] - c[i]))
            if min(p.distance(q) for q in near) > 1e-7 * LEG:
                lo = f
            else:
                hi = f
        v[i] = c[i] + lo * (v[i] - c[i])
    return v


def exact_cells(v, box, pixel):
    s = sample_edges(v, pixel / 8)
    x0, x1, y0, y1 = box
    gx, gy = np.meshgrid(np.arange(x0 + pixel / 2, x1, pixel), np.arange(y0 + pixel / 2, y1, pixel))
    _, k = cKDTree(s.points).query(np.column_stack([gx.ravel(), gy.ravel()]))
    return np.bincount(s.grain[k], minlength=len(v)) * pixel * pixel


def accuracy(fractions, shrinks, pixel_fraction):
    out = {}
    rng = np.random.default_rng(2)
    gapped = random_bed(rng, 7, 7, 1.25 * LEG, 0.04 * LEG)
    touching = grow_until_touching(random_bed(np.random.default_rng(5), 7, 7, 1.25 * LEG, 0.02 * LEG))
    for name, v in (("gaps", gapped), ("touching", touching)):
        bounds = (float(v[:, :, 0].min()) - 1e-4, float(v[:, :, 0].max()) + 1e-4, min(0.0, float(v[:, :, 1].min())))
        exact = exact_cells(v, (bounds[0], bounds[1], bounds[2], v[:, :, 1].max() + 2 * LEG), pixel_fraction * LEG)
        rows = []
        for shrink in shrinks:
            for frac in fractions:
                res = set_voronoi(v, bounds, shrink=shrink, spacing=frac * LEG)
                ok = res.valid
                err = res.cell_area[ok] / exact[ok] - 1
                rows.append({"shrink": shrink, "spacing_fraction": frac, "n_grains": int(ok.sum()),
                             "rms_rel_error": float(np.sqrt(np.mean(err**2))), "max_rel_error": float(np.abs(err).max()),
                             "mean_rel_error": float(err.mean())})
        out[name] = {"n_grains": int(len(v)), "pixel_m": pixel_fraction * LEG, "runs": rows}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer spacings, coarser exact cells, no repeat")
    args = ap.parse_args()
    speed_fracs = [1 / 4, 1 / 8] if args.quick else [1 / 4, 1 / 8, 1 / 10, 1 / 16]
    acc_fracs = [1 / 2, 1 / 4, 1 / 8] if args.quick else [1 / 2, 1 / 4, 1 / 8, 1 / 16]
    shrinks = [1.0, defaults.SET_VORONOI_SHRINK] if args.quick else [1.0, 0.995, 0.99, 0.98, 0.95]

    results = {
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor(), "threads": 1},
        "defaults": {"shrink": defaults.SET_VORONOI_SHRINK, "spacing_fraction": defaults.SET_VORONOI_SPACING_FRACTION,
                     "top_offset_fraction": defaults.SET_VORONOI_TOP_OFFSET_FRACTION},
        "speed": speed(1 if args.quick else 3, speed_fracs),
        "tiling": tiling(acc_fracs),
        "exact": accuracy(acc_fracs, shrinks, 1 / 60 if args.quick else 1 / 150),
    }

    s = results["speed"]
    print(f"\nSet Voronoi of a paper-sized bed: {s['n_grains']} grains, best of {s['repeat']}, one thread")
    print(f"{'spacing':>10} {'points':>9} {'seconds':>8} {'phi mean':>9} {'phi std':>8} {'flagged':>8}")
    for r in s["runs"]:
        mark = "  <- default" if r["default"] else ""
        print(f"{'1/%g' % (1 / r['spacing_fraction']):>10} {r['n_points']:>9} {r['seconds']:>8.2f} "
              f"{r['phi_mean']:>9.4f} {r['phi_std']:>8.4f} {r['n_flagged']:>8}{mark}")
    t = results["tiling"]
    print(f"\nTiling with analytic phi = {t['phi_exact']:.6f}: max relative error")
    for r in t["runs"]:
        print(f"{'1/%g' % (1 / r['spacing_fraction']):>10} {r['max_rel_error']:>10.2e}")
    for name, block in results["exact"].items():
        print(f"\nCell areas against the exact Set Voronoi, grains {name} ({block['n_grains']} grains, "
              f"pixel {block['pixel_m'] * 1e6:.0f} um): rms / max relative error")
        print(f"{'shrink':>7} {'spacing':>8} {'rms':>9} {'max':>9} {'mean':>9}")
        for r in block["runs"]:
            print(f"{r['shrink']:>7} {'1/%g' % (1 / r['spacing_fraction']):>8} {100 * r['rms_rel_error']:>8.3f}% "
                  f"{100 * r['max_rel_error']:>8.3f}% {100 * r['mean_rel_error']:>8.3f}%")

    os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
    tmp = RESULTS + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(results, fh, indent=2)
    os.replace(tmp, RESULTS)
    print(f"\nwrote {os.path.relpath(RESULTS)}")


if __name__ == "__main__":
    main()
