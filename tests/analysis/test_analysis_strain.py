"""Displacement gradient, Almansi strain and von Mises distortion against closed forms."""

import numpy as np
import pytest

from dfem.analysis import (
    almansi_strain,
    displacement_gradient,
    grain_displacements,
    grain_strain,
    set_voronoi,
    von_mises_distortion,
)


def cloud(n=300, seed=0, size=0.03):
    return np.random.default_rng(seed).uniform(0, size, (n, 2))


def inverse_gradient(F):
    """Eulerian displacement gradient of x = F X + c: u = x - F^-1 (x - c), so du/dx = I - F^-1."""
    return np.eye(2) - np.linalg.inv(F)


def test_affine_field_is_recovered_exactly():
    X = cloud()
    F = np.array([[1.02, 0.07], [-0.03, 0.95]])
    x = X @ F.T + np.array([0.004, -0.002])
    grad = displacement_gradient(X, x, cutoff=0.005)
    inner = ~grad.ill_conditioned
    assert inner.sum() > 0.9 * len(X)
    np.testing.assert_allclose(grad.gradient[inner], np.broadcast_to(inverse_gradient(F), (inner.sum(), 2, 2)),
                               atol=1e-12)
    np.testing.assert_allclose(grad.nonaffine[inner], 0.0, atol=1e-24)
    # e = 1/2 (I - F^-T F^-1): the Almansi strain of the homogeneous deformation.
    Finv = np.linalg.inv(F)
    expected = 0.5 * (np.eye(2) - Finv.T @ Finv)
    np.testing.assert_allclose(almansi_strain(grad.gradient[inner]), np.broadcast_to(expected, (inner.sum(), 2, 2)),
                               atol=1e-12)


@pytest.mark.parametrize("degrees", [10.0, 90.0, 170.0, -135.0])
def test_rigid_rotation_gives_zero_strain(degrees):
    X = cloud(seed=1)
    t = np.radians(degrees)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    x = (X - 0.015) @ R.T + np.array([0.3, 0.1])  # large rotation about the cloud centre plus a translation
    grad = displacement_gradient(X, x, cutoff=0.005)
    ok = ~grad.ill_conditioned
    e = almansi_strain(grad.gradient[ok])
    np.testing.assert_allclose(e, 0.0, atol=1e-12)
    np.testing.assert_allclose(von_mises_distortion(e), 0.0, atol=1e-6)
    # The displacement gradient itself is large (I - R^T), only the strain vanishes.
    assert np.abs(grad.gradient[ok]).max() > 0.1


@pytest.mark.parametrize("gamma", [1e-3, 0.2, 1.0])
def test_simple_shear_has_the_analytic_almansi_strain(gamma):
    # x = X + gamma Y, y = Y: u = (gamma y, 0) in current coordinates, so
    # du_x/dy = gamma and Eq. 1 gives e_xx = 0, e_xy = gamma/2, e_yy = -gamma^2/2.
    X = cloud(seed=2)
    x = X + np.column_stack([gamma * X[:, 1], np.zeros(len(X))])
    grad = displacement_gradient(X, x, cutoff=0.005)
    ok = ~grad.ill_conditioned
    e = almansi_strain(grad.gradient[ok])
    np.testing.assert_allclose(e[:, 0, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(e[:, 0, 1], gamma / 2, rtol=1e-9)
    np.testing.assert_allclose(e[:, 1, 0], gamma / 2, rtol=1e-9)
    np.testing.assert_allclose(e[:, 1, 1], -(gamma**2) / 2, rtol=1e-9)
    # Plane-strain von Mises: trace t = -gamma^2/2, deviator diag(t/-3 ...):
    # e':e' = gamma^2/2 + gamma^4/6, so e_vM = sqrt(gamma^2/3 + gamma^4/9).
    np.testing.assert_allclose(von_mises_distortion(e), np.sqrt(gamma**2 / 3 + gamma**4 / 9), rtol=1e-9)


def test_von_mises_distortion_closed_forms():
    # Uniaxial plane strain e_xx = eps: t = eps/3, e':e' = (2eps/3)^2 + 2 (eps/3)^2 = 2/3 eps^2,
    # so e_vM = sqrt(2/3 * 2/3) eps = 2/3 eps.
    eps = 1e-3
    assert von_mises_distortion(np.array([[eps, 0.0], [0.0, 0.0]])) == pytest.approx(2 * eps / 3)
    # Pure shear e_xy = g/2: e':e' = 2 (g/2)^2, e_vM = g / sqrt(3).
    g = 2e-3
    assert von_mises_distortion(np.array([[0.0, g / 2], [g / 2, 0.0]])) == pytest.approx(g / np.sqrt(3))
    # Equibiaxial in-plane expansion is not pure volume change in plane strain (e_zz = 0):
    # t = 2 eps/3, e':e' = 2 (eps/3)^2 + (2 eps/3)^2 = 2/3 eps^2, e_vM = 2/3 eps.
    assert von_mises_distortion(np.array([[eps, 0.0], [0.0, eps]])) == pytest.approx(2 * eps / 3)


def test_ill_conditioned_fits_are_flagged():
    # A grain far from all others has no neighbours; three collinear grains have a singular M.
    X = np.vstack([cloud(50, seed=3, size=0.01), [[0.5, 0.5]], [[0.2, 0.0], [0.201, 0.0], [0.202, 0.0]]])
    grad = displacement_gradient(X, X + 1e-4, cutoff=0.003)
    assert grad.ill_conditioned[50] and grad.n_neighbours[50] == 0
    assert grad.ill_conditioned[51:].all()
    assert np.isnan(grad.gradient[50:]).all()
    assert (grad.condition[51:] > 1e3).all()
    assert (~grad.ill_conditioned[:50]).sum() > 40


def test_explicit_neighbours_from_set_voronoi(small_bed):
    # Set Voronoi neighbours feed the same fit: an imposed affine motion of the
    # grains is recovered from them too.
    v, bounds = small_bed
    res = set_voronoi(v, bounds)
    F = np.array([[1.0, 0.01], [0.0, 0.99]])
    moved = v @ F.T
    field = grain_strain(v, moved, neighbours=res.neighbours)
    ok = ~field.gradient.ill_conditioned
    assert ok.mean() > 0.95
    Finv = np.linalg.inv(F)
    np.testing.assert_allclose(field.strain[ok], np.broadcast_to(0.5 * (np.eye(2) - Finv.T @ Finv), (ok.sum(), 2, 2)),
                               atol=1e-12)
    np.testing.assert_allclose(grain_displacements(v, moved), moved.mean(1) - v.mean(1))


def test_default_cutoff_grain_strain(small_bed):
    v, _ = small_bed
    field = grain_strain(v, v + [1e-3, -2e-3])  # translation: no strain
    ok = ~field.gradient.ill_conditioned
    assert ok.all()
    assert field.cutoff == pytest.approx(1.75 * 3e-3)
    np.testing.assert_allclose(field.distortion[ok], 0.0, atol=1e-9)
