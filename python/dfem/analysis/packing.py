"""Packing statistics from Set Voronoi local packing fractions (paper sec. 3.2.1).

Bed-wide histogram with mean and standard deviation, per-grain change between
two frames, and the impact-site mean packing (grains within one projectile
radius of the point of impact, the paper's Figure 6). Grains flagged by
:func:`dfem.analysis.voronoi.set_voronoi` (at the free surface or outside the
bin) are left out unless a mask says otherwise.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import defaults
from .geometry import free_surface_profile, grain_centroids
from .voronoi import SetVoronoiResult


class PackingStatistics(NamedTuple):
    """Distribution of local packing fractions over the grains used.

    mean, std : float (population std, ddof=0); n : int, grains used;
    counts : (n_bins,) int; bin_edges : (n_bins + 1,) float.
    """

    mean: float
    std: float
    n: int
    counts: np.ndarray
    bin_edges: np.ndarray


def _phi_and_mask(phi, mask):
    if isinstance(phi, SetVoronoiResult):
        mask = phi.valid if mask is None else np.asarray(mask, dtype=bool)
        phi = phi.phi
    phi = np.asarray(phi, dtype=float)
    mask = np.isfinite(phi) if mask is None else (np.asarray(mask, dtype=bool) & np.isfinite(phi))
    return phi, mask


def packing_statistics(phi, mask=None, bins=40, value_range=(0.4, 1.0)):
    """Histogram, mean and standard deviation of local packing fractions.

    phi : (n_grains,) float64 or a SetVoronoiResult (then ``mask`` defaults to
        its ``valid`` grains).
    mask : (n_grains,) bool, grains to use (default all finite values).
    bins, value_range : histogram bins over value_range (dimensionless).
    Returns PackingStatistics.
    """
    phi, mask = _phi_and_mask(phi, mask)
    sel = phi[mask]
    counts, edges = np.histogram(sel, bins=bins, range=value_range)
    if sel.size == 0:
        return PackingStatistics(float("nan"), float("nan"), 0, counts, edges)
    return PackingStatistics(float(sel.mean()), float(sel.std()), int(sel.size), counts, edges)


class PackingChange(NamedTuple):
    """Per-grain change of packing fraction, post - pre (positive = tighter).

    delta : (n_grains,) float64, NaN where either frame is not valid;
    valid : (n_grains,) bool; mean, std : float over the valid grains.
    """

    delta: np.ndarray
    valid: np.ndarray
    mean: float
    std: float


def packing_change(pre, post, pre_valid=None, post_valid=None):
    """Change of local packing fraction of every grain between two frames.

    The paper (sec. 3.2.1) says it subtracts the post-impact value from the
    pre-impact one but reads a positive change as tightening; dfem returns
    ``phi_post - phi_pre`` so that positive means tighter, as the paper reads it.

    pre, post : (n_grains,) float64 phi or SetVoronoiResult of the same grains.
    pre_valid, post_valid : (n_grains,) bool masks (default the results' valid).
    Returns PackingChange.
    """
    phi0, m0 = _phi_and_mask(pre, pre_valid)
    phi1, m1 = _phi_and_mask(post, post_valid)
    if phi0.shape != phi1.shape:
        raise ValueError(f"pre and post have different grain counts: {phi0.shape} vs {phi1.shape}")
    valid = m0 & m1
    delta = np.where(valid, phi1 - phi0, np.nan)
    if not valid.any():
        return PackingChange(delta, valid, float("nan"), float("nan"))
    return PackingChange(delta, valid, float(delta[valid].mean()), float(delta[valid].std()))


class ImpactSite(NamedTuple):
    """Grains around the point of impact and their mean packing.

    x, y : float, metres, the impact point on the pre-impact surface;
    radius : float, metres; grains : (k,) int64, grains whose centroid is
    within ``radius`` and whose phi is valid; mean_phi : float (NaN if none); n : int.
    """

    x: float
    y: float
    radius: float
    grains: np.ndarray
    mean_phi: float
    n: int


def impact_site_packing(vertices, phi, impact_x, projectile_radius, mask=None, bin_bounds=None,
                        radius_factor=defaults.IMPACT_SITE_RADIUS_FACTOR):
    """Mean local packing of the impact site (paper sec. 3.2.1, Fig. 6).

    The impact point is (impact_x, surface height there), the surface being the
    upper envelope of the grains (:func:`free_surface_profile`); the site is
    every grain whose centroid lies within ``radius_factor x projectile_radius``
    of it. Surface-flagged grains are left out by default (pass ``mask`` to
    choose); about half the disc lies above the surface.

    vertices : (n_grains, 3, 2) float64, metres, the pre-impact bed.
    phi : (n_grains,) float64 or SetVoronoiResult of that bed.
    impact_x : float, metres. projectile_radius : float, metres.
    mask : (n_grains,) bool, grains allowed (default: valid grains).
    bin_bounds : (x_min, x_max, y_floor) metres, limits of the surface profile.
    Returns ImpactSite.
    """
    phi, mask = _phi_and_mask(phi, mask)
    x_lo, x_hi = (None, None) if bin_bounds is None else (bin_bounds[0], bin_bounds[1])
    surface = free_surface_profile(vertices, x_lo, x_hi)
    y = float(surface(impact_x))
    radius = radius_factor * projectile_radius
    c = grain_centroids(vertices)
    inside = np.hypot(c[:, 0] - impact_x, c[:, 1] - y) <= radius
    grains = np.nonzero(inside & mask)[0]
    mean = float(phi[grains].mean()) if grains.size else float("nan")
    return ImpactSite(float(impact_x), y, radius, grains, mean, int(grains.size))
