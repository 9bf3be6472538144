"""Von Mises stress, force network segments, disk kinetic energy."""

import numpy as np
import pytest

from dfem.analysis import disk_kinetic_energy, force_network, normalised_von_mises, von_mises_stress


def test_von_mises_stress_closed_forms():
    s = 2.0e6
    rows = np.array([
        [s, 0.0, 0.0, 0.0],  # uniaxial: sigma_vM = s
        [0.0, 0.0, s, 0.0],  # pure shear tau = s: sigma_vM = sqrt(3) s
        [-s, -s, 0.0, -s],  # hydrostatic: 0
        [s, -s, 0.0, 0.0],  # plane strain with nu = 0 style in-plane shear: sqrt(1/2 (4 + 1 + 1)) s = sqrt(3) s
    ])
    np.testing.assert_allclose(von_mises_stress(rows), [s, np.sqrt(3) * s, 0.0, np.sqrt(3) * s], atol=1e-9)
    # Normalised by the grain modulus (paper Appendix II: E = 7 GPa).
    np.testing.assert_allclose(normalised_von_mises(rows[:1], 7e9), s / 7e9)
    with pytest.raises(ValueError):
        von_mises_stress(np.zeros((3, 3)))


def test_von_mises_is_frame_invariant():
    # Rotating the in-plane stress tensor leaves sigma_vM unchanged.
    sxx, syy, sxy, szz = 3e5, -1e5, 2e5, 4e4
    t = np.radians(33.0)
    c, s = np.cos(t), np.sin(t)
    R = np.array([[c, -s], [s, c]])
    S = R @ np.array([[sxx, sxy], [sxy, syy]]) @ R.T
    a = von_mises_stress(np.array([[sxx, syy, sxy, szz]]))
    b = von_mises_stress(np.array([[S[0, 0], S[1, 1], S[0, 1], szz]]))
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_force_network_segments_end_at_contact_points():
    centroids = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    contacts = {
        "point": np.array([[0.5, 0.0], [0.0, 0.5], [0.5, 0.5]]),
        "normal": np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]),
        "normal_force": np.array([2.0, 3.0, 5.0]),
        "tangential_force": np.zeros(3),
        "element_a": np.array([0, 0, 1]),
        "element_b": np.array([1, 2, 7]),  # element 7 is not a grain (the projectile)
    }
    net = force_network(contacts, centroids)
    assert net.segments.shape == (5, 2, 2)  # 3 from element_a, 2 grain ends of element_b
    np.testing.assert_allclose(sorted(net.force), [2.0, 2.0, 3.0, 3.0, 5.0])
    np.testing.assert_allclose(net.segments[:, 1], [[0.5, 0], [0, 0.5], [0.5, 0.5], [0.5, 0], [0, 0.5]])


def test_disk_kinetic_energy():
    # 1/2 m v^2 + 1/2 I w^2 with I = m r^2 / 2; rolling without slip (v = w r): 3/4 m v^2.
    m, r, v = 2.0, 0.01, 3.0
    e = disk_kinetic_energy(np.array([[v, 0.0]]), np.array([v / r]), m, r)
    assert e[0] == pytest.approx(0.75 * m * v * v)
