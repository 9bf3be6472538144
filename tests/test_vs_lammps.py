"""The LAMMPS comparison's own set-up (benchmarks/lammps_bed.py, vs_lammps.py, appendix_i_lammps.py):
geometry helpers without LAMMPS; the LAMMPS model against contact theory where `lammps` is installed."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import lammps_bed as lb  # noqa: E402

GRAIN = lb.Material(2600.0, 7.0e9, 0.2)
D = 2.394e-3


# ---------------------------------------------------------------- no LAMMPS needed

def test_equal_area_disk_of_the_3mm_triangle_is_the_papers_grain():
    assert lb.triangle_area(3e-3) == pytest.approx(4.5e-6)
    # Appendix I's 2.394 mm disk has the area of the 3 mm right triangle
    assert lb.equal_area_diameter(lb.triangle_area(3e-3)) == pytest.approx(2.394e-3, rel=2e-4)
    d = lb.equal_area_diameter(1.0)
    assert math.pi * d * d / 4 == pytest.approx(1.0)


def test_grain_count_fills_the_bin_at_the_packing():
    n = lb.grain_count(0.32, 0.16, D, 0.82)
    assert abs(n * math.pi * D * D / 4 / (0.32 * 0.16) - 0.82) < 1.0 / n
    assert lb.grain_count(0.32, 0.08, D, 0.82) == pytest.approx(n / 2, abs=1)


def test_surface_profile_is_the_highest_disk_top_over_each_column():
    # one disk of radius 3 mm centred at x = 5 mm, y = 10 mm; columns of 2 mm over a 20 mm bin
    x, top = lb.surface_profile([5e-3], [10e-3], [3e-3], 20e-3, 2e-3)
    assert len(x) == 10 and x[0] == pytest.approx(1e-3)
    assert top[2] == pytest.approx(13e-3)  # column [4, 6] mm holds the centre: the top of the disk
    assert top[1] == pytest.approx(10e-3 + math.sqrt(9 - 1) * 1e-3)  # [2, 4] mm: reaches 1 mm from the centre
    assert top[3] == pytest.approx(top[1])  # [6, 8] mm: the same, on the other side
    assert top[0] == 0.0 and top[4] == 0.0  # [0, 2] and [8, 10] mm: reached only at the equator's point
    assert np.all(top[5:] == 0.0)  # no disk there: the floor
    # a lower disk under a higher one does not show; the max is per column
    x, top = lb.surface_profile([5e-3, 5e-3], [10e-3, 2e-3], [3e-3, 2e-3], 20e-3, 2e-3)
    assert top[2] == pytest.approx(13e-3)


def test_crater_and_ke_zero_from_synthetic_profiles():
    import appendix_i_lammps as ap

    x = np.arange(0.001, 0.32, 0.002)
    before = np.full_like(x, 0.16)
    after = before.copy()
    pit = np.abs(x - 0.16) < 0.02  # a 40 mm wide pit, 10 mm deep
    after[pit] -= 0.01
    after[(x > 0.185) & (x < 0.195)] += 0.004  # a 4 mm mound downrange
    c = ap.crater(x, before, after, 0.16, D)
    assert c["depth_m"] == pytest.approx(0.01)
    assert c["width_m"] == pytest.approx(0.04, abs=0.0021)
    assert c["mound_height_m"] == pytest.approx(0.004) and c["downrange_mound_x_m"] > 0.18
    t = np.linspace(0, 0.1, 101)
    ke = np.where(t < 0.065, 1.0 - t / 0.065, 0.0)
    assert ap.ke_zero_time(t, ke, 1e-3) == pytest.approx(0.065, abs=0.0011)


def test_rayleigh_time_and_hertz_contact_time():
    tr = lb.rayleigh_time(0.5 * D, GRAIN)
    shear = 7e9 / 2.4
    assert tr == pytest.approx(math.pi * 0.5 * D * math.sqrt(2600 / shear) / (0.1631 * 0.2 + 0.8766))
    assert 3e-6 < tr < 5e-6
    # contact time falls as v^-1/5
    t1, t2 = (lb.hertz_contact_time(D, GRAIN, D, GRAIN, v) for v in (1.0, 32.0))
    assert t1 / t2 == pytest.approx(2.0)


def test_vs_lammps_without_lammps_says_how_to_install_and_exits_2(monkeypatch, capsys):
    import vs_lammps

    def missing():
        raise ImportError("no lammps")

    monkeypatch.setattr(vs_lammps.lb, "lammps_class", missing)
    assert vs_lammps.main() == 2
    assert "pip install '.[lammps]'" in capsys.readouterr().err


# ---------------------------------------------------------------- the LAMMPS model against theory

@pytest.fixture
def lammps():
    pytest.importorskip("lammps")
    return lb


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_head_on_collision_rebounds_with_the_set_restitution(lammps, e):
    bed = lammps.LammpsBed(0.05, D, GRAIN, friction=0.84, restitution=e, gravity=0.0, walls=False)
    v0 = 0.5
    bed.add_atoms(np.array([[0.02, 0.01], [0.02 + 1.2 * D, 0.01]]), D, GRAIN.density,
                  velocity=np.array([[v0, 0.0], [-v0, 0.0]]))
    bed.run(int(3 * 0.2 * D / v0 / bed.dt))  # long enough to close the gap, collide and separate
    a = bed.arrays()
    rel = a["v"][1, 0] - a["v"][0, 0]
    assert rel / (2 * v0) == pytest.approx(e, rel=0.05)
    assert a["v"][:, 1] == pytest.approx([0.0, 0.0], abs=1e-12)  # the plane and the line are kept
    assert a["mass"][0] == pytest.approx(lb.sphere_mass(D, GRAIN.density), rel=1e-9)
    bed.close()


def test_disk_resting_on_the_floor_carries_its_weight_at_the_hertz_overlap(lammps):
    bed = lammps.LammpsBed(0.05, D, GRAIN, friction=0.84, restitution=0.5, gravity=9.81)
    bed.add_atoms(np.array([[0.025, 0.5 * D]]), D, GRAIN.density)
    bed.run(30000)
    a = bed.arrays()
    w = a["mass"][0] * 9.81
    f = np.array(bed.lmp.numpy.extract_atom("f")[:1])[0]
    assert abs(f[1]) < 1e-6 * w  # gravity and the floor's force cancel
    # Hertz against a wall of the same material: W = 4/3 E* sqrt(r d) d, E* = E / (2 (1 - nu^2))
    es = lb.effective_modulus(GRAIN, GRAIN)
    delta = (w / (4.0 / 3.0 * es * math.sqrt(0.5 * D))) ** (2.0 / 3.0)
    assert 0.5 * D - a["x"][0, 1] == pytest.approx(delta, rel=0.01)
    assert abs(a["v"][0, 1]) < 1e-6
    bed.close()


@pytest.mark.parametrize("inertia, factor", [("sphere", 0.4), ("disc", 0.5)])
def test_sliding_particle_ends_rolling_at_the_speed_its_inertia_gives(lammps, inertia, factor):
    # Coulomb friction on the floor spins the particle up until it rolls: v = v0 / (1 + I / (m r^2)),
    # 5/7 v0 for a sphere's inertia, 2/3 v0 for a disc's (``fix nve/sphere disc``)
    v0, mu, g = 0.1, 0.84, 9.81
    bed = lammps.LammpsBed(0.2, D, GRAIN, friction=mu, restitution=0.5, gravity=g, inertia=inertia)
    assert bed.inertia_factor == factor
    bed.add_atoms(np.array([[0.02, 0.5 * D]]), D, GRAIN.density, velocity=np.array([[v0, 0.0]]))
    slip = v0 * factor / ((1.0 + factor) * mu * g)  # time until it rolls: friction mu m g decelerates and spins it
    bed.run(int(3 * slip / bed.dt))
    a = bed.arrays()
    assert a["v"][0, 0] == pytest.approx(v0 / (1.0 + factor), rel=0.02)
    assert -a["omega"][0] * 0.5 * D == pytest.approx(a["v"][0, 0], rel=0.02)  # rolling without slip
    bed.close()


def test_an_unknown_inertia_is_refused_with_what_is_allowed():
    with pytest.raises(ValueError, match="'sphere'.*'disc'"):
        lb.LammpsBed(0.2, D, GRAIN, friction=0.84, restitution=0.5, inertia="cube")


def test_disk_touch_height_is_the_tangent_height():
    # a disk of radius R lowered over one of radius r at the origin, offset dx: tangent at
    # a centre distance r + R, so its centre sits sqrt((r + R)^2 - dx^2) up
    r, big = 1.2e-3, 8e-3
    assert lb.disk_touch_height([[0.0, 0.0]], r, 0.0, big) == pytest.approx(r + big)
    assert lb.disk_touch_height([[0.0, 0.0], [1.0, 5.0]], [r, r], 3e-3, big) == pytest.approx(math.sqrt((r + big) ** 2 - 9e-6))
    assert lb.disk_touch_height([[1.0, 5.0]], r, 0.0, big) == big  # nothing in reach: the floor
