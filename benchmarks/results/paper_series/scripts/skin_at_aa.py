"""Skin zone of the bed-AA series runs (series/*/runs/*.h5 in the study folder, plus run
files given after the threshold and its source) at bed AA's own threshold, from the 1 cm push:

    python skin_at_aa.py 0.0992 "bed AA's own plate push at 20 mm/s (1 cm)" /path/to/aa_60_2.h5
"""
import json
import sys
from pathlib import Path

from dfem.analysis import measure
from dfem.records import impact_record

thr, src = float(sys.argv[1]), sys.argv[2]
runs = sorted(Path("series").glob("*/runs/*.h5")) + [Path(p) for p in sys.argv[3:]]
rows = []
for run in runs:
    rec = impact_record(run)
    s = measure(rec, only=("strain",), threshold=thr, threshold_source=src)["skin"]
    f = lambda v: None if v is None else round(1e3 * v, 1)  # noqa: E731
    rows.append({"run": run.stem, "angle": rec.angle_deg, "speed": rec.speed, "threshold": thr, "valid": s["valid"],
                 "msd_mm": f(s["mean_depth_m"]), "max_depth_mm": f(s["max_depth_m"]),
                 "strained_fraction": s["strained_fraction"], "reason": s["reason"]})
    print(rows[-1])
Path("analysis/skin_at_aa_threshold.json").write_text(json.dumps(rows, indent=1))
