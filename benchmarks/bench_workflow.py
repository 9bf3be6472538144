"""End-to-end wall times: `dfem demo`, the `paper` bed settling and one `paper`
impact of 0.2 s, on this machine's cores. Reports steps per phase and where the
engine's time goes (element forces, broad phase, narrow phase, scatter,
integration, ledger). Writes benchmarks/results/workflow.json and prints a table.

    python benchmarks/bench_workflow.py            # demo + paper (about an hour on 2 cores)
    python benchmarks/bench_workflow.py --demo     # the demo only
    python benchmarks/bench_workflow.py --mass-scaling 4   # paper settle with mass scaling
    python benchmarks/bench_workflow.py --keep runs/       # keep the bed and impact files
    python benchmarks/bench_workflow.py --bed runs/paper_bed.h5   # reuse a settled bed
    python benchmarks/bench_workflow.py --rigid-phases fall,shake --rigid-penalty 0.1 \
        --results benchmarks/results/workflow_rigid_soft.json   # the fast settling protocol

Target (issue 3): paper bed settle plus one impact under 30 minutes on 2 cores.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "workflow.json"


def timed(cmd):
    t = time.monotonic()
    subprocess.run(cmd, check=True)
    return time.monotonic() - t


def shares(times):
    total = sum(times.values()) or 1.0
    return {k: round(v / total, 3) for k, v in times.items()}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--demo", action="store_true", help="only time the demo")
    ap.add_argument("--mass-scaling", type=float, default=1.0)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--keep", type=Path, help="write the demo, bed and impact files here instead of a temporary folder")
    ap.add_argument("--bed", type=Path, help="a settled paper bed to reuse (its own summary gives the settling figures)")
    ap.add_argument("--seed", type=int, help="seed of the paper bed's pouring (default: the scene's)")
    ap.add_argument("--rigid-phases", help="settle these phases with rigid grains (dfem settle --rigid-phases)")
    ap.add_argument("--rigid-penalty", type=float, help="penalty fraction while rigid (dfem settle --rigid-penalty)")
    ap.add_argument("--results", type=Path, default=RESULTS, help=f"results file (default {RESULTS.relative_to(ROOT)})")
    args = ap.parse_args()
    from dfem.io import open_run

    out = {"machine_cores": __import__("os").cpu_count(), "rows": []}
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or Path(scratch)
        tmp.mkdir(parents=True, exist_ok=True)
        wall = timed([sys.executable, "-m", "dfem.cli", "demo", "-o", str(tmp / "demo"), "--quiet"])
        demo = json.loads((tmp / "demo" / "summary.json").read_text())
        imp = demo["impact"]
        out["rows"].append({"run": "dfem demo (small bed reused, 30 deg 5 m/s)", "wall_s": wall, "steps": imp["steps"],
                            "engine_share": shares(imp["engine_time_s"]), "stop": imp["stop_reason"]})
        if not args.demo:
            bed = args.bed or tmp / "paper_bed.h5"
            if args.bed is None:
                cmd = [sys.executable, "-m", "dfem.cli", "settle", "paper", "-o", str(bed), "--quiet", "--no-stress",
                       "--mass-scaling", str(args.mass_scaling)]
                for flag, value in (("--threads", args.threads or None), ("--seed", args.seed), ("--rigid-phases", args.rigid_phases),
                                    ("--rigid-penalty", args.rigid_penalty)):
                    if value is not None:
                        cmd += [flag, str(value)]
                timed(cmd)
            with open_run(bed) as r:
                s = r.summary
            wall = s["wall_time_s"]
            rigid = s.get("rigid_phases") or []
            protocol = f", rigid {'+'.join(rigid)} at penalty {s.get('rigid_penalty_scale') or 1.0:g}" if rigid else ""
            out["rows"].append({"run": f"paper bed settle ({s['grains']} grains, mass scaling {s['mass_scaling']:g}{protocol})", "wall_s": wall,
                                "steps": s["steps"], "simulated_s": s["simulated_time_s"], "ns_per_grain_step": s["ns_per_grain_step"],
                                "engine_share": shares(s["engine_time_s"]), "stop": s["stop_reason"], "bulk_packing": s["bulk_packing"]})
            run = tmp / "paper_impact.h5"
            wall = timed([sys.executable, "-m", "dfem.cli", "impact", str(bed), "-o", str(run), "--angle", "30", "--speed", "5",
                          "--duration", "0.2", "--quiet"])
            with open_run(run) as r:
                s = r.summary
            out["rows"].append({"run": "paper impact 30 deg 5 m/s, 0.2 s", "wall_s": wall, "steps": s["steps"],
                                "engine_share": shares(s["engine_time_s"]), "stop": s["stop_reason"]})
            out["paper_settle_plus_impact_min"] = (out["rows"][1]["wall_s"] + out["rows"][2]["wall_s"]) / 60
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(out, indent=2))
    print(f"{'run':<58} {'wall s':>8} {'steps':>9}  engine shares (elements/broad/narrow/scatter/integration/ledger)")
    for r in out["rows"]:
        sh = r["engine_share"]
        print(f"{r['run']:<58} {r['wall_s']:8.1f} {r['steps']:9d}  "
              + "/".join(f"{100 * sh.get(k, 0):.0f}%" for k in ("elements", "broad_phase", "narrow_phase", "scatter", "integration", "ledger")))
    if "paper_settle_plus_impact_min" in out:
        print(f"paper settle + impact: {out['paper_settle_plus_impact_min']:.1f} min (target < 30)")
    print(f"wrote {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
