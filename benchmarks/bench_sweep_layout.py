"""How a sweep should use this machine's cores: one run per core (`dfem sweep`'s default,
``engine_threads = 1``, as many workers as cores) or fewer runs of several engine threads.

On a settled bed (default the paper bed AA, 8,533 grains), the engine benchmark's impact
(`bench_engine.bed_impact`: 30 deg, 5 m/s, its flight stepped with the bed, `--duration`
of simulated time) is run, in interleaved rounds, (a) as `cores` runs of one thread at
once, each in its own process, like a sweep's workers, and (b) as one run of `cores`
threads. The figure that matters to a sweep is the throughput: grain-steps per second of
wall time summed over the runs going on at once, each run's wall time being its own
(`wall_time_s` of its summary: set-up, stepping and writing).

Writes benchmarks/results/sweep_layout_<bed>.json and prints the table.

    python benchmarks/bench_sweep_layout.py [--bed benchmarks/beds/paper_AA.h5] [--rounds 2] [--duration 0.005]
    python benchmarks/bench_sweep_layout.py --bed small     # the shipped small bed
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HERE = Path(__file__).resolve().parent


def one_thread_runs(n: int, duration: float, bed: str | None) -> list[dict]:
    """`n` one-thread runs at once, each in a process of its own (as a sweep's workers)."""
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); from pathlib import Path; import bench_engine as b; "
            "bed = None if sys.argv[3] == 'small' else Path(sys.argv[3]); "
            "print(json.dumps(b.bed_impact(1, float(sys.argv[2]), bed=bed)))")
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(HERE), str(duration), bed or "small"], stdout=subprocess.PIPE,
                              text=True, env=env) for _ in range(n)]
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"a one-thread run failed (exit {p.returncode})")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> int:
    sys.path.insert(0, str(HERE))
    import bench_engine

    ap = argparse.ArgumentParser()
    ap.add_argument("--bed", default=str(ROOT / "benchmarks" / "beds" / "paper_AA.h5"), help="a settled bed file, or 'small'")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=0.005, help="s of simulated time per run")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    bed = None if args.bed == "small" else args.bed
    rounds = []
    for _ in range(args.rounds):
        singles = one_thread_runs(cores, args.duration, bed)
        multi = bench_engine.bed_impact(cores, args.duration, bed=None if bed is None else Path(bed))
        rounds.append({"one_thread_runs": singles, "one_run_all_threads": multi})

    def throughput(runs):  # grain-steps per wall second, summed over the runs going on at once
        return sum(r["grains"] * r["steps"] / r["wall_s"] for r in runs)

    a = [throughput(r["one_thread_runs"]) for r in rounds]
    b = [throughput([r["one_run_all_threads"]]) for r in rounds]
    name = "small_bed" if bed is None else Path(bed).stem
    out = {"what": f"sweep layout on {name}: {cores} one-thread runs at once against one run of {cores} threads "
                   "(benchmarks/bench_sweep_layout.py)",
           "machine": {"cpu_count": cores, "platform": platform.platform()}, "duration_s": args.duration, "rounds": rounds,
           "throughput_grain_steps_per_s": {"one_thread_runs": a, "one_run_all_threads": b},
           "median_ratio_one_thread_runs_over_one_run": statistics.median(x / y for x, y in zip(a, b))}
    (ROOT / "benchmarks" / "results" / f"sweep_layout_{name}.json").write_text(json.dumps(out, indent=1) + "\n")
    print(f"{name}: {rounds[0]['one_run_all_threads']['grains']} grains, {args.duration * 1e3:g} ms per run, {args.rounds} rounds")
    print(f"{'layout':34s} {'ns per grain-step of each run (engine)':>40s} {'throughput (M grain-steps/s)':>30s}")
    for k, (label, runs_of) in enumerate(((f"{cores} runs x 1 thread", lambda r: r["one_thread_runs"]),
                                          (f"1 run x {cores} threads", lambda r: [r["one_run_all_threads"]]))):
        for i, r in enumerate(rounds):
            ns = ", ".join(f"{x['ns_per_grain_step']:.0f}" for x in runs_of(r))
            print(f"{label + f' (round {i + 1})':34s} {ns:>40s} {(a if k == 0 else b)[i] / 1e6:30.2f}")
    print(f"one-thread runs / one multi-thread run, throughput (median of rounds): {out['median_ratio_one_thread_runs_over_one_run']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
