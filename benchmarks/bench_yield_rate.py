"""How fast can the plate push go? The yield threshold at several push rates.

Runs ``dfem.yield_test`` on a settled bed (default the shipped small bed) at each
rate, one after another (one engine thread), and prints the threshold, the yield
travel and force, the CPU time; writes every run's output under OUT/rate_<mm/s>/
and a table OUT/rates.json. The rate chosen as default is the highest whose
threshold is within 10 % of the slowest push's.

    nice -n 15 python benchmarks/bench_yield_rate.py [BED] [OUT] [--distance 0.006] [--rates 0.2,0.1,...]
"""

import argparse
import json
from pathlib import Path

from dfem.cli import packaged_small_bed
from dfem.plate import yield_test


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bed", nargs="?", default=str(packaged_small_bed()))
    ap.add_argument("out", nargs="?", default="benchmarks/results/yield_rate")
    ap.add_argument("--distance", type=float, default=0.006)
    ap.add_argument("--rates", default="0.2,0.1,0.05,0.02,0.01")
    a = ap.parse_args()
    out = Path(a.out)
    rows = []
    for rate in (float(r) for r in a.rates.split(",")):
        r = yield_test(a.bed, out / f"rate_{1e3 * rate:g}mm_s", rate=rate, distance=a.distance, threads=1, quiet=True)
        row = {"rate_m_s": rate, "threshold": r["threshold"], "yield_travel_m": r["yield"]["travel_m"],
               "yield_force_n": r["yield"]["force_n"], "cpu_time_s": r["run"]["cpu_time_s"], "steps": r["run"]["steps"]}
        rows.append(row)
        print(json.dumps(row), flush=True)
        (out / "rates.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
