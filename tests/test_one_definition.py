"""One definition of each thing: one free surface for aiming and every depth, one disk
mass (from its mesh), one shake table (the engine's; see also tests/test_scene.py)."""

import math

import numpy as np
import pytest

from dfem import _core, bed, io
from dfem.analysis import measure
from dfem.analysis.geometry import free_surface_profile
from dfem.cli import packaged_small_bed
from dfem.impact import impact
from dfem.projectile import lumped_mass_properties, mesh_mass_properties
from dfem.records import impact_record
from dfem.scene import from_dict, from_toml
from dfem.settle import settle
from tiny import TINY



def test_the_aiming_surface_is_the_analysis_free_surface():
    with io.open_run(packaged_small_bed()) as b:
        v, width = b.grain_vertices(-1), b.model.bin_width
    prof = free_surface_profile(v, 0.0, width)
    for x in np.linspace(0.01, width - 0.01, 13):
        assert bed.surface_height(v, x, width) == prof(x)
    xs, ys = bed.surface_profile(v, width)
    np.testing.assert_array_equal(xs, prof.x)
    np.testing.assert_array_equal(ys, prof.y)
    # the envelope passes over the grains: no grain vertex is above it by more than the
    # linear interpolation between two bin maxima can miss (half a bin of a 45 deg flank)
    vx, vy = v.reshape(-1, 2).T
    assert (vy - prof(vx)).max() <= 0.5 * (prof.x[1] - prof.x[0]) + 1e-12


def test_the_disk_mass_and_inertia_are_its_meshs_and_the_engines():
    r, rho = 0.5 * 16.15e-3, 2500.0
    nodes, quads = _core.disk_mesh((0.0, 0.0), r, 0)
    mass, inertia, c = mesh_mass_properties(nodes, quads, rho)
    # the boundary: the edges used by one quad only; the disk is the regular N-gon they bound
    edges = np.sort(np.stack([quads, np.roll(quads, -1, axis=1)], axis=-1).reshape(-1, 2), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    n_side = int((count == 1).sum())
    area = 0.5 * n_side * r * r * math.sin(2 * math.pi / n_side)  # inscribed regular polygon
    assert mass == pytest.approx(rho * area, rel=1e-12)
    assert mass < rho * math.pi * r * r  # pi r^2 rho overstates it
    # polar moment of a regular N-gon of circumradius r: A r^2 (2 + cos(2 pi / N)) / 6
    assert inertia == pytest.approx(rho * area * r * r * (2 + math.cos(2 * math.pi / n_side)) / 6, rel=1e-12)
    assert c == pytest.approx((0.0, 0.0), abs=1e-15)
    for rigid in (False, True):  # the engine's moment is its lumped nodes', rigid or not
        sim = _core.Simulation(nodes, materials=[[rho, 4.5e9, 0.2]], body_material=[0], quads=quads, body_rigid=[rigid])
        m_engine, i_engine, _ = sim.body_properties(0)
        m_n, x = sim.node_masses, sim.reference_positions
        r = x - (m_n[:, None] * x).sum(axis=0) / m_n.sum()
        assert mass == pytest.approx(m_engine, rel=1e-12)
        assert i_engine == pytest.approx(float((m_n * (r * r).sum(axis=1)).sum()), rel=1e-12)
    assert lumped_mass_properties(nodes, quads, rho) == pytest.approx((m_engine, i_engine), rel=1e-12)


def test_the_disk_turns_with_its_lumped_inertia_rigid_or_deformable():
    """The engine's kinetic energy of the disk spun rigidly is J w^2 / 2 with J the lumped
    nodes' moment (lumped_mass_properties), not the polygon's exact moment, whether the disk is built
    deformable or rigid: the rigid/deformable knob changes no inertia."""
    r, rho, w = 0.5 * 16.15e-3, 2500.0, 10.0
    nodes, quads = _core.disk_mesh((0.01, 0.02), r, 0)
    _, exact, _ = mesh_mass_properties(nodes, quads, rho, 0.5)
    _, j = lumped_mass_properties(nodes, quads, rho, 0.5)
    for rigid in (False, True):
        sim = _core.Simulation(nodes, materials=[[rho, 4.5e9, 0.2]], body_material=[0], quads=quads, body_rigid=[rigid],
                               config={"thickness": 0.5})
        sim.set_body_velocity(0, (0.0, 0.0), w)
        sim.step(1)
        assert sim.body_motion(0)[1] == pytest.approx(w, rel=1e-9)
        assert sim.energies["kinetic"] == pytest.approx(0.5 * j * w * w, rel=1e-9)
    assert j > 1.05 * exact  # 8 % for this mesh: the difference the test can see


@pytest.fixture(scope="module")
def tiny_impact(tmp_path_factory):
    d = tmp_path_factory.mktemp("one")
    settle(from_toml(TINY), d / "bed.h5", quiet=True)
    with io.open_run(d / "bed.h5") as b:
        scene = from_dict({"projectile": {"angle_deg": 70.0, "speed": 3.0, "aim_x": 0.03}, "run": {"duration": 0.012},
                           "outputs": {"frame_interval": 0.003}}, base=from_toml(b.scene_text))
    summary = impact(d / "bed.h5", d / "run.h5", scene, quiet=True)
    return d / "run.h5", summary


def test_the_impact_summary_and_the_metrics_measure_depths_from_the_same_surface(tiny_impact):
    path, summary = tiny_impact
    record = impact_record(path)
    m = measure(record, only=("crater", "energy"))
    pre = free_surface_profile(record.vertices_pre, 0.0, record.bin_bounds[1])
    assert summary["surface_y_m"] == pytest.approx(float(pre(record.aim_x)), abs=1e-15)
    assert summary["crater_depth_m"] == pytest.approx(m["crater"]["transient_depth_m"], abs=1e-12)
    assert max(0.0, summary["deepest_bottom_below_surface_m"]) == pytest.approx(m["crater"]["transient_depth_m"],
                                                                                abs=1e-12)
    assert m["crater"]["transient_depth_m"] > 0  # the 3 m/s shot does dig in: the comparison is not 0 == 0
    # the kinetic energy in the metrics uses the mesh's mass, which the run file holds
    with io.open_run(path) as run:
        mod = run.model
        quads = mod.quads[mod.quad_body == mod.projectile_body]
        mass, inertia = lumped_mass_properties(mod.nodes0, quads, 2500.0, mod.thickness)
    assert m["energy"]["projectile_mass_kg"] == pytest.approx(mass, rel=1e-12)
    v0 = record.track.velocity[0]
    w0 = record.track.spin[0]
    assert m["energy"]["kinetic_initial_j"] == pytest.approx(0.5 * mass * (v0 @ v0) + 0.5 * inertia * w0 * w0,
                                                             rel=1e-12)
