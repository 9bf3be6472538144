"""Engine step benchmark: runs the Rust benchmark (crates/dfem-core/benches/step.rs),
which builds a dense bed of about 8,500 right triangles (3 mm legs) in a 0.32 m bin
plus the 32-quad disk, and measures it at rest and loaded on 1 and 2 threads:
ns per grain-step, phase shares, contacts per grain, peak memory, SAT against
parry2d manifolds, and the cost of each effect switched off.

Writes benchmarks/results/engine_step.json and prints the table.

    python benchmarks/bench_engine.py [--quick]
"""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    args = ["cargo", "bench", "-p", "dfem-core", "--bench", "step", "--"] + (["--quick"] if "--quick" in sys.argv else [])
    done = subprocess.run(args, cwd=ROOT)
    if done.returncode != 0:
        return done.returncode
    result = json.loads((ROOT / "benchmarks" / "results" / "engine_step.json").read_text())
    targets = {"resting": (120, None), "loaded (g x 50)": (300, 170)}
    print("\ntargets (ns per grain-step, 1 / 2 threads): resting <= 120 / -, loaded <= 300 / 170; memory <= 2048 B/grain")
    for r in result["runs"]:
        t = targets.get(r["scenario"])
        if t:
            limit = t[0] if r["threads"] == 1 else t[1]
            if limit:
                verdict = "meets" if r["ns_per_grain_step"] <= limit else "misses"
                print(f"  {r['scenario']:<20} {r['threads']} thread(s): {r['ns_per_grain_step']:7.1f} ns  ({verdict} {limit})")
    print(f"  peak memory {result['peak_memory_bytes_per_grain']:.0f} B/grain")
    return 0


if __name__ == "__main__":
    sys.exit(main())
