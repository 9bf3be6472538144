"""Beds and impacts end to end: settling, resuming, impacts, files, the command.

A tiny bed (about 80 grains, settled for a few milliseconds only) keeps these
fast; the shipped settled ``small`` bed is checked and used for the impact whose
energy ledger must balance.
"""

import json
import math
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest

from dfem import cli, io
from dfem.impact import impact
from dfem.projectile import launch
from dfem.scene import from_dict, from_toml, preset
from dfem.settle import fast_grains, rms_speed, settle
from dfem.simulation import make_simulation
from tiny import interrupt_after, tiny_text

TINY = tiny_text(threads=2)

SHOT = {"projectile": {"angle_deg": 70.0, "speed": 3.0, "aim_x": 0.03}, "run": {"duration": 0.012},
        "outputs": {"frame_interval": 0.003}, "effects": {"contact_output": True}}


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("bed") / "tiny_bed.h5"
    summary = settle(from_toml(TINY), path, quiet=True)
    return path, summary


@pytest.fixture(scope="module")
def tiny_impact(tiny_bed, tmp_path_factory):
    bed_path, _ = tiny_bed
    with io.open_run(bed_path) as b:
        scene = from_dict(SHOT, base=from_toml(b.scene_text))
    path = tmp_path_factory.mktemp("impact") / "tiny_impact.h5"
    return path, impact(bed_path, path, scene, quiet=True)


def _frames(path):
    with h5py.File(path, "r") as f:
        return {k: f[f"frames/{k}"][()] for k in ("time", "step", "positions", "velocities")}


def test_settling_is_reproducible_and_reports_why_it_ended(tiny_bed, tmp_path):
    path, summary = tiny_bed
    assert summary["stop_reason"].startswith("max_time")
    again = tmp_path / "again.h5"
    settle(from_toml(TINY), again, quiet=True)
    a, b = _frames(path), _frames(again)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    with io.open_run(path) as run:
        assert run.attrs["status"] == "complete" and run.attrs["stop_reason"] == summary["stop_reason"]
        assert run.summary["grains"] == len(run.model.triangles) == from_toml(TINY).bed.grain_count()


def test_a_settle_cut_short_names_its_fast_grains(tiny_bed):
    # Cut at 20 ms the poured grains are still falling: every one is fast, and together
    # they are the whole of the bed's kinetic energy.
    _, summary = tiny_bed
    fast = summary["fast_grains"]
    assert fast["speed_m_s"] == pytest.approx(10.0 * from_toml(TINY).settle.final_rest_speed)
    assert fast["count"] == summary["grains"] and fast["share_of_kinetic_energy"] == pytest.approx(1.0)
    assert f"{fast['count']} grains faster than {fast['speed_m_s']:g} m/s carry 100 % of its kinetic energy" in summary["stop_reason"]


def test_fast_grains_are_counted_by_their_own_speed_inside_the_bin():
    class Bed:  # three one-triangle grains of unit node masses, the last one beyond the right wall
        positions = np.array([[x + dx, y] for x in (0.1, 0.5, 1.5) for dx, y in ((0.0, 0.0), (0.1, 0.0), (0.0, 0.1))])
        velocities = np.zeros((9, 2))

    triangles = np.arange(9).reshape(3, 3)
    Bed.velocities[0:3] = [3e-4, 0.0]  # grain 0 at 3e-4 m/s
    Bed.velocities[3] = [0.0, 3e-4]  # grain 1: one node at 3e-4 m/s, its rms 1.7e-4 m/s
    Bed.velocities[6:9] = [1.0, 0.0]  # grain 2, outside the bin: not the bed
    masses = np.ones(9)
    assert fast_grains(Bed, masses, triangles, 1.0, 2e-4) == (1, pytest.approx(3.0 / 4.0))
    assert fast_grains(Bed, masses, triangles, 1.0, 1e-4) == (2, pytest.approx(1.0))
    assert fast_grains(Bed, masses, triangles, 1.0, 1e-3) == (0, 0.0)


def test_interrupted_settling_resumes_to_the_same_frames(tiny_bed, tmp_path, monkeypatch):
    path, _ = tiny_bed
    cut = tmp_path / "cut.h5"
    interrupt_after(monkeypatch, 9)
    with pytest.raises(KeyboardInterrupt):
        settle(from_toml(TINY), cut, quiet=False)
    monkeypatch.undo()
    with io.open_run(cut) as run:
        assert run.attrs["status"] == "running" and run.attrs["stop_reason"].startswith("interrupted") and run.checkpoint is not None
        kept = run.n_frames
    assert 1 <= kept < len(_frames(path)["time"])
    settle(from_toml(TINY), cut, quiet=True, resume=True)
    a, b = _frames(path), _frames(cut)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    with io.open_run(path) as x, io.open_run(cut) as y:
        for k, v in x.energies.items():
            assert np.array_equal(v, y.energies[k]), k


def test_impact_writes_track_frames_and_a_readable_layout(tiny_impact):
    path, summary = tiny_impact
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "dfem-run" and f.attrs["kind"] == "impact"
        n = f["model/nodes0"].shape[0]
        assert f["frames/positions"].shape[1:] == (n, 2)
        assert f["frames/stress"].shape[1:] == (f["model/triangles"].shape[0] + f["model/quads"].shape[0], 4)
        assert f["model/quads"].shape == (32, 4) and int(f["model"].attrs["projectile_body"]) >= 0
        for k in ("time", "position", "velocity", "spin", "in_contact", "contact_force"):
            assert f[f"track/{k}"].shape[0] == f["track/time"].shape[0] > 10
        assert f["track"].attrs["angle_deg"] == 70.0
        assert "contacts/offsets" in f["frames"]
        assert json.loads(f["summary"][()])["kind"] == "impact"
    assert summary["first_contact_s"] is not None
    # Frame 0 is the bed before the impact; the launch follows the aimed (ballistic) path: on it
    # the disk has, at the start height, the speed sqrt(V^2 + 2 g h) less than V = 3 m/s at contact.
    with io.open_run(path) as run:
        tr = run.track
        v0 = tr["velocity"][0]
        plan = launch(from_toml(run.scene_text), float(tr.attrs["surface_y"]), float(tr.attrs["touch_y"]))
        np.testing.assert_allclose(v0, plan.velocity, rtol=1e-12)
        h, g = plan.start_gap, 9.81
        assert math.isclose(np.hypot(*v0), math.sqrt(3.0**2 - 2 * g * h), rel_tol=1e-12)
        assert math.isclose(v0[0], 3.0 * math.cos(math.radians(70.0)), rel_tol=1e-12)
        # ... taken where the engine starts: at the end of the flight computed in closed form.
        assert run.frame(0).step == 0 and run.frame(0).time == summary["flight_closed_form_s"] > 0.0


def test_a_movie_shows_the_flight_computed_in_closed_form(tiny_impact, tmp_path):
    # The engine's frames begin at the end of the flight; the movie draws the flight before them,
    # at the frame interval from t = 0: the bed as frame 0 holds it, the disk on its parabola
    # (the track's samples interpolated: within g dt^2 / 8 of it, dt the track interval).
    from PIL import Image

    from dfem.export import export_movie, flight_frames
    from dfem.impact import free_flight

    path, summary = tiny_impact
    dt = SHOT["outputs"]["frame_interval"]
    with io.open_run(path) as run:
        frames, first, at = list(flight_frames(run)), run.frame(0), dict(run.track.attrs)
        sc, disk, n_frames = from_toml(run.scene_text), run.model.projectile_nodes, run.n_frames
    plan = launch(sc, at["surface_y"], at["touch_y"], at["touch_x"], at["aim_x"])
    bed = np.setdiff1d(np.arange(len(first.positions)), disk)
    times = [f.time for f in frames]
    # Every frame interval of the flight, from t = 0 to within half an interval of frame 0.
    assert len(frames) >= 2 and times == pytest.approx(dt * np.arange(len(frames)), abs=1e-15)
    assert first.time - 1.5 * dt <= times[-1] < first.time - 0.5 * dt and first.time == summary["flight_closed_form_s"]
    sag = 9.81 * sc.outputs.track_interval ** 2 / 8
    for f in frames:
        assert f.index == -1 and np.array_equal(f.positions[bed], first.positions[bed])
        moved = f.positions[disk].mean(axis=0) - first.positions[disk].mean(axis=0)
        expected = np.subtract(free_flight(plan, f.time)[0], free_flight(plan, first.time)[0])
        np.testing.assert_allclose(moved, expected, rtol=0, atol=2 * sag + 1e-12)
    out = export_movie(path, tmp_path / "m.gif", fps=10, dpi=30)
    with Image.open(out) as gif:
        assert gif.n_frames == len(frames) + n_frames


def test_interrupted_impact_resumes_to_the_same_frames_and_track(tiny_bed, tiny_impact, tmp_path, monkeypatch):
    bed_path, _ = tiny_bed
    path, _ = tiny_impact
    with io.open_run(bed_path) as b:
        scene = from_dict(SHOT, base=from_toml(b.scene_text))
    cut = tmp_path / "cut.h5"
    interrupt_after(monkeypatch, 40)
    with pytest.raises(KeyboardInterrupt):
        impact(bed_path, cut, scene, quiet=False)
    monkeypatch.undo()
    impact(bed_path, cut, quiet=True, resume=True)
    a, b = _frames(path), _frames(cut)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    with io.open_run(path) as x, io.open_run(cut) as y:
        for k in x.track:
            assert np.array_equal(x.track[k], y.track[k]), k


def test_vtu_files_are_readable_by_meshio(tiny_impact, tmp_path):
    from dfem.export import export_vtk

    path, _ = tiny_impact
    with io.open_run(path) as run:
        pvd = export_vtk(run, tmp_path / "vtk")
        n_frames, n_tri = run.n_frames, len(run.model.triangles)
    vtus = sorted((tmp_path / "vtk").glob("*.vtu"))
    assert pvd.exists() and len(vtus) == n_frames
    m = meshio.read(vtus[-1])
    assert {c.type: len(c.data) for c in m.cells} == {"triangle": n_tri, "quad": 32}
    assert "von_mises_stress" in m.cell_data and "velocity" in m.point_data


SHIPPED = cli.packaged_small_bed()


@pytest.mark.skipif(not SHIPPED.exists(), reason="the settled small bed is not shipped in this checkout")
def test_shipped_small_bed_is_settled():
    with io.open_run(SHIPPED) as run:
        scene = from_toml(run.scene_text)
        assert run.kind == "bed" and run.attrs["status"] == "complete" and run.attrs["stop_reason"].startswith("bed at rest")
        assert abs(len(run.model.triangles) - preset("small").bed.grain_count()) == 0
        f = run.frame(-1)
        v = f.positions[run.model.triangles]
        # Every grain inside the bin.
        assert v[..., 0].min() >= -1e-6 and v[..., 0].max() <= scene.bed.width + 1e-6 and v[..., 1].min() >= -1e-6
        # Still: rms grain speed below the finished bed's threshold (1 um in 0.1 s).
        m = np.full(len(f.velocities), scene.materials.grain.density * 0.5 * scene.bed.grain.size**2 / 3)
        rms = math.sqrt((m * (f.velocities**2).sum(1)).sum() / m.sum())
        assert rms < scene.settle.final_rest_speed
        # No overlap deeper than the allowed fraction of the grain's inradius.
        assert run.summary["max_overlap_fraction"] < scene.numerics.max_penetration_fraction
        # A settled bed of right triangles packs loosely-to-densely: between 0.6 and 0.9.
        assert 0.6 < run.summary["bulk_packing"] < 0.9


@pytest.mark.skipif(not SHIPPED.exists(), reason="the settled small bed is not shipped in this checkout")
def test_impact_on_the_small_bed_balances_energy_and_slows_the_projectile(tmp_path):
    scene = from_dict({"projectile": {"angle_deg": 30.0, "speed": 5.0}, "run": {"duration": 0.02}}, base=preset("small"))
    out = tmp_path / "small_impact.h5"
    summary = impact(SHIPPED, out, scene, quiet=True)
    with io.open_run(out) as run:
        e = run.energies
        tr = run.track
    # The ledger balances within 1 % of its largest term over the whole impact.
    assert np.nanmax(e["balance_relative"]) < 0.01
    # The bed took energy: the projectile ends slower than it was launched.
    assert summary["first_contact_s"] is not None
    assert np.hypot(*tr["velocity"][-1]) < 5.0
    assert e["friction_dissipation"][-1] > 0 and e["contact_damping_dissipation"][-1] > 0


def test_command_line(tiny_bed, tiny_impact, tmp_path, capsys):
    bed_path, _ = tiny_bed
    run_path, _ = tiny_impact
    assert cli.main(["info", str(run_path)]) == 0
    assert "impact" in capsys.readouterr().out
    scene_file = tmp_path / "tiny.toml"
    scene_file.write_text(TINY.replace("max_time = 0.02", "max_time = 0.005"))
    assert cli.main(["settle", str(scene_file), "-o", str(tmp_path / "b.h5"), "--quiet"]) == 0
    assert (tmp_path / "b.h5").exists()
    assert cli.main(["impact", str(bed_path), "-o", str(tmp_path / "i.h5"), "--angle", "70", "--speed", "3", "--aim-x", "0.03",
                     "--duration", "0.004", "--quiet"]) == 0
    assert cli.main(["export", str(run_path), "--vtk", str(tmp_path / "vtk"), "--movie", str(tmp_path / "m.gif"), "--quiet"]) == 0
    assert (tmp_path / "vtk" / "run.pvd").exists() and (tmp_path / "m.gif").exists()
    assert cli.main(["analyze", str(run_path), "-o", str(tmp_path / "ana"), "--quiet"]) == 0
    metrics = json.loads((tmp_path / "ana" / "metrics.json").read_text())
    assert metrics["impact"]["angle_deg"] == 70.0 and metrics["figures"]
    assert all((tmp_path / "ana" / f).exists() for f in metrics["figures"])
    assert cli.main(["scene", "small"]) == 0
    assert from_toml(capsys.readouterr().out) == preset("small")
    # Bad input: one clear message and a non-zero exit.
    bad = tmp_path / "bad.toml"
    bad.write_text("[projectile]\nangle_deg = 95\n")
    assert cli.main(["settle", str(bad), "-o", str(tmp_path / "x.h5"), "--quiet"]) == cli.EXIT_INPUT
    assert "projectile.angle_deg = 95" in capsys.readouterr().err
    assert cli.main(["impact", str(tmp_path / "missing.h5"), "-o", str(tmp_path / "y.h5")]) == cli.EXIT_INPUT


@pytest.mark.skipif(not SHIPPED.exists(), reason="the settled small bed is not shipped in this checkout")
def test_demo_writes_what_it_says(tmp_path):
    out = tmp_path / "demo"
    assert cli.main(["demo", "-o", str(out), "--duration", "0.012", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bed_reused"] is True
    for f in ("impact.h5", "snapshot.png", "energy.png", "summary.json", "analysis/metrics.json"):
        assert (out / f).exists(), f
    assert Path(summary["movie"]).name == "impact.mp4" and (out / "impact.mp4").exists()  # on every install
    assert set(summary["files"]) >= {"impact.h5", "snapshot.png", "energy.png"}


MASS_SCALED = """
preset = "small"
[bed]
width = 0.02
depth = 0.03
[gravity]
schedule = "constant"
[settle]
max_time = 1.0
mass_scaling = 16.0
frame_interval = 0.1
[projectile]
aim_x = 0.01
"""


@pytest.fixture(scope="module")
def scaled_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("scaled") / "scaled.h5"
    return path, settle(from_toml(MASS_SCALED), path, quiet=True)


def test_a_mass_scaled_bed_rests_under_its_true_weight(scaled_bed):
    # Settled with 16 x the grain density, then unloaded to g / 16: loaded with the true
    # density under g (as an impact loads it), the bed must stay where it is. Without the
    # unloading it springs up, releasing 15/16 of its contact energy (measured: 52 um in 5 ms).
    path, summary = scaled_bed
    assert summary["stop_reason"].startswith("bed at rest after unloading to g / 16")
    with io.open_run(path) as b:
        scene = from_toml(b.scene_text)
        state, _ = b.checkpoint
        model = b.model
    sim = make_simulation(model, scene)
    sim.set_gravity([0.0], [[0.0, -scene.gravity.g]])
    sim.load_state(state, allow_extension=True)
    x0 = sim.positions.copy()
    sim.run_until(0.005)
    # Still: the bed as a whole (its centre of mass) by less than a tenth of what the
    # skin-zone threshold (3e-4) would read over a grain. Not each node: a grain on the
    # surface of a bed settled to 2 mm/s may slip into place by up to a micron, and which
    # one does changes with the last bit of the contact law.
    m = sim.node_masses
    shift = np.abs((m[:, None] * (sim.positions - x0)).sum(axis=0) / m.sum()).max()
    assert shift < 0.1 * 3e-4 * scene.bed.grain.size, f"the bed moved {shift:.2e} m"
    assert rms_speed(sim, sim.node_masses) < 0.01 * scene.settle.rest_speed


def test_settling_interrupted_while_unloading_resumes_to_the_same_bed(scaled_bed, tmp_path, monkeypatch):
    path, _ = scaled_bed
    interrupt_after(monkeypatch, 3, phase="unload")
    cut = tmp_path / "cut.h5"
    with pytest.raises(KeyboardInterrupt):
        settle(from_toml(MASS_SCALED), cut, quiet=False)
    monkeypatch.undo()
    with io.open_run(cut) as run:
        assert run.checkpoint[1]["phase"] == "unload"
    settle(from_toml(MASS_SCALED), cut, quiet=True, resume=True)
    a, b = _frames(path), _frames(cut)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_an_impact_on_a_mass_scaled_bed_says_so(scaled_bed, tmp_path):
    path, bed_summary = scaled_bed
    with io.open_run(path) as b:
        scene = from_dict({"projectile": {"angle_deg": 90.0, "speed": 1.0, "aim_x": 0.01}, "run": {"duration": 0.001}},
                          base=from_toml(b.scene_text))
    with pytest.warns(RuntimeWarning, match="mass scaling 16"):
        summary = impact(path, tmp_path / "on_scaled.h5", scene, quiet=True)
    assert summary["bed_mass_scaling"] == 16.0
    assert summary["bed_rms_speed_m_s"] == pytest.approx(bed_summary["rms_grain_speed_m_s"])
