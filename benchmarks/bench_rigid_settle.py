"""Settling with rigid grains: what it saves, and whether the bed is the same.

The small bed (the shipped scene: 1,517 grains, 0.14 m x 0.065 m, Table 2 shake)
is settled from the same pour by several protocols, for two seeds:

- ``deformable``: every phase with deformable CST grains (the reference);
- ``rigid``: pour, fall and shake with rigid grains (``settle.rigid_phases``),
  deformable for the final rest to 1e-5 m/s;
- ``rigid_res5``, ``rigid_res3``: the same, with 5 or 3 steps per contact duration
  instead of 10 while the grains are rigid (``settle.rigid_contact_resolution``), 10
  again for the final rest;
- ``rigid_soft3``, ``rigid_soft10``: the same at 10 steps per contact with a penalty
  0.3 or 0.1 times the scene's while the grains are rigid (``settle.rigid_penalty_scale``),
  raised back over 10 ms before the final rest.

For each bed: wall time, steps, the bulk packing fraction, the free surface (mean
height and roughness), contact points per grain at rest, and the final rms speed.
A protocol gives "the same bed" when each of its beds lies within the range of the
deformable beds over the seeds (the scatter between seeds), for every measure.

    python benchmarks/bench_rigid_settle.py [--seeds 1 2] [--modes deformable rigid rigid_res3] [--jobs 2]

One thread per run, `--jobs` runs side by side. Each finished run is merged into
benchmarks/results/rigid_settle.json (a rerun skips runs already there unless
--force), then the table is printed.
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "rigid_settle.json"
MODES = {
    "deformable": {},
    "rigid": {"rigid_phases": ["fall", "shake"]},
    "rigid_res5": {"rigid_phases": ["fall", "shake"], "rigid_contact_resolution": 5.0},
    "rigid_res3": {"rigid_phases": ["fall", "shake"], "rigid_contact_resolution": 3.0},
    "rigid_soft3": {"rigid_phases": ["fall", "shake"], "rigid_penalty_scale": 0.3},
    "rigid_soft10": {"rigid_phases": ["fall", "shake"], "rigid_penalty_scale": 0.1},
}


def small_scene(seed: int, mode: str):
    """The shipped small bed's scene with `seed` and the settling protocol `mode`, one thread."""
    from importlib.resources import files

    from dfem.io import open_run
    from dfem.scene import from_toml

    with open_run(files("dfem") / "data" / "small_bed.h5") as b:
        scene = from_toml(b.scene_text)
    scene.bed.seed = seed
    scene.numerics.threads = 1
    for k, v in MODES[mode].items():
        setattr(scene.settle, k, v)
    return scene


def contact_points_per_grain(path: Path) -> float:
    """Contact points per grain in the bed's final state (one step from its checkpoint)."""
    from dfem.io import open_run
    from dfem.scene import from_toml
    from dfem.simulation import gravity_rows, make_simulation

    with open_run(path) as b:
        scene, model = from_toml(b.scene_text), b.model
        state, _ = b.checkpoint
    sim = make_simulation(model, scene)
    sim.set_gravity(*gravity_rows(scene.gravity.rows()[-1:]))
    sim.load_state(state)
    sim.step(1)
    return sim.stats["contact_points"] / len(model.triangles)


def run(seed: int, mode: str) -> dict:
    """Settles one bed; its figures."""
    import numpy as np

    from dfem.settle import settle

    os.nice(10)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bed.h5"
        t0 = time.monotonic()
        s = settle(small_scene(seed, mode), path, quiet=True)
        wall = time.monotonic() - t0
        y = np.asarray(s["surface"]["y_m"], dtype=float)
        return {
            "seed": seed, "mode": mode, "wall_s": wall, "steps": s["steps"], "simulated_s": s["simulated_time_s"],
            "stop_reason": s["stop_reason"], "phases": s["phases"], "grains": s["grains"],
            "ns_per_grain_step": s["ns_per_grain_step"], "engine_time_s": s["engine_time_s"],
            "bulk_packing": s["bulk_packing"], "surface_mean_m": float(np.nanmean(y)),
            "surface_roughness_m": float(np.nanstd(y)), "contact_points_per_grain": contact_points_per_grain(path),
            "rms_grain_speed_m_s": s["rms_grain_speed_m_s"], "max_overlap_fraction": s["max_overlap_fraction"],
        }


def load() -> dict:
    return json.loads(RESULTS.read_text()) if RESULTS.exists() else {"runs": []}


def save(result: dict) -> None:
    tmp = RESULTS.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(RESULTS)


def table(result: dict) -> None:
    runs = {(r["mode"], r["seed"]): r for r in result["runs"]}
    keys = ("bulk_packing", "surface_mean_m", "surface_roughness_m", "contact_points_per_grain")
    print(f"{'mode':<12}{'seed':>5}{'wall s':>9}{'steps':>10}{'ns/gr-st':>10}{'packing':>9}{'surf mm':>9}"
          f"{'rough mm':>9}{'cp/grain':>9}{'rms m/s':>10}")
    for (mode, seed), r in sorted(runs.items(), key=lambda kv: (list(MODES).index(kv[0][0]), kv[0][1])):
        print(f"{mode:<12}{seed:>5}{r['wall_s']:>9.0f}{r['steps']:>10}{r['ns_per_grain_step']:>10.0f}{r['bulk_packing']:>9.4f}"
              f"{1e3 * r['surface_mean_m']:>9.2f}{1e3 * r['surface_roughness_m']:>9.2f}{r['contact_points_per_grain']:>9.3f}"
              f"{r['rms_grain_speed_m_s']:>10.1e}")
    deformable = [r for (m, _), r in runs.items() if m == "deformable"]
    if len(deformable) < 2:
        return
    # The deformable beds' range over the seeds is the scatter between seeds.
    lo = {k: min(r[k] for r in deformable) for k in keys}
    hi = {k: max(r[k] for r in deformable) for k in keys}
    print(f"\ndeformable beds ({len(deformable)} seeds), range: "
          + ", ".join(f"{k} {lo[k]:.4g} - {hi[k]:.4g}" for k in keys))
    verdicts = {}
    for mode in MODES:
        beds = [r for (m, _), r in runs.items() if m == mode]
        if mode == "deformable" or not beds:
            continue
        inside = {k: all(lo[k] <= r[k] <= hi[k] for r in beds) for k in keys}
        steps = sum(r["steps"] for r in beds) / len(beds) / (sum(r["steps"] for r in deformable) / len(deformable))
        ns = sum(r["ns_per_grain_step"] for r in beds) / len(beds) / (sum(r["ns_per_grain_step"] for r in deformable) / len(deformable))
        verdicts[mode] = {"within_deformable_range": inside, "steps_ratio": steps, "ns_per_grain_step_ratio": ns,
                          "values": {k: [r[k] for r in beds] for k in keys}}
        print(f"{mode}: " + ", ".join(f"{k} {'within' if inside[k] else 'OUTSIDE'}" for k in keys)
              + f"; steps x{steps:.2f}, ns per grain-step x{ns:.2f} of the deformable beds'")
    result["deformable_range"], result["verdicts"] = {"min": lo, "max": hi}, verdicts
    save(result)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--force", action="store_true", help="rerun runs already in the results")
    a = ap.parse_args()
    result = load()
    done = {(r["mode"], r["seed"]) for r in result["runs"]}
    todo = [(s, m) for m in a.modes for s in a.seeds if a.force or (m, s) not in done]
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        futures = {pool.submit(run, s, m): (s, m) for s, m in todo}
        for f in futures:
            r = f.result()
            result = load()
            result["runs"] = [x for x in result["runs"] if (x["mode"], x["seed"]) != (r["mode"], r["seed"])] + [r]
            result["machine"] = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
            save(result)
            print(f"{r['mode']} seed {r['seed']}: {r['wall_s']:.0f} s, {r['stop_reason']}", flush=True)
    table(load())
    return 0


if __name__ == "__main__":
    sys.exit(main())
