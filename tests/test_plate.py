"""The plate push on a tiny settled bed: the plate's reaction against the weight it carries,
and the dfem yield command's outputs."""

import json
import math

import numpy as np
import pytest

from dfem import cli
from dfem.plate import SCHEMA, PlatePush, read_threshold
from dfem.scene import from_toml
from dfem.settle import rms_speed, settle

TINY = """
preset = "small"
[bed]
width = 0.04
depth = 0.012
[gravity]
schedule = "constant"
[settle]
max_time = 0.02
frame_interval = 0.005
[numerics]
threads = 1
"""


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("bed") / "tiny_bed.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


def test_a_plate_pressed_slowly_into_the_bed_reaches_the_column_weight_and_the_floor_carries_it(tiny_bed):
    # Pushed at 5 mm/s (the plate's Froude number v^2 / (g d) ~ 1e-3: grains do not fly off it),
    # the plate must come to carry the weight of the grain column under it within a grain size
    # of travel. Held there and left to come to rest, the grains are in static equilibrium, so
    # the vertical reactions of every obstacle (floor, walls, plate: each measured on its own
    # contacts) must balance the grains' weight exactly:
    #     R_floor + R_left + R_right + R_plate = -W_grains   (R: force of the grains on it, y up)
    # With the plate pressing (R_plate > 0) the floor carries W_grains + R_plate, not W_grains:
    # a reading of the wrong obstacle, a sign slip or a force left over from a step would break it.
    push = PlatePush(tiny_bed, width=0.02, gap=1e-4, rate=5e-3, threads=1)
    sim = push.sim
    chunk = max(1, round(1e-6 / push.rate / sim.dt))  # 1 um of travel
    grain = push.scene.bed.grain.size
    force = 0.0
    while force < push.column_weight:
        force = push.advance(chunk)
        assert push.travel() < push.gap + grain, (
            f"the plate went {push.travel() * 1e3:.2f} mm without carrying the column weight "
            f"{push.column_weight:.3g} N (last {force:.3g} N)")
    push.hold()
    sim.run_until(sim.time + 0.01)
    masses = sim.node_masses
    assert rms_speed(sim, masses) < 1e-3  # at rest: the balance below is a static one
    n = 200
    reactions = np.zeros(len(sim.obstacle_names))
    for _ in range(n):
        sim.step(1)
        reactions += sim.reactions[:, 1] / n
    r_plate = reactions[push.index]
    assert sim.obstacle_names[push.index] == "plate"
    assert r_plate > 0.1 * push.column_weight  # still pressing on the bed
    w = push.grain_weight
    assert abs(reactions.sum() + w) <= 0.02 * (w + r_plate), (reactions, w)


def test_dfem_yield_writes_its_outputs_and_the_threshold_can_be_read_back(tiny_bed, tmp_path, capsys):
    out = tmp_path / "yield"
    status = cli.main(["yield", str(tiny_bed), "-o", str(out), "--width", "0.02", "--distance", "0.001",
                       "--rate", "0.02", "--threads", "1", "--quiet"])
    data = json.loads((out / "yield.json").read_text())
    assert data["schema"] == SCHEMA
    assert {p.name for p in out.iterdir()} >= {"yield.json", "force_curve.csv", "push_frames.h5",
                                               "force_displacement.png"}
    curve = np.loadtxt(out / "force_curve.csv", delimiter=",", skiprows=1)
    assert curve[-1, 0] == pytest.approx(0.001, abs=2e-5)  # the travel asked for
    assert data["max_force_n"] == pytest.approx(curve[:, 1].max())
    if data["threshold"] is not None:
        assert status == 0 and data["yield"]["found"]
        assert data["threshold"] == data["strain"]["median"] > 0
        assert read_threshold(out / "yield.json")[0] == data["threshold"]
    else:
        assert status == cli.EXIT_RUN and data["yield"]["reason"]
        with pytest.raises(ValueError, match="found no yield threshold"):
            read_threshold(out / "yield.json")


def test_bad_plate_pushes_are_refused_with_what_is_allowed(tiny_bed, tmp_path):
    with pytest.raises(ValueError, match=r"width = 0.05 m: the plate must be narrower than the bin \(0.04 m\)"):
        PlatePush(tiny_bed, width=0.05)
    with pytest.raises(ValueError, match=r"rate = -1: must be a finite number > 0 \(m/s\)"):
        PlatePush(tiny_bed, width=0.02, rate=-1)
    with pytest.raises(ValueError, match="mass_scaling = 0.5: must be a finite number >= 1"):
        PlatePush(tiny_bed, width=0.02, mass_scaling=0.5)
    bad = tmp_path / "not_yield.json"
    bad.write_text(json.dumps({"schema": "something else"}))
    with pytest.raises(ValueError, match="expected 'dfem.yield/1'"):
        read_threshold(bad)
    assert math.isfinite(PlatePush(tiny_bed, width=0.02).column_weight)
