"""Scenes: validation messages, unknown keys, TOML round trip, presets, pouring."""

import math

import numpy as np
import pytest

from dfem import _core as core
from dfem import bed, paper, scene
from dfem.scene import SceneError, from_dict, from_toml, preset, to_toml


@pytest.mark.parametrize(
    "toml, message",
    [
        ("[projectile]\nangle_deg = 95", "projectile.angle_deg = 95.0: must be in (0, 90]"),
        ("[projectile]\nangle_deg = 0", "projectile.angle_deg = 0.0: must be in (0, 90]"),
        ("[projectile]\nspeed = -1", "projectile.speed = -1.0: must be finite and >= 0 (m/s)"),
        ("[projectile]\nlaunch = 'catapult'", "projectile.launch = 'catapult': must be 'velocity' or 'impulse'"),
        ("[projectile]\nrefinement = 9", "projectile.refinement = 9: must be an integer in [0, 4]"),
        ("[projectile]\naim_x = 5.0", "projectile.aim_x = 5.0: must be inside the bin"),
        ("[materials.grain]\npoisson_ratio = 0.5", "materials.grain.poisson_ratio = 0.5: must be in (-1, 0.5)"),
        ("[materials.disk]\nyoungs_modulus = 0", "materials.disk.youngs_modulus = 0.0: must be finite and > 0 (Pa)"),
        ("[materials.grain]\ndensity = -2600", "materials.grain.density = -2600.0: must be finite and > 0"),
        ("[materials]\nrestitution = 0", "materials.restitution = 0.0: must be in (0, 1]"),
        ("[materials]\nfriction = -0.1", "materials.friction = -0.1: must be finite and >= 0"),
        ("[bed]\nwidth = 0", "bed.width = 0.0: must be finite and > 0 (m)"),
        ("[bed]\npacking = 1.2", "bed.packing = 1.2: must be in (0, 1)"),
        ("[bed]\nseed = -3", "bed.seed = -3: must be an integer in [0, 2**63)"),
        ("[bed]\nlattice_spacing = 0.001", "bed.lattice_spacing = 0.001: must be >= "),
        ("[bed.grain]\nshape = 'hexagon'", "bed.grain.shape = 'hexagon': must be 'right', 'equilateral' or 'custom'"),
        ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.0, 0.003], [0.003, 0.0]]", "must be counter-clockwise"),
        ("[gravity]\nschedule = 'table'\ntable = [[0.0, -9.81], [0.0, -5.0]]", "must be strictly increasing"),
        ("[gravity]\nschedule = 'wobble'", "gravity.schedule = 'wobble'"),
        ("[settle]\nmass_scaling = 0.5", "settle.mass_scaling = 0.5: must be in [1, 1e4]"),
        ("[settle]\nmin_time = 5.0\nmax_time = 1.0", "settle.min_time = 5.0: must not exceed settle.max_time"),
        ("[numerics]\ndt_safety = 1.5", "numerics.dt_safety = 1.5: must be in (0, 1]"),
        ("[numerics]\nelement_law = 'plastic'", "numerics.element_law = 'plastic'"),
        ("[outputs]\nledger_interval = 0", "outputs.ledger_interval = 0: must be an integer >= 1"),
        ("[run]\nduration = 0", "run.duration = 0.0: must be finite and > 0 (s)"),
        ("[bed]\nwidth = 'wide'", "bed.width = 'wide': must be a number"),
        ("[effects]\nfriction = 1", "effects.friction = 1: must be true or false"),
    ],
)
def test_each_bad_field_gives_its_message(toml, message):
    with pytest.raises(SceneError) as e:
        from_toml(toml)
    assert any(message in p for p in e.value.problems), e.value.problems


def test_all_problems_are_listed_at_once_and_unknown_keys_are_errors():
    with pytest.raises(SceneError) as e:
        from_toml("[projectile]\nangle_deg = 95\nspeed = -1\nspin = 3\n[bed]\nwidht = 0.3\n[colour]\nred = 1\n")
    p = e.value.problems
    assert len(p) == 5, p
    assert any("projectile.spin: unknown key" in x for x in p)
    assert any("bed.widht: unknown key (allowed: width, depth" in x for x in p)
    assert any("colour: unknown key" in x for x in p)
    # The exception text lists every problem, one per line.
    assert str(e.value).count("\n") == 5


def test_toml_is_data_only_and_round_trips():
    for name in scene.PRESETS:
        s = preset(name)
        assert from_toml(to_toml(s)) == s
    # A scene file is parsed, never executed: Python in it is just a (bad) string.
    with pytest.raises(SceneError):
        from_toml("[bed]\nwidth = \"__import__('os').system('true')\"")
    with pytest.raises(SceneError) as e:
        from_toml("this is not toml =")
    assert "TOML syntax" in e.value.problems[0]


def test_presets_follow_the_reference_study():
    p = preset("paper")
    assert (p.bed.width, p.bed.depth) == (paper.BED_WIDTH, paper.BED_DEPTH)
    assert p.projectile.diameter == paper.PROJECTILE_DIAMETER and p.materials.friction == paper.FRICTION
    # the shake is the engine's table (Table 2), read from Python, not a copy of it
    t, a = core.shake_schedule()
    assert p.gravity.rows() == [(float(ti), float(ai[1])) for ti, ai in zip(t, a)]
    assert not hasattr(paper, "SHAKE_TABLE")
    # "about 8,500 grains": packing x bin area / grain area with legs of 3 mm.
    assert 8000 < p.bed.grain_count() < 9000
    s = preset("small")
    assert 1400 < s.bed.grain_count() < 1600
    assert s.bed.grain == p.bed.grain and s.projectile.diameter == p.projectile.diameter and s.projectile.aim_x == 0.05
    with pytest.raises(SceneError, match="preset = 'huge'"):
        preset("huge")


def test_overrides_keep_the_rest_of_the_base():
    s = from_dict({"projectile": {"angle_deg": 60.0}}, base=preset("small"))
    assert s.projectile.angle_deg == 60.0 and s.bed.width == preset("small").bed.width


def test_pouring_is_reproducible_from_the_seed_and_never_overlaps():
    s = from_dict({"bed": {"width": 0.05, "depth": 0.02}, "projectile": {"aim_x": 0.025}}, base=preset("small"))
    n1, t1 = bed.pour(s)
    n2, _ = bed.pour(s)
    assert np.array_equal(n1, n2)
    other = from_dict({"bed": {"seed": 2}}, base=s)
    assert not np.array_equal(bed.pour(other)[0], n1)
    v = n1[t1]
    # Counter-clockwise triangles of the right size.
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    np.testing.assert_allclose(area, 0.5 * s.bed.grain.size**2, rtol=1e-12)
    # Each grain stays within its own cell: centroids at least two grain radii apart,
    # so no two grains can touch; all inside the bin and above the floor.
    c = v.mean(axis=1)
    d = np.sqrt(((c[:, None, :] - c[None, :, :]) ** 2).sum(-1)) + np.eye(len(c))
    assert d.min() >= 2 * s.bed.grain.radius() * (1 - 1e-12)
    assert v[..., 0].min() >= 0 and v[..., 0].max() <= s.bed.width and v[..., 1].min() >= 0
    assert len(t1) == s.bed.grain_count()


def test_grain_shapes():
    g = scene.Grain(shape="equilateral", size=3e-3)
    assert math.isclose(g.area(), math.sqrt(3) / 4 * 9e-6, rel_tol=1e-12)
    assert math.isclose(g.radius(), 3e-3 / math.sqrt(3), rel_tol=1e-12)
    c = scene.Grain(shape="custom", vertices=[[0.0, 0.0], [4e-3, 0.0], [0.0, 1e-3]])
    assert math.isclose(c.area(), 2e-6, rel_tol=1e-12)
