"""Engine step benchmark: runs the Rust benchmark (crates/dfem-core/benches/step.rs),
which builds a dense bed of about 8,500 right triangles (3 mm legs) in a 0.32 m bin
plus the 32-quad disk, and measures it at rest and loaded on 1 and 2 threads:
ns per grain-step, phase shares, contacts per grain, peak memory, SAT against
parry2d manifolds, and the cost of each effect switched off. Then a real settled
bed: an impact on the shipped small bed (1,517 grains; 30 deg, 5 m/s, 30 ms of
contact) on 1 and 2 threads, ns per grain-step of the engine's own time (the
disk's free flight stepped with the bed, ``run.ballistic_approach = false``, as in
the records before it was computed in closed form).

Writes benchmarks/results/engine_step.json and prints the table.

    python benchmarks/bench_engine.py [--quick] [--no-small-bed]
    python benchmarks/bench_engine.py --small-bed-only [--rounds 3]
    python benchmarks/bench_engine.py --bed benchmarks/beds/paper_AA.h5 [--rounds 3] [--duration 0.005]

`--small-bed-only` runs only the small-bed impact, on 1 and 2 threads interleaved for
`--rounds` rounds (a shared machine's noise is 10-20 %: compare medians), and writes
benchmarks/results/engine_small_bed.json. `--bed BED` does the same on another settled bed
(the paper bed AA: 8,533 grains) and writes benchmarks/results/engine_<bed name>.json.
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def bed_impact(threads: int, duration: float, grains_rigid: bool = False, bed: Path | None = None) -> dict:
    """The shipped small bed (or the settled bed file `bed`) hit at 30 deg, 5 m/s for
    `duration` s on `threads` threads (its grains rigid if `grains_rigid`), stopped early
    when the impact's class is decided: steps, grains, engine seconds and ns per
    grain-step (engine time), and its phase shares."""
    from importlib.resources import files

    from dfem.impact import impact
    from dfem.io import open_run
    from dfem.scene import from_toml

    bed = bed or files("dfem") / "data" / "small_bed.h5"
    with open_run(bed) as b:
        scene = from_toml(b.scene_text)
        grains = int(b.summary["grains"])
    scene.projectile.angle_deg, scene.projectile.speed = 30.0, 5.0
    scene.run.duration, scene.run.stop_at_rest = duration, False
    # The run as recorded since 2026-12-15: its free flight from 2.2 cm (8.8 ms) stepped with
    # the bed, not computed in closed form (the paper bed's 5 ms are all flight).
    scene.run.ballistic_approach = False
    scene.outputs.frame_interval = duration
    scene.numerics.threads = threads
    scene.run.grains_rigid = grains_rigid
    with tempfile.TemporaryDirectory() as tmp:
        s = impact(bed, Path(tmp) / "impact.h5", scene, quiet=True)
    engine = sum(s["engine_time_s"].values())
    return {"threads": threads, "grains_rigid": grains_rigid, "grains": grains, "steps": s["steps"], "dt_s": s.get("dt_s"), "engine_s": engine, "wall_s": s["wall_time_s"],
            "ns_per_grain_step": engine * 1e9 / (grains * s["steps"]),
            "share": {k: v / engine for k, v in s["engine_time_s"].items()}}


def impact_rounds(rounds: int, duration: float = 0.03, bed: Path | None = None) -> int:
    """The small-bed impact (or one on the bed file `bed`) on 1 and 2 threads, `rounds`
    interleaved rounds: each run, and per thread count the median and range of ns per
    grain-step and the median speed-up."""
    import platform
    import statistics

    runs = [bed_impact(t, duration, bed=bed) for _ in range(rounds) for t in (1, 2)]
    ns = {t: [r["ns_per_grain_step"] for r in runs if r["threads"] == t] for t in (1, 2)}
    med = {t: statistics.median(v) for t, v in ns.items()}
    name = "the shipped small bed" if bed is None else bed.name
    out = {"what": f"impact on {name}, 30 deg, 5 m/s, {duration * 1e3:g} ms at most; engine ns per grain-step",
           "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform()},
           "rounds": rounds, "runs": runs,
           "median_ns_per_grain_step": {str(t): m for t, m in med.items()},
           "range_ns_per_grain_step": {str(t): [min(v), max(v)] for t, v in ns.items()},
           "speedup_2_threads_of_medians": med[1] / med[2]}
    target = "engine_small_bed.json" if bed is None else f"engine_{bed.stem}.json"
    (ROOT / "benchmarks" / "results" / target).write_text(json.dumps(out, indent=2) + "\n")
    print(f"impact on {name} ({runs[0]['grains']} grains, {runs[0]['steps']} steps), {rounds} rounds, engine ns per grain-step:")
    for t, limit in ((1, 150), (2, 85)):
        verdict = "meets" if med[t] <= limit else "misses"
        print(f"  {t} thread(s): median {med[t]:6.1f}  range {min(ns[t]):6.1f}-{max(ns[t]):6.1f}  ({verdict} {limit})")
    print(f"  speed-up from the second thread (medians): {out['speedup_2_threads_of_medians']:.2f} (target >= 1.8)")
    return 0


def main() -> int:
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    if "--bed" in sys.argv:
        bed = Path(sys.argv[sys.argv.index("--bed") + 1])
        if not bed.is_file():
            print(f"--bed {bed}: no such file (a settled bed, e.g. benchmarks/beds/paper_AA.h5)", file=sys.stderr)
            return 2
        duration = float(sys.argv[sys.argv.index("--duration") + 1]) if "--duration" in sys.argv else 0.005
        return impact_rounds(rounds, duration, bed)
    if "--small-bed-only" in sys.argv:
        return impact_rounds(rounds)
    args = ["cargo", "bench", "-p", "dfem-core", "--bench", "step", "--"] + (["--quick"] if "--quick" in sys.argv else [])
    done = subprocess.run(args, cwd=ROOT)
    if done.returncode != 0:
        return done.returncode
    result = json.loads((ROOT / "benchmarks" / "results" / "engine_step.json").read_text())
    targets = {"resting": (150, None), "loaded (g x 50)": (300, 170)}
    print("\ntargets (ns per grain-step, 1 / 2 threads): resting <= 150 / -, loaded <= 300 / 170; memory <= 2048 B/grain")
    for r in result["runs"]:
        t = targets.get(r["scenario"])
        if t:
            limit = t[0] if r["threads"] == 1 else t[1]
            if limit:
                verdict = "meets" if r["ns_per_grain_step"] <= limit else "misses"
                print(f"  {r['scenario']:<20} {r['threads']} thread(s): {r['ns_per_grain_step']:7.1f} ns  ({verdict} {limit})")
    print(f"  peak memory {result['peak_memory_bytes_per_grain']:.0f} B/grain")
    if "--no-small-bed" not in sys.argv:
        duration = 0.01 if "--quick" in sys.argv else 0.03
        rows = [bed_impact(t, duration) for t in (1, 2)]
        rigid = [bed_impact(t, duration, grains_rigid=True) for t in (1, 2)]
        result["small_bed_impact"] = rows
        result["small_bed_impact_rigid_grains"] = rigid
        result["small_bed_speedup_2_threads"] = rows[0]["ns_per_grain_step"] / rows[1]["ns_per_grain_step"]
        (ROOT / "benchmarks" / "results" / "engine_step.json").write_text(json.dumps(result, indent=2) + "\n")
        print(f"\nsmall-bed impact ({rows[0]['grains']} grains, 30 deg 5 m/s, {duration * 1e3:g} ms, {rows[0]['steps']} steps), engine ns per grain-step:")
        for r, limit in zip(rows, (150, 85)):
            verdict = "meets" if r["ns_per_grain_step"] <= limit else "misses"
            print(f"  {r['threads']} thread(s): {r['ns_per_grain_step']:6.1f} ns  ({verdict} {limit})")
        print(f"  speed-up from the second thread: {result['small_bed_speedup_2_threads']:.2f} (target >= 1.8)")
        print("  the same impact with rigid grains (run.grains_rigid): "
              + ", ".join(f"{r['threads']} thread(s) {r['ns_per_grain_step']:.1f} ns ({r['steps']} steps)" for r in rigid))
    return 0


if __name__ == "__main__":
    sys.exit(main())
