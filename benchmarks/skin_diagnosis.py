"""Why does the skin zone fill the small bed? The strain measure against known motions.

Measures, on a settled bed (default the shipped small bed), the von Mises
distortion (dfem.analysis.strain.grain_strain) of:

1. a rigid motion of the whole bed (translation 1 mm + rotation 0.1 rad): must be ~0;
2. the bed with random, non-affine grain displacements of rms sigma per component
   (no strain at all in the continuum sense): the distortion the measure reads
   from neighbour-to-neighbour jitter alone, versus sigma;
3. the bed left alone for ``--still`` s (no projectile) in the engine: the drift
   between two frames of an unimpacted bed;
4. with ``--impact FILE``: the distortion, displacement and speed of the grains
   versus depth and time in an impact run (the pulse, and what the floor sends back).

    nice -n 15 python benchmarks/skin_diagnosis.py [--bed BED] [--still 0.02] [--impact RUN.h5]
"""

import argparse
import json

import numpy as np

from dfem import io
from dfem.analysis import defaults
from dfem.analysis.geometry import grain_centroids, grain_size
from dfem.analysis.strain import grain_strain
from dfem.cli import packaged_small_bed

THR = defaults.SKIN_STRAIN_THRESHOLD
THRESHOLDS = (3e-4, 1e-3, 3e-3, 1e-2)


def summary(eps):
    e = eps[np.isfinite(eps)]
    return {"median": float(np.median(e)), "p90": float(np.percentile(e, 90)), "max": float(e.max()),
            "fraction_above_3e-4": float((e > THR).mean())}


def rigid(v):
    c = v.reshape(-1, 2).mean(axis=0)
    th = 0.1
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    w = (v - c) @ R.T + c + np.array([1e-3, 0.0])
    return summary(grain_strain(v, w).distortion)


def jitter(v, sigmas, seed=0):
    rng = np.random.default_rng(seed)
    out = {}
    for s in sigmas:
        u = rng.normal(0.0, s, size=(v.shape[0], 1, 2))  # one displacement per grain (rigid grains)
        out[f"{s * 1e6:g} um"] = summary(grain_strain(v, v + u).distortion)
    return out


def still(bed, duration):
    from dfem.scene import from_toml
    from dfem.simulation import make_simulation

    with io.open_run(bed) as b:
        scene, state, model, v0 = from_toml(b.scene_text), b.checkpoint[0], b.model, b.grain_vertices(-1)
    scene.numerics.threads = 1
    sim = make_simulation(model, scene)
    sim.set_gravity([0.0], [[0.0, -scene.gravity.g]])
    sim.load_state(state)
    sim.run_until(sim.time + duration)
    v1 = sim.positions[model.triangles[model.grain_elements]]
    disp = np.linalg.norm(grain_centroids(v1) - grain_centroids(v0), axis=1)
    return {"duration_s": duration, "displacement_max_m": float(disp.max()),
            "displacement_median_m": float(np.median(disp)), **summary(grain_strain(v0, v1).distortion)}


def impact(path):
    with io.open_run(path) as r:
        m = r.model
        tri = m.triangles[m.grain_elements]
        f0 = r.frame(0)
        v0 = f0.positions[tri]
        c0 = grain_centroids(v0)
        top = float(v0[..., 1].max())
        depth = top - c0[:, 1]
        bands = np.array([0.0, 0.25, 0.5, 0.75, 1.01]) * depth.max()
        rows = []
        for k in range(1, r.n_frames):
            f = r.frame(k)
            v = f.positions[tri]
            eps = grain_strain(v0, v).distortion
            disp = np.linalg.norm(grain_centroids(v) - c0, axis=1)
            speed = np.linalg.norm(f.velocities[tri].mean(axis=1), axis=1)
            row = {"t_s": float(f.time)}
            for lo, hi in zip(bands[:-1], bands[1:]):
                sel = (depth >= lo) & (depth < hi) & np.isfinite(eps)
                key = f"{lo * 1e3:.0f}-{hi * 1e3:.0f}mm"
                row[key] = {"eps_median": float(np.median(eps[sel])), "above": float((eps[sel] > THR).mean()),
                            "disp_median_um": float(1e6 * np.median(disp[sel])),
                            "speed_median_mm_s": float(1e3 * np.median(speed[sel]))}
            rows.append(row)
        # the final frame's skin zone at several thresholds: the paper's and dfem's measured ones
        from dfem.analysis.skin import skin_zone

        v_last = r.frame(-1).positions[tri]
        eps = grain_strain(v0, v_last).distortion
        zones = {}
        for thr in THRESHOLDS:
            z = skin_zone(v_last, eps, (0.0, float(m.bin_width), 0.0), threshold=thr)
            zones[f"{thr:g}"] = {"valid": z.valid, "saturated": z.saturated, "strained_fraction": z.strained_fraction,
                                 "mean_depth_mm": 1e3 * z.mean_depth, "max_depth_mm": 1e3 * z.max_depth,
                                 "reason": z.reason}
        return {"depth_m": float(depth.max()), "frames": rows, "final_skin": zones}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bed", default=str(packaged_small_bed()))
    ap.add_argument("--still", type=float, default=0.0, help="s of an unimpacted run (0: skip)")
    ap.add_argument("--impact", help="impact run file to follow the pulse in")
    a = ap.parse_args()
    with io.open_run(a.bed) as b:
        v = b.grain_vertices(-1)
    d = grain_size(v)
    out = {"grain_size_m": d, "threshold": THR,
           # strain ~ relative displacement of neighbours / their distance: 3e-4 of 1.75 grain sizes
           "jitter_at_threshold_m": THR * defaults.STRAIN_CUTOFF_FACTOR * d,
           "rigid_motion": rigid(v), "jitter": jitter(v, [1e-8, 1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 2e-5])}
    if a.still > 0:
        out["unimpacted"] = still(a.bed, a.still)
    if a.impact:
        out["impact"] = impact(a.impact)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
