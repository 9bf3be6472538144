"""Analyses the series runs on bed AA (series/*/runs/*.h5, plus run files given on the command
line): the full analysis (figures, metrics.json) at bed AA's own threshold (its 1 cm plate push at
20 mm/s), and the skin zone alone at the paper's threshold, the small bed's and bed AA's bound
from the 10 mm/s push; writes analysis/ and analysis/series_table.json, and prints the table.
With --previous DIR (a committed paper_series folder), the runs analysed before whose files are
gone are taken from DIR's series_table.json and DIR/<run>/metrics.json, so the table and the
cross-run figures hold every run."""
import json
import sys
from pathlib import Path

from dfem.analysis import analyze, analyze_many, measure
from dfem.records import impact_record

args = sys.argv[1:]
previous = None
if "--previous" in args:
    i = args.index("--previous")
    previous, args = Path(args[i + 1]), args[:i] + args[i + 2:]
runs = sorted(Path("series").glob("*/runs/*.h5")) + [Path(p) for p in args]
MAIN = (0.0992, "bed AA's own plate push, 1 cm at 20 mm/s (paper_series/yield_1cm/yield.json)")
OTHERS = [(3e-4, "paper"), (2.83e-2, "small bed's plate push at 10 mm/s (benchmarks/results/yield_rate.json)"),
          (0.118, "bed AA's lower bound (no yield within 5 mm at 10 mm/s)")]
table, metrics = [], []
for run in runs:
    rec = impact_record(run)
    out = Path("analysis") / run.stem
    mpath = out / "metrics.json"
    if not mpath.exists():
        analyze(rec, out, threshold=MAIN[0], threshold_source=MAIN[1])
    m = json.loads(mpath.read_text())
    metrics.append(m)
    skins = [(MAIN[0], m["skin"])] + [(thr, measure(rec, only=("strain",), threshold=thr, threshold_source=src)["skin"])
                                      for thr, src in OTHERS]
    c, k, p = m["crater"] or {}, m["class"] or {}, m["packing"] or {}
    for thr, s in skins:
        table.append({"run": run.stem, "angle": m["impact"]["angle_deg"], "speed": m["impact"]["speed_m_s"],
                      "class": k.get("label"), "threshold": thr, "valid": s["valid"],
                      "msd_mm": None if s["mean_depth_m"] is None else 1e3 * s["mean_depth_m"],
                      "raw_msd_mm": None if s["raw_mean_depth_m"] is None else 1e3 * s["raw_mean_depth_m"],
                      "max_depth_mm": None if s["max_depth_m"] is None else 1e3 * s["max_depth_m"],
                      "strained_fraction": s["strained_fraction"],
                      "tcd_mm": None if c.get("transient_depth_m") is None else 1e3 * c["transient_depth_m"],
                      "site_phi": (p.get("impact_site") or {}).get("mean_phi"),
                      "change_std": (p.get("change") or {}).get("std"),
                      "settlement": s.get("bed_settlement"), "reason": s["reason"]})
if previous is not None:
    here = {run.stem for run in runs}
    old = [row for row in json.loads((previous / "series_table.json").read_text()) if row["run"] not in here]
    table += old
    names = {r["run"] for r in old}  # a run's folder may be named apart from its label: match by label
    metrics += [m for m in (json.loads(f.read_text()) for f in sorted(previous.glob("*/metrics.json")))
                if m["label"] in names]
table.sort(key=lambda row: (row["angle"], row["speed"], row["threshold"]))
analyze_many(metrics, Path("analysis") / "figures")
Path("analysis/series_table.json").write_text(json.dumps(table, indent=1))
for r in table:
    st = r["settlement"] or {}
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(f"{r['run']:14s} {r['class']!s:9s} thr {r['threshold']:<7.3g} valid {r['valid']!s:5s} MSD {f(r['msd_mm']):>5s} "
          f"raw {f(r['raw_msd_mm']):>5s} max {f(r['max_depth_mm']):>5s} frac {r['strained_fraction']:.3f} "
          f"TCD {f(r['tcd_mm'])} site {r['site_phi'] if r['site_phi'] is None else round(r['site_phi'], 3)} "
          f"dphi-std {r['change_std'] if r['change_std'] is None else round(r['change_std'], 4)} "
          f"settle {st.get('strain', float('nan')):.2g} far-median {st.get('median_distortion', float('nan')):.2g}")
