"""The yield point of a plate push on synthetic force curves with a known knee, and the
yield strain of grains under a plate."""

import numpy as np
import pytest

from dfem.analysis import defaults
from dfem.analysis.strain import almansi_strain, von_mises_distortion
from dfem.analysis.yielding import grains_under_plate, yield_point, yield_strain

STEP = 1e-6  # m between samples
X = defaults.YIELD_DEPARTURE


def ramp(d, d0, k, d_knee, after):
    """0 before d0, k (d - d0) up to d_knee, then `after(d)` (a function of d)."""
    f = np.where(d < d0, 0.0, k * (d - d0))
    return np.where(d > d_knee, after(d), f)


@pytest.mark.parametrize("d_knee", [0.6e-3, 1.4e-3])
def test_a_rise_ending_in_a_plateau_yields_where_it_falls_ten_percent_below_its_tangent(d_knee):
    # F = k (d - d0) up to d_knee, then F_k = k (d_knee - d0). The tangent k (d - d0) is 10 %
    # above the plateau where (1 - X) k (d - d0) = F_k:  d_y = d0 + (d_knee - d0) / (1 - X).
    d = np.arange(0.0, 3e-3, STEP)
    d0, k = 0.2e-3, 2e5
    fk = k * (d_knee - d0)
    f = ramp(d, d0, k, d_knee, lambda x: np.full_like(x, fk))
    f = f + np.random.default_rng(1).normal(0.0, 0.002 * fk, d.size)
    y = yield_point(d, f)
    assert y.found, y.reason
    expected = d0 + (d_knee - d0) / (1 - X)
    assert y.displacement == pytest.approx(expected, abs=10 * STEP)
    assert y.elastic_slope == pytest.approx(k, rel=0.01)
    assert y.rise_start == pytest.approx(d0, abs=5 * STEP)
    # not the knee itself, nor the end of the curve: the rule has a definite answer between
    assert d_knee < y.displacement < d[-1]


def test_a_rise_ending_in_a_load_drop_yields_at_the_drop():
    d = np.arange(0.0, 2e-3, STEP)
    d0, k, d_knee = 0.1e-3, 5e5, 0.9e-3
    fk = k * (d_knee - d0)
    f = ramp(d, d0, k, d_knee, lambda x: np.full_like(x, 0.3 * fk))
    y = yield_point(d, f)
    assert y.found
    # the smoothed drop crosses 90 % of the tangent within half the smoothing window of the knee
    assert abs(y.displacement - d_knee) <= 0.5 * defaults.YIELD_SMOOTHING + 2 * STEP
    assert y.peak_displacement == pytest.approx(d_knee, abs=0.5 * defaults.YIELD_SMOOTHING + 2 * STEP)


def test_a_curve_that_only_rises_has_no_yield_point():
    d = np.arange(0.0, 2e-3, STEP)
    straight = yield_point(d, 3e5 * d)
    assert not straight.found and "never falls" in straight.reason
    stiffening = yield_point(d, 1e8 * d**2)
    assert not stiffening.found and np.isnan(stiffening.displacement)


def test_a_collision_spike_and_a_bump_below_the_column_weight_are_passed_over():
    # A one-sample spike (the plate meets a grain) and a slow bump below min_peak precede
    # the real rise; the rule must find the real knee, as if they were not there.
    d = np.arange(0.0, 3e-3, STEP)
    d0, k, d_knee = 1.5e-3, 4e5, 2.0e-3
    fk = k * (d_knee - d0)
    clean = ramp(d, d0, k, d_knee, lambda x: np.full_like(x, fk))
    noisy = clean.copy()
    noisy[200] += 50 * fk  # a spike, a single sample
    noisy += 0.05 * fk * np.exp(-(((d - 0.8e-3) / 0.1e-3) ** 2))  # a bump at 5 % of the peak
    ref, y = yield_point(d, clean), yield_point(d, noisy, min_peak=0.5 * fk)
    assert ref.found and y.found
    assert y.displacement == pytest.approx(ref.displacement, abs=3 * STEP)
    # without min_peak the spike sets the scale (half its smoothed height is above the plateau):
    # the rule then reports no yield rather than the spike, which has no resolved rise
    blind = yield_point(d, noisy)
    assert not blind.found and "resolved elastic rise" in blind.reason


@pytest.mark.parametrize("kwargs, message", [
    (dict(displacement=[0.0, 1.0], force=[0.0, 1.0]), "at least 3 samples"),
    (dict(displacement=[0.0, 2.0, 1.0], force=[0.0, 1.0, 2.0]), "strictly increasing"),
    (dict(displacement=[0.0, 1.0, 2.0], force=[0.0, np.nan, 2.0]), "finite"),
    (dict(displacement=[0.0, 1.0, 2.0], force=[0.0, 1.0]), "one length"),
    (dict(displacement=[0.0, 1.0, 2.0], force=[0.0, 1.0, 2.0], departure=1.5), "departure = 1.5: must be in"),
    (dict(displacement=[0.0, 1.0, 2.0], force=[0.0, 1.0, 2.0], min_peak=-1.0), "min_peak = -1.0"),
])
def test_bad_curves_are_refused_with_the_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        yield_point(**kwargs)


def _lattice(nx=20, ny=10, a=3e-3):
    """Right-triangle grains, two per square cell of side a, floor at y = 0: (n, 3, 2) m."""
    tris = []
    for i in range(nx):
        for j in range(ny):
            x, y = i * a, j * a
            tris.append([[x, y], [x + a, y], [x, y + a]])
            tris.append([[x + a, y], [x + a, y + a], [x, y + a]])
    return np.array(tris)


def test_grains_under_the_plate_are_those_within_its_width_and_half_width_below_the_surface():
    v = _lattice()
    c = v.mean(axis=1)
    mask = grains_under_plate(v, 0.03, 0.024)
    top = 30e-3
    expected = (np.abs(c[:, 0] - 0.03) <= 0.012) & (c[:, 1] >= top - 0.012)
    np.testing.assert_array_equal(mask, expected)


def test_the_yield_strain_of_a_uniform_compression_is_its_von_mises_distortion():
    # A uniaxial compression y -> (1 - s) y is affine: every grain has the distortion of
    # its Almansi strain, derived from G = du/dx in current coordinates.
    v = _lattice()
    s = 1e-3
    w = v.copy()
    w[..., 1] *= 1 - s
    G = np.array([[0.0, 0.0], [0.0, -s / (1 - s)]])  # u_y = -s Y = -s y / (1 - s)
    expected = float(von_mises_distortion(almansi_strain(G)))
    ys = yield_strain(v, w, 0.03, 0.024)
    assert ys.median == pytest.approx(expected, rel=1e-9)
    assert ys.n_grains == int(grains_under_plate(v, 0.03, 0.024).sum())
