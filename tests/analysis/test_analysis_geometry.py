"""Grain geometry helpers and the free-surface profile."""

import numpy as np
import pytest

from dfem.analysis import free_surface_profile, grain_areas, grain_centroids, grain_size, grain_vertices
from dfem.analysis.geometry import edge_lengths, grain_incentres, sample_edges, shrink_grains


def test_vertices_from_positions_and_triangles():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    tri = np.array([[0, 1, 2], [1, 3, 2]])
    v = grain_vertices(pos, tri)
    assert v.shape == (2, 3, 2)
    np.testing.assert_allclose(grain_areas(v), 0.5)
    np.testing.assert_allclose(grain_centroids(v), [[1 / 3, 1 / 3], [2 / 3, 2 / 3]])


def test_size_shrink_and_incentre(synth):
    a = synth.LEG
    t = synth.right_triangle()[None]
    assert grain_size(t) == pytest.approx(a)  # median edge of (a, a, a sqrt 2)
    # Shrinking by s scales the area by s^2 and keeps the centroid.
    s = shrink_grains(t, 0.9)
    assert grain_areas(s)[0] == pytest.approx(0.81 * a * a / 2)
    np.testing.assert_allclose(grain_centroids(s), grain_centroids(t))
    # Incentre of the right isosceles triangle: inradius r = a (2 - sqrt 2) / 2 from both legs.
    r = a * (2 - np.sqrt(2)) / 2
    np.testing.assert_allclose(grain_incentres(t)[0], [r, r])
    si = shrink_grains(t, 0.9, about="incentre")
    # About the incentre every edge moves in by (1 - s) r: the legs now lie at x = y = 0.1 r.
    assert si[0, :, 0].min() == pytest.approx(0.1 * r) and si[0, :, 1].min() == pytest.approx(0.1 * r)
    with pytest.raises(ValueError):
        shrink_grains(t, 1.2)


def test_edge_sampling_spacing(synth):
    a = synth.LEG
    t = synth.right_triangle()[None]
    s = sample_edges(t, a / 4)
    # Legs: exactly 4 segments each; hypotenuse a sqrt 2: ceil(5.66) = 6 segments.
    assert len(s.points) == 4 + 6 + 4
    gaps = np.linalg.norm(np.diff(np.vstack([s.points, s.points[:1]]), axis=0), axis=1)
    assert gaps.max() <= a / 4 * (1 + 1e-12)
    np.testing.assert_allclose(edge_lengths(t)[0], [a, a * np.sqrt(2), a])


def test_free_surface_of_one_triangle_is_its_hypotenuse(synth):
    # The right triangle (0,0), (a,0), (0,a): its upper envelope is y = a - x.
    a = synth.LEG
    prof = free_surface_profile(synth.right_triangle()[None], 0.0, a, dx=a / 20)
    np.testing.assert_allclose(prof.y, a - prof.x, atol=a / 20)
    assert (prof.y >= a - prof.x - 1e-15).all()  # never below (samples at dx/4, bins take their max)


def test_free_surface_interpolates_empty_bins(synth):
    a = synth.LEG
    t = synth.right_triangle()
    v = np.stack([t, t + [10 * a, 0.0]])  # a wide gap between two grains
    prof = free_surface_profile(v, 0.0, 11 * a, dx=a / 2)
    gap = (prof.x > 1.5 * a) & (prof.x < 9.5 * a)
    assert np.isfinite(prof.y).all()
    # Empty bins take the straight line between the nearest filled bins: the
    # bin [a, 1.5 a] holds the left grain's vertex (a, 0), so height 0 at
    # x = 1.25 a; the bin [10 a, 10.5 a] holds the right grain's vertex
    # (10 a, a), height a at x = 10.25 a. In between: y = (x - 1.25 a) / 9.
    np.testing.assert_allclose(prof.y[gap], (prof.x[gap] - 1.25 * a) / 9, rtol=1e-9)
    assert prof(0.25 * a) == pytest.approx(prof.y[0])
