"""The whole study (``dfem study``) on the tiny scene: every stage, its outputs, and a rerun
that recomputes nothing."""

import json
import math

import pytest

from dfem import cli, paper
from dfem.scene import from_dict, from_toml
from dfem.study import StudyPlan, study
from dfem.sweep import read_results
from tiny import TINY

distributed = pytest.importorskip("distributed")

# Two tiny beds; 4 ms impacts from 2 mm above the surface; a 1 mm plate push at 0.1 m/s.
SCENE = {"projectile": {"start_height": 0.002}, "run": {"duration": 0.004}, "outputs": {"frame_interval": 0.002}}


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as c:
            yield c


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory, client):
    out = tmp_path_factory.mktemp("study")
    plan = StudyPlan(scene=from_dict(SCENE, base=from_toml(TINY)), seeds=[1, 2], map_angles="70", map_speeds="2,3",
                     series_angles="60", series_speeds="2", yield_options={"rate": 0.1, "distance": 0.001, "width": 0.02})
    return out, plan, study(out, plan, client=client, quiet=True)


def test_every_stage_writes_its_outputs(tiny_study):
    out, _, m = tiny_study
    st = m["stages"]
    assert set(st) == {"beds", "yield", "map", "series", "analysis"}
    assert sorted(st["beds"]["beds"]) == ["AA", "BB"] and (out / "beds" / "BB.h5").exists()
    assert st["beds"]["beds"]["AA"]["seed"] == 1 and st["beds"]["beds"]["BB"]["seed"] == 2
    # 2 beds x 1 angle x 2 speeds, and one series run on bed AA.
    assert (st["map"]["runs"], st["series"]["runs"]) == (4, 1)
    assert st["map"]["ok"] + st["map"]["failed"] == 4
    # The threshold is the push's own, or the paper's with the reason why.
    y = st["yield"]
    assert y["threshold"] > 0 and ("paper" in y["source"] or "yield.json" in y["source"])
    assert (out / "yield" / "yield.json").exists()
    figs = set(st["analysis"]["figures"])
    assert {"behaviour_map_AA.png", "behaviour_map_BB.png", "behaviour_map_with_uncertainty.png"} <= figs
    series_run = next((out / "analysis" / "series").iterdir())
    metrics = json.loads((series_run / "metrics.json").read_text())
    assert metrics["skin"]["threshold"] == pytest.approx(y["threshold"])
    assert json.loads((out / "study.json").read_text())["schema"] == "dfem.study/1"
    # Every impact leaves from the paper's fixed start (0.024 m here, not the scene's aim of
    # 0.03 m): its aim is about start_height / tan(70) downrange (the first touch moves it a little).
    start = paper.START_X_FRACTION * from_toml(TINY).bed.width
    for row in read_results(out / "map" / "results.csv"):
        if row["status"] == "ok":
            assert float(row["aim_x_m"]) == pytest.approx(start + 0.002 / math.tan(math.radians(70)), abs=2e-3), row


def test_a_rerun_recomputes_nothing(tiny_study, client):
    out, plan, first = tiny_study
    files = sorted(p for d in ("beds", "yield", "map/runs", "series/runs", "analysis") for p in (out / d).rglob("*")
                   if p.is_file())
    stamps = {p: p.stat().st_mtime_ns for p in files}
    again = study(out, plan, client=client, quiet=True)
    assert all(b["state"] == "complete before" for b in again["stages"]["beds"]["beds"].values())
    assert again["stages"]["map"]["runs"] == 4 and again["stages"]["map"]["ok"] == first["stages"]["map"]["ok"]
    # No bed, push, run or per-run analysis was written again.
    assert {p: p.stat().st_mtime_ns for p in files} == stamps


def test_the_command_names_bad_grids(tmp_path, capsys):
    assert cli.main(["study", "small", "-o", str(tmp_path / "s"), "--seeds", "1,x"]) == 2
    assert "seeds" in capsys.readouterr().err
