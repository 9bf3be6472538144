"""The skin zone read from earlier frames of each series run: how far the MSD still moves when
the run stops (the series cap their runs at 0.25 s with the bed at 1e-3 m/s; the study's
defaults are 0.5 s and 1e-4 m/s).

    python rest_check.py RUN.h5 [...]      (in the study folder; writes rest_check.json)

For each run, every 5th frame from 25 ms and the last: MSD (mm) and the strained share of the
grains at bed AA's own threshold 0.0992, and the change of the MSD over the last 50 ms."""
import dataclasses
import json
import sys
from pathlib import Path

from dfem.analysis import measure
from dfem.records import impact_record

THRESHOLD = 0.0992
rows = []
for path in sys.argv[1:]:
    rec = impact_record(path)
    frames = list(rec.frames)[4::5] + [(float(rec.track.time[-1]), rec.vertices_post)]
    series = []
    for t, v in frames:
        s = measure(dataclasses.replace(rec, vertices_post=v), only=("strain",), threshold=THRESHOLD,
                    threshold_source="bed AA's plate push")["skin"]
        series.append({"time_s": t, "msd_mm": None if s["mean_depth_m"] is None else 1e3 * s["mean_depth_m"],
                       "strained_fraction": s["strained_fraction"]})
    last = series[-1]
    before = min(series, key=lambda r: abs(r["time_s"] - (last["time_s"] - 0.05)))
    change = (last["msd_mm"] / before["msd_mm"] - 1.0) if last["msd_mm"] and before["msd_mm"] else None
    rows.append({"run": Path(path).stem, "frames": series, "msd_change_last_50ms": change})
    moved = "n/a" if change is None else f"{100 * change:+.1f} %"
    print(f"{Path(path).stem:14s} " + " ".join(f"{r['time_s']:.3f}:{r['msd_mm']:.1f}" for r in series if r["msd_mm"] is not None)
          + f"  last 50 ms {moved}", flush=True)
Path("rest_check.json").write_text(json.dumps({"threshold": THRESHOLD, "runs": rows}, indent=1))
