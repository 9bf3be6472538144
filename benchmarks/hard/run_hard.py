"""Runs every hard case (``cases.py``) and writes ``benchmarks/results/hard_cases.json``
and a table: case, outcome, worst balance error, deepest overlap (share of the grain
size), verdict, and what failed. A failing case is reported with its measured numbers,
never hidden.

    python benchmarks/hard/run_hard.py            # all cases
    python benchmarks/hard/run_hard.py tower_50   # some, by key (merged into the file)
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import cases  # noqa: E402

OUT = cases.ROOT / "benchmarks" / "results" / "hard_cases.json"
if len(sys.argv) > 2 and sys.argv[1] == "--out":  # another results file (e.g. for a run in parallel)
    OUT = Path(sys.argv[2])
    del sys.argv[1:3]


def table(rows: list[dict]) -> str:
    head = f"{'case':<58} {'outcome':<20} {'balance':>8} {'overlap':>8} {'verdict':<7} what failed"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['name']:<58} {r['outcome']:<20} {r['balance']:>8.3%} {r['overlap']:>8.3%} {r['verdict']:<7} "
                     + "; ".join(r["failures"]))
    return "\n".join(lines)


def main(keys: list[str]) -> int:
    keys = keys or list(cases.CASES)
    unknown = [k for k in keys if k not in cases.CASES]
    if unknown:
        print(f"unknown cases {unknown}; known: {', '.join(cases.CASES)}", file=sys.stderr)
        return 2
    old = json.loads(OUT.read_text())["cases"] if OUT.exists() else {}
    for k in keys:
        fn, fast = cases.CASES[k]
        t0 = time.perf_counter()
        r = fn()
        d = r.as_dict()
        d.update(key=k, in_test_suite=fast, wall_s=time.perf_counter() - t0)
        old[k] = d
        print(f"{k}: {d['verdict']} ({d['wall_s']:.1f} s) {'; '.join(d['failures'])}", flush=True)
    ordered = {k: old[k] for k in cases.CASES if k in old}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({
        "limits": {"balance": cases.BALANCE_LIMIT, "overlap_of_grain_size": cases.OVERLAP_LIMIT},
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "cases": ordered,
    }, indent=1, default=float) + "\n")
    rows = list(ordered.values())
    print()
    print(table(rows))
    n_fail = sum(r["verdict"] != "pass" for r in rows)
    print(f"\n{len(rows)} cases, {len(rows) - n_fail} pass, {n_fail} fail")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
