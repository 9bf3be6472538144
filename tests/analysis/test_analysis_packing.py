"""Packing statistics, per-grain change and impact-site packing."""

import numpy as np
import pytest

from dfem.analysis import impact_site_packing, packing_change, packing_statistics, set_voronoi
from dfem.analysis import grain_centroids, free_surface_profile


def test_statistics_of_known_values():
    phi = np.array([0.7, 0.8, 0.9, np.nan, 0.2])
    mask = np.array([True, True, True, True, False])
    s = packing_statistics(phi, mask, bins=10, value_range=(0.0, 1.0))
    # Mean of 0.7, 0.8, 0.9 is 0.8; population std sqrt(2/3) 0.1.
    assert s.mean == pytest.approx(0.8) and s.std == pytest.approx(0.1 * np.sqrt(2 / 3)) and s.n == 3
    assert s.counts.sum() == 3 and s.bin_edges.size == 11


def test_statistics_of_a_tessellation_exclude_flagged_grains(small_bed):
    v, bounds = small_bed
    res = set_voronoi(v, bounds)
    s = packing_statistics(res)
    assert s.n == res.valid.sum() < len(v)
    assert s.mean == pytest.approx(res.phi[res.valid].mean())
    # The bulk of this bed: 2 grains of area a^2/2 (minus the gap) per cell of (1.18 a)^2,
    # about 0.70; every interior cell lies between 0.5 and 1.
    assert 0.6 < s.mean < 0.8 and (res.phi[res.valid] > 0.5).all() and (res.phi[res.valid] < 1).all()


def test_change_is_post_minus_pre_and_compaction_is_positive(small_bed):
    v, bounds = small_bed
    x0, x1, y0 = bounds
    pre = set_voronoi(v, bounds)
    # Squeeze the bed vertically about the floor by 3 % with the grains rigid: each
    # grain moves with its centroid, cells shrink by ~3 %, phi rises by ~3 %.
    c = grain_centroids(v)
    moved = v + (c * [0.0, -0.03])[:, None, :]
    post = set_voronoi(moved, bounds)
    ch = packing_change(pre, post)
    assert ch.mean > 0
    inner = ch.valid & (c[:, 1] > 0.01) & (c[:, 1] < 0.025) & (c[:, 0] > x0 + 0.005) & (c[:, 0] < x1 - 0.005)
    ratio = (pre.phi[inner] + ch.delta[inner]) / pre.phi[inner]
    assert np.median(ratio) == pytest.approx(1 / 0.97, rel=5e-3)
    assert np.isnan(ch.delta[~ch.valid]).all()
    with pytest.raises(ValueError):
        packing_change(pre.phi, post.phi[:-1])


def test_impact_site_is_the_grains_within_one_radius(small_bed, synth):
    v, bounds = small_bed
    res = set_voronoi(v, bounds)
    r = synth.RADIUS
    site = impact_site_packing(v, res, 0.04, r, bin_bounds=bounds)
    y = free_surface_profile(v, bounds[0], bounds[1])(0.04)
    assert site.y == pytest.approx(y)
    c = grain_centroids(v)
    dist = np.hypot(c[:, 0] - 0.04, c[:, 1] - y)
    expected = np.nonzero((dist <= r) & res.valid)[0]
    np.testing.assert_array_equal(site.grains, expected)
    assert site.mean_phi == pytest.approx(res.phi[expected].mean())
    # Roughly half a disc of radius r below the surface, at ~2 grains per (1.18 a)^2.
    half_disc = 0.5 * np.pi * r**2 / (1.18 * synth.LEG) ** 2 * 2
    assert 0.3 * half_disc < site.n + res.at_surface[dist <= r].sum() < 1.5 * half_disc
