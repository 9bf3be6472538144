"""Element stress, contact force network and projectile energy (paper Appendix II, Appendix I).

Stress rows are ``(sxx, syy, sxy, szz)`` in Pa, Cauchy, global frame, one row
per grain element (row i is grain i). Contacts are a dict of arrays:
``point (m, 2)`` m, ``normal (m, 2)``, ``normal_force (m,)`` N,
``tangential_force (m,)`` N, ``element_a (m,)``, ``element_b (m,)`` int.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


def von_mises_stress(stress):
    """Von Mises equivalent stress of each element, (n,) float64, Pa.

    sigma_vM = sqrt(1/2 [(sxx - syy)^2 + (syy - szz)^2 + (szz - sxx)^2] + 3 sxy^2),
    with szz the out-of-plane (plane-strain) stress.
    stress : (n, 4) float64, Pa, columns (sxx, syy, sxy, szz).
    """
    s = np.asarray(stress, dtype=float)
    if s.ndim != 2 or s.shape[1] != 4:
        raise ValueError(f"stress must have shape (n, 4) = (sxx, syy, sxy, szz), got {s.shape}")
    sxx, syy, sxy, szz = s.T
    return np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3.0 * sxy**2)


def normalised_von_mises(stress, modulus):
    """Von Mises stress divided by the grain Young's modulus (paper Appendix II), (n,) dimensionless.

    stress : (n, 4) float64, Pa. modulus : float, Pa (paper: 7.0e9).
    """
    return von_mises_stress(stress) / float(modulus)


class ForceNetwork(NamedTuple):
    """Segments of the contact force network.

    segments : (k, 2, 2) float64, metres, from a grain centroid to the contact
    point; force : (k,) float64, N, the contact's normal force.
    """

    segments: np.ndarray
    force: np.ndarray


def force_network(contacts, centroids):
    """Contact force network: for each contact, a segment from each grain's centroid to the contact point.

    An element index outside [0, n_grains) (the projectile, a wall) contributes
    no segment, so the network shows where the grains carry load.
    contacts : dict of arrays (module doc). centroids : (n_grains, 2) float64, metres.
    Returns ForceNetwork.
    """
    c = np.asarray(centroids, dtype=float)
    point = np.asarray(contacts["point"], dtype=float).reshape(-1, 2)
    fn = np.abs(np.asarray(contacts["normal_force"], dtype=float).ravel())
    segs, forces = [], []
    for key in ("element_a", "element_b"):
        e = np.asarray(contacts[key]).astype(np.int64).ravel()
        ok = (e >= 0) & (e < c.shape[0])
        segs.append(np.stack([c[e[ok]], point[ok]], axis=1))
        forces.append(fn[ok])
    return ForceNetwork(np.concatenate(segs), np.concatenate(forces))


def disk_kinetic_energy(velocity, spin, mass, radius=None, inertia=None):
    """Kinetic energy of a disk, (n,) J (per metre of thickness if mass is).

    E = 1/2 m |v|^2 + 1/2 I omega^2, with I the given polar moment (kg m^2, e.g. from the
    mesh: :func:`dfem.projectile.lumped_mass_properties`, what the engine turns it with) or that of a
    uniform circle, m r^2 / 2.
    velocity : (n, 2) m/s. spin : (n,) rad/s. mass : kg (the mesh's, not pi r^2 rho). radius : m.
    """
    v = np.asarray(velocity, dtype=float)
    w = np.asarray(spin, dtype=float)
    if inertia is None:
        if radius is None:
            raise ValueError("give the disk's inertia (kg m^2) or its radius (m)")
        inertia = 0.5 * mass * radius**2
    return 0.5 * mass * (v**2).sum(axis=-1) + 0.5 * inertia * w**2
