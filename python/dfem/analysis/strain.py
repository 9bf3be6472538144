"""Grain-scale strain from centroid displacements (paper sec. 3.2.2).

Displacement gradient. Each grain k is a material point at its centroid, with
reference position X_k and current position x_k, displacement u_k = x_k - X_k.
Over its neighbours j the displacement is fitted as affine in the *current*
coordinates (the Eulerian description of the paper's Eq. 1),
``u_j - u_k = G (x_j - x_k)``, by least squares:

    M = sum_j dx_j dx_j^T,   Y = sum_j du_j dx_j^T,   G = Y M^-1,

with G_ij = du_i / dx_j. The residual per neighbour, D2_min = sum_j |du_j - G
dx_j|^2 / n_j (m^2), measures the non-affine part. A fit is flagged
ill-conditioned (G set to NaN) when it has fewer than ``min_neighbours``
neighbours or when the condition number of M exceeds ``max_condition`` (the
neighbours are nearly collinear).

Eulerian (Almansi) strain, the paper's Eq. 1:

    e_ij = 1/2 (G_ij + G_ji) - 1/2 G_mi G_mj,   i.e.  e = 1/2 (G + G^T - G^T G),

which equals 1/2 (I - F^-T F^-1) with F^-1 = I - G, so that any rigid motion,
of any rotation angle, gives e = 0 exactly.

Von Mises distortion, the paper's Eq. 2, in plane strain: the strain is a 3x3
tensor with e_zz = e_xz = e_yz = 0 (no out-of-plane displacement); its
deviator uses the trace (the paper writes "e_ij - 1/3 delta_ij e_ij", the
repeated index meaning the trace e_kk):

    e' = e - (e_xx + e_yy)/3 I_3,
    e_vM = sqrt(2/3 e':e')
         = sqrt(2/3 [(e_xx - t)^2 + (e_yy - t)^2 + t^2 + 2 e_xy^2]),  t = (e_xx + e_yy)/3.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from . import defaults
from .geometry import as_vertices, grain_centroids, grain_size


def grain_displacements(vertices_ref, vertices_cur):
    """Centroid displacement of every grain, (n_grains, 2) float64, metres.

    vertices_ref, vertices_cur : (n_grains, 3, 2) float64, metres, same grains.
    """
    return grain_centroids(vertices_cur) - grain_centroids(vertices_ref)


class DisplacementGradient(NamedTuple):
    """Least-squares displacement gradient per grain.

    gradient : (n, 2, 2) float64, G[k, i, j] = du_i/dx_j (dimensionless), NaN if ill-conditioned.
    n_neighbours : (n,) int. condition : (n,) float, condition number of M.
    ill_conditioned : (n,) bool. nonaffine : (n,) float64, D2_min, m^2.
    """

    gradient: np.ndarray
    n_neighbours: np.ndarray
    condition: np.ndarray
    ill_conditioned: np.ndarray
    nonaffine: np.ndarray


def neighbour_pairs_within(points, cutoff):
    """Unordered pairs (i, j), i < j, of points closer than ``cutoff``.

    points : (n, 2) float64, metres. cutoff : float, metres. Returns (m, 2) int64.
    """
    pairs = cKDTree(points).query_pairs(cutoff, output_type="ndarray")
    return pairs.astype(np.int64).reshape(-1, 2)


def displacement_gradient(reference, current, neighbours=None, cutoff=None,
                          min_neighbours=defaults.STRAIN_MIN_NEIGHBOURS,
                          max_condition=defaults.STRAIN_MAX_CONDITION):
    """Per-grain displacement gradient by least squares over neighbours (see module doc).

    reference, current : (n, 2) float64, metres, centroid positions X and x.
    neighbours : (m, 2) int pairs (e.g. Set Voronoi neighbours), used both ways.
    cutoff : float, metres, if ``neighbours`` is None: pairs closer than cutoff
        in the current configuration.
    Returns DisplacementGradient.
    """
    X = np.asarray(reference, dtype=float)
    x = np.asarray(current, dtype=float)
    n = x.shape[0]
    if neighbours is None:
        if cutoff is None:
            raise ValueError("give either neighbours or cutoff")
        neighbours = neighbour_pairs_within(x, cutoff)
    pairs = np.asarray(neighbours, dtype=np.int64).reshape(-1, 2)
    k = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    dx = x[j] - x[k]
    du = (x[j] - X[j]) - (x[k] - X[k])

    def acc(w):
        return np.bincount(k, weights=w, minlength=n)

    M = np.empty((n, 2, 2))
    Y = np.empty((n, 2, 2))
    for a in range(2):
        for b in range(2):
            M[:, a, b] = acc(dx[:, a] * dx[:, b])
            Y[:, a, b] = acc(du[:, a] * dx[:, b])
    count = np.bincount(k, minlength=n)
    # Eigenvalues of the symmetric 2x2 M for its condition number.
    half_tr = 0.5 * (M[:, 0, 0] + M[:, 1, 1])
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] ** 2
    disc = np.sqrt(np.maximum(half_tr**2 - det, 0.0))
    lam_max, lam_min = half_tr + disc, half_tr - disc
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(lam_min > 0, lam_max / lam_min, np.inf)
    ill = (count < min_neighbours) | ~(cond <= max_condition)
    G = np.full((n, 2, 2), np.nan)
    ok = ~ill
    G[ok] = Y[ok] @ np.linalg.inv(M[ok])
    # D2_min = sum |du - G dx|^2 / n_k, accumulated pairwise.
    r = du - np.einsum("pij,pj->pi", G[k], dx)
    res = np.bincount(k, weights=np.nan_to_num(np.einsum("pi,pi->p", r, r), nan=0.0), minlength=n)
    with np.errstate(divide="ignore", invalid="ignore"):
        nonaffine = np.where(ok, res / np.maximum(count, 1), np.nan)
    return DisplacementGradient(G, count, cond, ill, nonaffine)


def almansi_strain(gradient):
    """Eulerian (Almansi) strain e = 1/2 (G + G^T - G^T G), the paper's Eq. 1.

    gradient : (..., 2, 2) float64, G[..., i, j] = du_i/dx_j w.r.t. current coordinates.
    Returns (..., 2, 2) float64, dimensionless, symmetric.
    """
    G = np.asarray(gradient, dtype=float)
    Gt = np.swapaxes(G, -1, -2)
    return 0.5 * (G + Gt - Gt @ G)


def von_mises_distortion(strain):
    """Von Mises distortion sqrt(2/3 e':e') in plane strain (paper's Eq. 2, module doc).

    strain : (..., 2, 2) float64, in-plane strain (e_zz = 0).
    Returns (...,) float64, dimensionless.
    """
    e = np.asarray(strain, dtype=float)
    t = (e[..., 0, 0] + e[..., 1, 1]) / 3.0
    dd = (e[..., 0, 0] - t) ** 2 + (e[..., 1, 1] - t) ** 2 + t**2 + e[..., 0, 1] ** 2 + e[..., 1, 0] ** 2
    return np.sqrt(2.0 / 3.0 * dd)


class StrainField(NamedTuple):
    """Strain of every grain between a reference and a current frame.

    centroids : (n, 2) current centroids, metres; displacement : (n, 2) metres;
    gradient : DisplacementGradient; strain : (n, 2, 2) Almansi strain;
    distortion : (n,) von Mises distortion (NaN where ill-conditioned);
    cutoff : float, metres (NaN if explicit neighbours were given).
    """

    centroids: np.ndarray
    displacement: np.ndarray
    gradient: DisplacementGradient
    strain: np.ndarray
    distortion: np.ndarray
    cutoff: float


def grain_strain(vertices_ref, vertices_cur, neighbours=None, cutoff=None):
    """Almansi strain and von Mises distortion of every grain between two frames.

    vertices_ref, vertices_cur : (n_grains, 3, 2) float64, metres.
    neighbours : (m, 2) int pairs, or None to use a cutoff in the current frame
        (default ``STRAIN_CUTOFF_FACTOR`` x grain size).
    Returns StrainField.
    """
    v0, v1 = as_vertices(vertices_ref), as_vertices(vertices_cur)
    if neighbours is None and cutoff is None:
        cutoff = defaults.STRAIN_CUTOFF_FACTOR * grain_size(v0)
    X, x = grain_centroids(v0), grain_centroids(v1)
    grad = displacement_gradient(X, x, neighbours=neighbours, cutoff=cutoff)
    e = almansi_strain(grad.gradient)
    return StrainField(x, x - X, grad, e, von_mises_distortion(e), float("nan") if cutoff is None else float(cutoff))
