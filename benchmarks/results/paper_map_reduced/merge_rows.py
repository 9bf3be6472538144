"""`python merge_rows.py COMMITTED NEW OUT`: the reduced map's rows of the sweep folder COMMITTED
(this folder: earlier sessions' rows, their run files gone) and of the sweep folder NEW (the
session's), a row of NEW replacing one of the same run id, into OUT with the behaviour map of
them all (`dfem.sweep.write_behaviour_map`). OUT may be COMMITTED."""
import csv
import json
import shutil
import sys
from pathlib import Path

from dfem.sweep import write_behaviour_map

committed, new, out = (Path(a) for a in sys.argv[1:4])
out.mkdir(parents=True, exist_ok=True)
rows = {r["run_id"]: r for r in csv.DictReader(open(committed / "results.csv"))}
for r in csv.DictReader(open(new / "results.csv")):
    rows[r["run_id"]] = r
header = list(csv.DictReader(open(new / "results.csv")).fieldnames)
with open(out / "results.csv", "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=header, restval="")
    w.writeheader()
    for k in sorted(rows, key=lambda k: (float(rows[k]["angle_deg"]), float(rows[k]["speed_m_s"]), int(rows[k]["replicate"]))):
        w.writerow({h: rows[k].get(h, "") for h in header})
jl = {}
for p in (committed / "results.jsonl", new / "results.jsonl"):
    for line in open(p):
        r = json.loads(line)
        jl[r["run_id"]] = r
with open(out / "results.jsonl", "w") as f:
    for k in sorted(jl, key=lambda k: (jl[k]["angle_deg"], jl[k]["speed_m_s"], jl[k]["replicate"])):
        f.write(json.dumps(jl[k]) + "\n")
shutil.copy(new / "sweep.json", out / "sweep.json")
print(write_behaviour_map(out))
