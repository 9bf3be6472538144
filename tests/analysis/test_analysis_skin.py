"""Skin zone: an imposed strained layer of known depth is measured back."""

import numpy as np
import pytest

from dfem.analysis import free_surface_profile, grain_centroids, moving_average, skin_zone


def layered_distortion(v, bounds, depth_of_x, strained=1e-3, quiet=1e-5):
    """Distortion ``strained`` for grains whose centroid is less than depth_of_x(x) below the surface."""
    c = grain_centroids(v)
    surface = free_surface_profile(v, bounds[0], bounds[1])
    below = surface(c[:, 0]) - c[:, 1]
    return np.where(below < depth_of_x(c[:, 0]), strained, quiet)


def bump(x, centre=0.04, height=0.012, width=0.012):
    """Skin depth imposed: a Gaussian bump, metres."""
    return height * np.exp(-(((x - centre) / width) ** 2))


def test_imposed_layer_depth_is_recovered(small_bed, synth):
    v, bounds = small_bed
    eps = layered_distortion(v, bounds, bump)
    skin = skin_zone(v, eps, bounds)
    a = synth.LEG
    deep = bump(skin.x) > 2 * a
    assert deep.sum() >= 10
    # Resolution: the layer's boundary is drawn through grain centroids, so it is
    # known to about one grain size.
    np.testing.assert_allclose(skin.depth[deep], bump(skin.x[deep]), atol=a)
    far = bump(skin.x) < 1e-6
    assert (skin.depth[far] == 0).all()
    np.testing.assert_allclose(skin.surface - skin.lower, skin.depth)
    # Mean skin depth: over the columns where the skin exists.
    assert skin.mean_depth == pytest.approx(skin.depth[skin.depth > 0].mean())
    assert skin.mean_depth_all == pytest.approx(skin.depth.mean())
    assert skin.width == pytest.approx((skin.depth > 0).sum() * skin.pitch)
    assert skin.max_depth == pytest.approx(0.012, abs=a)


def test_a_strained_pocket_not_connected_to_the_surface_is_not_skin(small_bed):
    v, bounds = small_bed
    c = grain_centroids(v)
    eps = layered_distortion(v, bounds, bump)
    pocket = np.hypot(c[:, 0] - 0.07, c[:, 1] - 0.008) < 0.004  # deep, far from the bump
    eps[pocket] = 1e-2
    skin = skin_zone(v, eps, bounds)
    ref = skin_zone(v, layered_distortion(v, bounds, bump), bounds)
    np.testing.assert_array_equal(skin.mask, ref.mask)
    np.testing.assert_allclose(skin.depth, ref.depth)
    # ... but it is above the threshold in the raster.
    gx, gy = np.meshgrid(skin.x, skin.grid_y)
    assert (skin.distortion_grid[np.hypot(gx - 0.07, gy - 0.008) < 0.002] > skin.threshold).all()


def test_threshold_is_respected(small_bed):
    v, bounds = small_bed
    eps = layered_distortion(v, bounds, bump, strained=2.9e-4)  # just below the paper's 3e-4
    skin = skin_zone(v, eps, bounds)
    assert not skin.mask.any() and (skin.depth == 0).all() and np.isnan(skin.mean_depth)
    skin = skin_zone(v, eps, bounds, threshold=2.8e-4)
    assert skin.mask.any()


def test_ill_conditioned_grains_are_skipped(small_bed):
    v, bounds = small_bed
    eps = layered_distortion(v, bounds, bump)
    holes = eps.copy()
    holes[::7] = np.nan  # some grains without a strain fit
    skin = skin_zone(v, holes, bounds)
    assert np.isfinite(skin.distortion_grid[~np.isnan(skin.distortion_grid)]).all()
    assert skin.mask.sum() == pytest.approx(skin_zone(v, eps, bounds).mask.sum(), rel=0.15)


def test_moving_average():
    # A centred moving average of a linear ramp is the ramp itself away from the ends,
    # and of a unit spike of width 1 over 5 samples is 1/5.
    ramp = np.arange(20.0)
    np.testing.assert_allclose(moving_average(ramp, 5)[2:-2], ramp[2:-2])
    spike = np.zeros(11)
    spike[5] = 1.0
    np.testing.assert_allclose(moving_average(spike, 5)[3:8], 0.2)
    assert moving_average(spike, 5).sum() == pytest.approx(1.0)


def test_smoothing_window_in_metres(small_bed):
    v, bounds = small_bed
    eps = layered_distortion(v, bounds, bump)
    skin = skin_zone(v, eps, bounds, window=0.009)
    n = round(0.009 / skin.pitch)
    np.testing.assert_allclose(skin.depth_smoothed, moving_average(skin.depth, n))
    assert skin.window == 0.009
