"""Hard impacts on the shipped settled ``small`` bed: twice the study's top speed
head-on, a graze, and a steep shot, each either balancing its energy ledger or
stopping with the engine's named error; plus what the physics says about them
(steeper and faster digs deeper).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from dfem import _core, io
from dfem.analysis.crater import transient_crater_depth
from dfem.analysis.geometry import free_surface_profile
from dfem.impact import impact
from dfem.records import impact_record
from dfem.scene import from_dict, preset

SHIPPED = Path(__file__).resolve().parent.parent / "python" / "dfem" / "data" / "small_bed.h5"
pytestmark = pytest.mark.skipif(not SHIPPED.exists(), reason="the settled small bed is not shipped in this checkout")

SHOTS = {
    # name: (speed m/s, angle deg, start height m, aim x m)
    # head-on at twice the study's top speed: stops within about a diameter, buried
    "head-on 20 m/s": (20.0, 90.0, 0.022, 0.07),
    "steep 5 m/s": (5.0, 90.0, 0.022, 0.07),
    "graze 5 m/s at 12 deg": (5.0, 12.0, 0.004, 0.06),
}


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    out = {}
    for name, (speed, angle, height, aim) in SHOTS.items():
        scene = from_dict({
            # the straight-line launch these shots were defined with: the head-on shot's depth at 12 ms
            # is in its slow sinking phase and moves by millimetres with a 0.2 mm change of the start
            "projectile": {"angle_deg": angle, "speed": speed, "start_height": height, "aim_x": aim, "launch_at": "start"},
            "run": {"duration": 0.012, "stop_at_rest": False},
            "outputs": {"frame_interval": 0.006},
        }, base=preset("small"))
        path = tmp_path_factory.mktemp("hard") / (name.replace(" ", "_") + ".h5")
        summary = impact(SHIPPED, path, scene, quiet=True)
        rec = impact_record(path)
        x_min, x_max, _ = rec.bin_bounds
        tcd = transient_crater_depth(rec.track, free_surface_profile(rec.vertices_pre, x_min, x_max))
        with io.open_run(path) as run:
            energies, status = run.energies, run.attrs["status"]
        out[name] = dict(summary=summary, status=status, record=rec, tcd=tcd.depth, energies=energies, speed=speed, aim=aim)
    return out


@pytest.mark.parametrize("name", list(SHOTS))
def test_hard_shot_completes_with_a_balanced_ledger(shots, name):
    s = shots[name]
    assert s["status"] == "complete", s["status"]
    e = s["energies"]
    assert np.all(np.isfinite(e["balance_relative"]))
    assert np.nanmax(e["balance_relative"]) < 0.01, f"{name}: balance error {np.nanmax(e['balance_relative']):.3%}"
    tr = s["record"].track
    assert np.isfinite(tr.position).all() and np.isfinite(tr.velocity).all()
    assert tr.in_contact.any(), f"{name}: the projectile never touched the bed"
    # The bed only takes energy: never faster than launched plus what gravity gave.
    drop = tr.position[0, 1] - tr.position[:, 1].min()
    assert np.hypot(*tr.velocity.T).max() <= math.sqrt(s["speed"] ** 2 + 2 * 9.81 * max(drop, 0.0)) * (1 + 1e-6)


def test_steeper_and_faster_digs_deeper(shots):
    # (At 12 ms the head-on shot is still sinking slowly: its depth moves by a millimetre
    # with the aim (7.3-8.9 mm at 69-71 mm, measured), so only the order is asserted.)
    graze, steep, fast = (shots[k]["tcd"] for k in ("graze 5 m/s at 12 deg", "steep 5 m/s", "head-on 20 m/s"))
    assert 0 < graze < steep < fast, (graze, steep, fast)


def test_a_shot_beyond_the_contact_stiffness_stops_with_a_named_error_and_keeps_the_file(tmp_path):
    # 400 m/s head-on: a penalty of 0.1 E (held there: impact_overlap 0) cannot stop the disk within half a grain.
    scene = from_dict({"projectile": {"angle_deg": 90.0, "speed": 400.0, "aim_x": 0.07}, "run": {"duration": 0.002},
                       "numerics": {"impact_overlap": 0.0}, "outputs": {"frame_interval": 0.0005}}, base=preset("small"))
    path = tmp_path / "too_fast.h5"
    with pytest.raises(_core.SimulationError) as err:
        impact(SHIPPED, path, scene, quiet=True)
    # A grain struck at v sinks v sqrt(m_grain / k_n) = 1.9 mm into the disk before it moves
    # off (m_grain = 0.0117 kg/m, k_n = 0.1 E_pair = 5.5e8 N/m): beyond half its inradius (0.44 mm).
    assert err.value.kind == "deep_penetration", str(err.value)
    assert "penalty_scale" in str(err.value) and f"step {err.value.step}" in str(err.value)
    with io.open_run(path) as run:
        assert run.attrs["status"].startswith("failed") and run.n_frames >= 1
        assert run.attrs["stop_reason"]
