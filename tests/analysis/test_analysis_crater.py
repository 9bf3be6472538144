"""Transient crater depth from a synthetic track."""

import numpy as np
import pytest

from dfem.analysis import Track, transient_crater_depth
from dfem.analysis.crater import surface_crater_depth
from dfem.analysis.geometry import SurfaceProfile


def parabolic_dive(radius, depth, slope=0.0):
    """Disk bottom on y_b(t) = slope x(t) - depth + k (t - 0.5)^2, x = t: deepest at t = 0.5."""
    t = np.linspace(0.0, 1.0, 1001)
    x = 0.1 * t
    k = 4 * (depth + 0.01)
    yb = slope * x - depth + k * (t - 0.5) ** 2
    pos = np.column_stack([x, yb + radius])
    return Track(t, pos, np.gradient(pos, t, axis=0), np.zeros_like(t), yb < slope * x,
                 np.zeros_like(pos), radius)


@pytest.mark.parametrize("slope", [0.0, 0.2])
def test_depth_is_measured_below_the_local_pre_impact_surface(synth, slope):
    track = parabolic_dive(synth.RADIUS, 0.006, slope)
    surface = (np.array([-1.0, 1.0]), slope * np.array([-1.0, 1.0]))  # y = slope x
    tcd = transient_crater_depth(track, surface)
    # Below y = slope x the bottom reaches -depth exactly at t = 0.5.
    assert tcd.depth == pytest.approx(0.006, rel=1e-9)
    assert tcd.time == pytest.approx(0.5)
    assert tcd.x == pytest.approx(0.05)


def test_a_projectile_that_never_enters_has_zero_depth(synth):
    track = parabolic_dive(synth.RADIUS, -0.002)  # lowest bottom 2 mm above the surface
    assert transient_crater_depth(track, lambda x: 0.0 * x).depth == 0.0


def test_a_disk_falling_beside_the_bin_is_not_in_a_crater(synth):
    """A 6 mm dive at x = 0.05, then a flight over the wall at x = 0.08 and a fall to 30 mm
    below the surface beside the bin: the crater is the dive, not the fall."""
    dive = parabolic_dive(synth.RADIUS, 0.006)
    t = np.concatenate([dive.time, 1.0 + np.linspace(0.001, 0.5, 500)])
    x = np.concatenate([dive.position[:, 0], 0.1 + 0.1 * (t[dive.time.size:] - 1.0)])
    bottom = np.concatenate([dive.position[:, 1] - synth.RADIUS, np.linspace(0.002, -0.030, 500)])
    pos = np.column_stack([x, bottom + synth.RADIUS])
    track = Track(t, pos, np.gradient(pos, t, axis=0), np.zeros_like(t),
                  np.concatenate([dive.in_contact, np.zeros(500, bool)]), np.zeros_like(pos), synth.RADIUS)
    flat = lambda x: 0.0 * x  # noqa: E731
    assert transient_crater_depth(track, flat).depth == pytest.approx(0.030)  # counted everywhere
    over_bed = transient_crater_depth(track, flat, x_range=(0.0, 0.08))
    assert over_bed.depth == pytest.approx(0.006, rel=1e-9) and over_bed.time == pytest.approx(0.5)
    # Up to a decision before the flight, the same dive.
    assert transient_crater_depth(track.until(0.9), flat).depth == pytest.approx(0.006, rel=1e-9)
    # The classifier's crater depth (the impact summary's) follows the same rule.
    from dfem.analysis.classify import classify_impact

    assert classify_impact(track, flat).max_depth == pytest.approx(0.030)
    assert classify_impact(track, flat, bed_x=(0.0, 0.08)).max_depth == pytest.approx(0.006, rel=1e-9)
    never = transient_crater_depth(track, flat, x_range=(1.0, 2.0))
    assert never.depth == 0.0 and never.index == -1 and np.isnan(never.time)


def test_surface_crater_depth_from_frames(synth):
    a = synth.LEG
    v, bounds = synth.jittered_bed(20, 6, seed=1)
    from dfem.analysis import free_surface_profile

    pre = free_surface_profile(v, bounds[0], bounds[1])
    dug = v.copy()
    c = v.mean(axis=1)
    hole = np.abs(c[:, 0] - 0.03) < 0.004
    dug = dug[~(hole & (c[:, 1] > c[:, 1].max() - 2.5 * a))]  # remove the top grains over a width of 8 mm
    # Removing grains changes their count: compare surfaces, not grains.
    res = surface_crater_depth(v, [(0.01, v), (0.02, dug)], bounds, x_range=(0.02, 0.04))
    assert res.time == 0.02
    assert 1.5 * a < res.depth < 3.5 * a
    assert abs(res.x - 0.03) < 0.005
    none = surface_crater_depth(v, [(0.0, v)], bounds)
    assert none.depth == 0.0 and np.isnan(none.time)
    assert isinstance(pre, SurfaceProfile)
