"""The fast hard cases of ``benchmarks/hard/cases.py`` (the rest run in the benchmark,
``benchmarks/hard/run_hard.py``, which writes the full table). Each must keep every
witness: finite values, no inverted element, an energy balance within 1 %, overlaps
within 5 % of the grain size, every grain in the bin, and its own physical outcome,
or stop with the named error that is the right outcome.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks" / "hard"))

import cases  # noqa: E402

FAST = [k for k, (_, fast) in cases.CASES.items() if fast]
NEEDS_BED = {k for k in FAST if not k.startswith(("corner", "edge", "tower", "slivers", "pile"))}


def test_there_are_at_least_thirty_hard_cases():
    assert len(cases.CASES) >= 30


@pytest.mark.parametrize("key", FAST)
def test_hard_case(key):
    if key in NEEDS_BED and not cases.SHIPPED.exists():
        pytest.skip("the settled small bed is not shipped in this checkout")
    fn, _ = cases.CASES[key]
    r = fn()
    assert not r.failures, f"{r.name}: {r.failures}; {r.checks}"
    assert r.sensible and r.checks, r.checks
