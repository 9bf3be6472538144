"""The plate push on a tiny settled bed: the plate's reaction against the weight it carries,
and the dfem yield command's outputs."""

import collections
import json
import math
import statistics

import numpy as np
import pytest

from dfem import cli
from dfem.plate import SCHEMA, PlatePush, read_threshold
from dfem.scene import from_toml
from dfem.settle import rms_speed, settle
from tiny import tiny_text

TINY = tiny_text(max_time=0.3, frame_interval=0.1)


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    """A tiny bed (about 80 grains) settled until at rest or 0.3 s: the plate must meet a bed,
    not grains still falling from the pouring lattice."""
    path = tmp_path_factory.mktemp("bed") / "tiny_bed.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


def test_a_plate_pressed_slowly_into_the_bed_reaches_the_column_weight_and_the_bed_balances_it(tiny_bed):
    # Pushed at 5 mm/s (the plate's Froude number v^2 / (g d) ~ 1e-3: grains do not fly off it),
    # the plate must come to carry the weight of the grain column under it within a grain size
    # of travel, as the median of its 1 um means over 50 um of travel (a loose top grain it
    # first meets is knocked ahead in a spike, which is not carrying the column). Then, over
    # a further 0.1 mm of push, the grains obey the impulse-momentum balance exactly
    # (central differences conserve it step by step, up to the local dashpot):
    #     -sum_obstacles integral R_y dt - W T = P_y(end) - P_y(start)
    # (R: the force of the grains on each obstacle, y up: floor, walls and plate, each read on
    # its own contacts; W = sum m g). Slow means P_y barely changes, so the floor and walls
    # carry W plus what the plate presses with: a reading of the wrong obstacle, a sign slip or
    # a plate force that never reached the grains breaks it by far more than the tolerance.
    push = PlatePush(tiny_bed, width=0.02, gap=1e-4, rate=5e-3, threads=1)
    sim = push.sim
    chunk = max(1, round(1e-6 / push.rate / sim.dt))  # 1 um of travel
    grain = push.scene.bed.grain.size
    recent = collections.deque(maxlen=50)
    force = 0.0
    while len(recent) < recent.maxlen or force < push.column_weight:
        recent.append(push.advance(chunk))
        force = statistics.median(recent)
        assert push.travel() < push.gap + grain, (
            f"the plate went {push.travel() * 1e3:.2f} mm without carrying the column weight "
            f"{push.column_weight:.3g} N (last {force:.3g} N)")
    masses = sim.node_masses
    g = push.scene.gravity.g
    weight = float(masses.sum() * g)
    assert weight == pytest.approx(push.grain_weight, rel=1e-6)  # lumped masses: rho x area (settled) x thickness
    p0 = float((masses * sim.velocities[:, 1]).sum())
    impulse = np.zeros(len(sim.obstacle_names))
    steps = round(1e-4 / push.rate / sim.dt)
    speed = 0.0
    for k in range(steps):
        sim.step(1)
        impulse += sim.reactions[:, 1] * sim.dt
        if k % 500 == 0:
            speed = max(speed, rms_speed(sim, masses))
    p1 = float((masses * sim.velocities[:, 1]).sum())
    span = steps * sim.dt
    assert sim.obstacle_names[push.index] == "plate"
    plate_mean = impulse[push.index] / span
    assert plate_mean > 0.1 * push.column_weight  # the plate presses on the bed through the window
    assert speed < 1e-2  # slow: rms grain speed (m/s)
    balance = -impulse.sum() - weight * span - (p1 - p0)
    assert abs(balance) <= 0.02 * (weight + plate_mean) * span, (impulse / span, weight, (p1 - p0) / span)


def test_dfem_yield_writes_its_outputs_and_the_threshold_can_be_read_back(tiny_bed, tmp_path, capsys):
    out = tmp_path / "yield"
    status = cli.main(["yield", str(tiny_bed), "-o", str(out), "--width", "0.02", "--distance", "0.001",
                       "--rate", "0.02", "--threads", "1", "--quiet"])
    data = json.loads((out / "yield.json").read_text())
    assert data["schema"] == SCHEMA
    # The rule is stated with its numbers (no template left unfilled).
    assert "10% below the tangent" in data["rule"]["yield"] and not any("{" in t for t in data["rule"].values())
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


@pytest.mark.parametrize("failure", [KeyboardInterrupt(), RuntimeError("simulation failed at step 12: a test")])
def test_a_push_that_fails_or_is_interrupted_keeps_what_it_measured(failure, tiny_bed, tmp_path, monkeypatch):
    from dfem import plate

    advance, calls = plate.PlatePush.advance, []

    def failing(self, steps):
        calls.append(steps)
        if len(calls) == 40:
            raise failure
        return advance(self, steps)

    monkeypatch.setattr(plate.PlatePush, "advance", failing)
    out = tmp_path / "yield"
    with pytest.raises(type(failure)):
        plate.yield_test(tiny_bed, out, width=0.02, distance=0.001, rate=0.02, threads=1, quiet=True)
    data = json.loads((out / "yield.json").read_text())
    curve = np.loadtxt(out / "force_curve.csv", delimiter=",", skiprows=1)
    assert data["run"]["complete"] is False
    assert data["run"]["stopped"].startswith(type(failure).__name__)
    assert len(curve) == 40  # the start and the 39 samples taken before the failure
    assert f"at {1e3 * curve[-1, 0]:.3f} mm of travel" in data["run"]["stopped"]
    assert curve[-1, 0] < 0.001
    again = plate.reanalyse(out)  # what was kept can be analysed again without the engine
    assert again["run"]["complete"] is False and again["max_force_n"] == pytest.approx(curve[:, 1].max())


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
