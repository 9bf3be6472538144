"""The reference study end to end (``dfem study``): beds, the yield test, the behaviour
maps, the sub-surface series and every figure of the paper's results sections.

Stages, each resumable (a rerun of the same command skips what is complete and
resumes what was interrupted):

1. ``beds/<label>.h5``: one settled bed per seed (labels AA, BB, ... as in the paper);
2. ``yield/``: the plate push on the first bed (:func:`dfem.plate.yield_test`), whose
   threshold every skin zone uses (the paper's 3e-4 when the push finds none, and the
   study says so);
3. ``map/``: the behaviour-map sweep over every bed (:func:`dfem.sweep.sweep`; paper:
   20-70 deg by 5, 1-7 m/s by 0.5, 143 impacts per bed), frames without stress;
4. ``series/``: the sub-surface series on the first bed (paper: 30 and 60 deg, 2-10 m/s),
   with stress and strain frames, each going on after its class is decided until the bed
   is at rest (``run.bed_rest_speed``, 1e-4 m/s rms), so that the skin zone is read from
   a bed at rest;
5. ``analysis/``: each series run analysed (``analysis/series/<run>/``: packing maps and
   histograms, strain contour with the skin line, stress maps, metrics.json), each map
   run measured (packing, class, crater; ``analysis/map/<run>.json``), and the cross-run
   figures in ``figures/``: behaviour maps per bed and with their uncertainty, site
   packing versus angle for every bed, skin depth curves per angle, MSD and TCD versus speed.

``study.json`` records each stage: what it did, its wall time, and where its outputs are.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from .sweep import file_complete, json_safe

SCHEMA = "dfem.study/1"
BED_LABELS = ("AA", "BB", "CC", "DD", "EE", "FF")
#: The paper's grids (sec. 2.4): 11 angles x 13 speeds per bed, and the two sub-surface series.
PAPER_MAP_ANGLES, PAPER_MAP_SPEEDS = "20:70:5", "1:7:0.5"
PAPER_SERIES_ANGLES, PAPER_SERIES_SPEEDS = "30,60", "2:10:1"


@dataclass
class StudyPlan:
    """What a study runs. scene : Scene, scene file or preset name (the beds' scene; its
    projectile, run, outputs and numerics are the impacts'). seeds : one bed per seed.
    Angles (deg) and speeds (m/s) as lists or :func:`dfem.sweep.parse_values` strings.
    yield_options : keyword arguments of :func:`dfem.plate.yield_test` (None: skip the push
    and use the paper's threshold). series_bed_rest_speed : m/s, the series runs go on after
    their class is decided until the bed's rms grain speed is below it (``run.bed_rest_speed``),
    so that the skin zone is read from a bed at rest; None: they stop at the decision.
    start_x : m, every impact leaves from this x (``projectile.start_x``), so that its site moves
    with the angle as in the paper and site packing can vary with it; "paper" (default) is
    :data:`dfem.paper.START_X_FRACTION` of the bin's width; None aims every shot at the scene's
    aim point instead."""

    scene: object = "paper"
    seeds: list[int] = field(default_factory=lambda: [1, 2])
    map_angles: object = PAPER_MAP_ANGLES
    map_speeds: object = PAPER_MAP_SPEEDS
    replicates: int = 1
    series_angles: object = PAPER_SERIES_ANGLES
    series_speeds: object = PAPER_SERIES_SPEEDS
    yield_options: dict | None = field(default_factory=dict)
    series_bed_rest_speed: float | None = 1e-4
    start_x: float | str | None = "paper"


def _load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def _save(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(json_safe(data), indent=1))
    tmp.replace(path)


def study(out_dir, plan: StudyPlan | None = None, *, client=None, scheduler: str | None = None,
          n_workers: int | None = None, quiet: bool = False) -> dict:
    """Runs (or resumes) the whole study of `plan` into `out_dir`; returns study.json's content.

    client, scheduler, n_workers : where the sweeps run (see :func:`dfem.sweep.sweep`);
    the beds and the yield test run here, on the scene's engine threads."""
    from .scene import Scene, from_dict, load

    plan = plan or StudyPlan()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest_path = out / "study.json"
    manifest = _load(manifest_path) or {"schema": SCHEMA, "stages": {}}
    base = plan.scene if isinstance(plan.scene, Scene) else load(str(plan.scene))
    base.validate()
    if len(plan.seeds) > len(BED_LABELS):
        raise ValueError(f"seeds = {plan.seeds!r}: at most {len(BED_LABELS)} beds")
    labels = BED_LABELS[:len(plan.seeds)]
    stages = manifest["stages"]

    def stage(name: str, work) -> dict:
        t0 = time.monotonic()
        info = work()
        prev = stages.get(name, {})
        info["wall_s"] = prev.get("wall_s", 0.0) + time.monotonic() - t0
        stages[name] = info
        _save(manifest_path, manifest)
        if not quiet:
            print(f"study: {name} done ({info['wall_s']:.0f} s in all)", flush=True)
        return info

    # 1. Beds.
    def beds() -> dict:
        from .settle import settle

        done = {}
        for seed, label in zip(plan.seeds, labels):
            path = out / "beds" / f"{label}.h5"
            path.parent.mkdir(exist_ok=True)
            scene = from_dict({"bed": {"seed": int(seed)}}, base=base)
            if file_complete(path):
                state = "complete before"
            else:
                settle(scene, path, quiet=quiet, resume=path.exists())
                state = "settled"
            from .io import open_run

            with open_run(path) as b:
                s = b.summary
            done[label] = {"path": str(path), "seed": int(seed), "state": state, "grains": s["grains"],
                           "bulk_packing": s["bulk_packing"], "stop_reason": s["stop_reason"],
                           "wall_time_s": s["wall_time_s"], "rms_grain_speed_m_s": s["rms_grain_speed_m_s"]}
        return {"beds": done}

    bed_info = stage("beds", beds)["beds"]
    bed_paths = [Path(bed_info[label]["path"]) for label in labels]

    # 2. The yield test.
    def yield_stage() -> dict:
        from . import paper
        from .plate import read_threshold, yield_test

        ydir = out / "yield"
        if plan.yield_options is None:
            return {"threshold": paper.YIELD_STRAIN, "source": "the paper's 3e-4 (the yield test was not run)"}
        if not (ydir / "yield.json").exists():
            yield_test(bed_paths[0], ydir, quiet=quiet, **plan.yield_options)
        try:
            thr, source = read_threshold(ydir / "yield.json")
            return {"threshold": thr, "source": source}
        except ValueError as e:
            return {"threshold": paper.YIELD_STRAIN, "source": f"the paper's 3e-4: {e}", "own_threshold": None}

    thr = stage("yield", yield_stage)

    # 3-4. The sweeps.
    def sweeps(name: str, beds: list[Path], angles, speeds, replicates: int, stress: bool, bed_rest=None) -> dict:
        from .sweep import read_results, sweep

        scene = base.copy()
        if plan.start_x is not None:
            from . import paper

            scene.projectile.aim_x = None
            scene.projectile.start_x = (paper.START_X_FRACTION * scene.bed.width if plan.start_x == "paper"
                                        else float(plan.start_x))
            scene.validate()
        scene.effects.stress_output = stress
        scene.run.bed_rest_speed = bed_rest
        d = out / name
        rep = sweep(beds, angles, speeds, d, replicates=replicates, scene=scene, client=client, scheduler=scheduler,
                    n_workers=n_workers, quiet=quiet)
        rows = read_results(d / "results.csv")
        return {"dir": str(d), "runs": rep.total, "ok": sum(r["status"] == "ok" for r in rows),
                "failed": sum(r["status"] != "ok" for r in rows), "classes": dict(Counter(str(r.get("class")) for r in rows))}

    stage("map", lambda: sweeps("map", bed_paths, plan.map_angles, plan.map_speeds, plan.replicates, False))
    stage("series", lambda: sweeps("series", bed_paths[:1], plan.series_angles, plan.series_speeds, 1, True,
                                   plan.series_bed_rest_speed))

    # 5. Analysis and figures.
    def analysis() -> dict:
        from .analysis import analyze, analyze_many, measure
        from .records import impact_record
        from .sweep import read_results

        series_metrics, map_metrics = [], []
        for row in read_results(out / "series" / "results.csv"):
            if row["status"] != "ok":
                continue
            d = out / "analysis" / "series" / row["run_id"]
            mpath = d / "metrics.json"
            if not mpath.exists():
                analyze(impact_record(out / "series" / "runs" / f"{row['run_id']}.h5"), d, threshold=thr["threshold"],
                        threshold_source=thr["source"])
            m = json.loads(mpath.read_text())
            m["bed_label"] = row["bed"]
            series_metrics.append(m)
        mdir = out / "analysis" / "map"
        mdir.mkdir(parents=True, exist_ok=True)
        for row in read_results(out / "map" / "results.csv"):
            if row["status"] != "ok":
                continue
            mpath = mdir / f"{row['run_id']}.json"
            if not mpath.exists():
                m = measure(impact_record(out / "map" / "runs" / f"{row['run_id']}.h5"), only=("packing", "class", "crater"))
                mpath.write_text(json.dumps(json_safe(m)))
            m = json.loads(mpath.read_text())
            m["bed_label"] = row["bed"]
            map_metrics.append(m)
        fdir = out / "figures"
        fdir.mkdir(exist_ok=True)
        # The maps and site packing from the map runs; skin curves and depths from the series.
        # (the map with its uncertainty is the sweep's own, from its whole results table)
        figs = {k: f for k, f in analyze_many(map_metrics).items()
                if k.startswith(("behaviour_map", "site_packing")) and k != "behaviour_map_uncertain"}
        figs.update({k: f for k, f in analyze_many(series_metrics).items() if k.startswith(("skin_depth", "depth_versus"))})
        for name, fig in figs.items():
            fig.savefig(fdir / f"{name}.png", dpi=150)
        names = sorted(figs)
        for src, dst in ((out / "map" / "behaviour.png", "behaviour_map_with_uncertainty.png"),
                         (out / "map" / "behaviour.json", "behaviour.json")):
            if src.exists():
                shutil.copyfile(src, fdir / dst)
        skins = [m["skin"] for m in series_metrics if m.get("skin")]
        return {"figures": sorted(os.listdir(fdir)), "from_runs": {"map": len(map_metrics), "series": len(series_metrics)},
                "cross_run_figures": names, "skin_threshold": thr["threshold"], "skin_threshold_source": thr["source"],
                "skin_saturated_runs": sum(1 for s in skins if not s.get("valid", True))}

    stage("analysis", analysis)
    manifest["out_dir"] = str(out)
    _save(manifest_path, manifest)
    return manifest

