"""Grain geometry: areas, centroids, sizes, shrinking, edge sampling, free surface.

Every grain is one triangle, given as ``vertices : (n_grains, 3, 2) float64,
metres`` in the global frame (y up). Either vertex orientation is accepted;
areas use the absolute value of the shoelace formula.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage

from . import defaults


def grain_vertices(positions, triangles):
    """Vertices of every grain from node positions and connectivity.

    positions : (n_nodes, 2) float64, metres.
    triangles : (n_grains, 3) int, node indices of each grain.
    Returns (n_grains, 3, 2) float64, metres (``positions[triangles]``).
    """
    positions = np.asarray(positions, dtype=float)
    triangles = np.asarray(triangles, dtype=np.intp)
    return positions[triangles]


def as_vertices(vertices):
    """Validate and return ``vertices`` as a (n_grains, 3, 2) float64 array."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 3 or v.shape[1:] != (3, 2):
        raise ValueError(f"vertices must have shape (n_grains, 3, 2), got {v.shape}")
    return v


def grain_areas(vertices):
    """Area of every grain, (n_grains,) float64, m^2 (abs of the shoelace)."""
    v = as_vertices(vertices)
    a = v[:, 1] - v[:, 0]
    b = v[:, 2] - v[:, 0]
    return 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def grain_centroids(vertices):
    """Centroid of every grain, (n_grains, 2) float64, metres."""
    return as_vertices(vertices).mean(axis=1)


def inside_bin(points, bin_bounds):
    """Mask of the points (n, 2), m (e.g. grain centroids), between the bin's walls and above
    its floor; bin_bounds = (x_min, x_max, y_floor), m."""
    x_min, x_max, y_floor = map(float, bin_bounds)
    p = np.asarray(points, dtype=float)
    return (p[:, 0] >= x_min) & (p[:, 0] <= x_max) & (p[:, 1] >= y_floor)


def grain_incentres(vertices):
    """Incentre (centre of the inscribed circle) of every grain, (n_grains, 2), metres."""
    v = as_vertices(vertices)
    # Side opposite vertex k has length |v[k+1] - v[k+2]|; the incentre is the
    # side-length-weighted mean of the vertices.
    opp = np.linalg.norm(np.roll(v, -1, axis=1) - np.roll(v, -2, axis=1), axis=2)
    return (opp[:, :, None] * v).sum(axis=1) / opp.sum(axis=1)[:, None]


def edge_lengths(vertices):
    """Length of edge k (from vertex k to vertex k+1), (n_grains, 3) float64, metres."""
    v = as_vertices(vertices)
    return np.linalg.norm(np.roll(v, -1, axis=1) - v, axis=2)


def grain_size(vertices):
    """Characteristic grain size, float, metres: the median edge length.

    For the paper's right triangles (legs 3 mm, hypotenuse 4.24 mm) this is the
    leg, 3 mm, the "edge length" the paper quotes.
    """
    return float(np.median(edge_lengths(vertices)))


def shrink_grains(vertices, factor, about="centroid"):
    """Scale every grain by ``factor`` about its centroid (or incentre).

    vertices : (n_grains, 3, 2) float64, metres.
    factor : float in (0, 1]; 1 leaves the grains unchanged.
    about : "centroid" (the paper, step 2) or "incentre" (moves all three edges
        inward by the same distance, (1 - factor) x inradius).
    Returns (n_grains, 3, 2) float64, metres.
    """
    v = as_vertices(vertices)
    if not 0.0 < factor <= 1.0:
        raise ValueError(f"shrink factor must be in (0, 1], got {factor}")
    if about == "centroid":
        c = grain_centroids(v)
    elif about == "incentre":
        c = grain_incentres(v)
    else:
        raise ValueError(f"about must be 'centroid' or 'incentre', got {about!r}")
    return c[:, None, :] + factor * (v - c[:, None, :])


class EdgeSamples(NamedTuple):
    """Points along grain edges: ``points (p, 2)`` metres, ``grain (p,)`` int."""

    points: np.ndarray
    grain: np.ndarray


def sample_edges(vertices, spacing):
    """Discretise every grain edge into points no farther apart than ``spacing``.

    Each edge of length L is cut into ceil(L / spacing) equal segments; its
    start vertex and the interior points are returned (the end vertex is the
    next edge's start), so a grain gets sum_k ceil(L_k / spacing) points.

    vertices : (n_grains, 3, 2) float64, metres.
    spacing : float, metres.
    Returns EdgeSamples(points (p, 2) float64 metres, grain (p,) int64).
    """
    v = as_vertices(vertices)
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    start = v.reshape(-1, 2)  # (3n, 2): edge k of grain g is row 3g + k
    edge = (np.roll(v, -1, axis=1) - v).reshape(-1, 2)
    # The 1e-9 keeps edges whose length is a whole number of spacings (up to
    # rounding) from getting one more segment on some grains than on others.
    n_seg = np.maximum(1, np.ceil(np.linalg.norm(edge, axis=1) / spacing - 1e-9).astype(np.int64))
    edge_id = np.repeat(np.arange(start.shape[0]), n_seg)
    first = np.cumsum(n_seg) - n_seg
    j = np.arange(edge_id.size) - first[edge_id]
    t = j / n_seg[edge_id]
    points = start[edge_id] + t[:, None] * edge[edge_id]
    return EdgeSamples(points, edge_id // 3)


class SurfaceProfile(NamedTuple):
    """Free-surface height of a bed: ``x (n_bins,)`` bin centres and ``y (n_bins,)``, metres."""

    x: np.ndarray
    y: np.ndarray

    def __call__(self, x):
        """Surface height at ``x`` (any shape, metres), linear between bin centres."""
        return np.interp(x, self.x, self.y)


def free_surface_profile(vertices, x_min=None, x_max=None, dx=None):
    """Upper envelope of the grains, binned in x.

    Grain edges are sampled at dx / 4 and the highest sample in each bin is the
    surface height there; bins with no grain take the height interpolated
    between their neighbours. Every grain counts, including ejecta resting on
    the surface (the paper's upper skin-zone line includes them) and grains in
    flight (pass only the grains you want).

    vertices : (n_grains, 3, 2) float64, metres.
    x_min, x_max : float, metres; default the extent of the grains.
    dx : bin width, metres; default ``SURFACE_BIN_FACTOR`` x grain size.
    Returns SurfaceProfile(x (n_bins,), y (n_bins,)), metres.
    """
    v = as_vertices(vertices)
    if dx is None:
        dx = defaults.SURFACE_BIN_FACTOR * grain_size(v)
    pts = sample_edges(v, dx / 4).points
    x_min = float(pts[:, 0].min()) if x_min is None else float(x_min)
    x_max = float(pts[:, 0].max()) if x_max is None else float(x_max)
    n_bins = max(1, int(np.ceil((x_max - x_min) / dx - 1e-9)))
    edges = np.linspace(x_min, x_max, n_bins + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    idx = np.clip(np.searchsorted(edges, pts[:, 0], side="right") - 1, 0, n_bins - 1)
    inside = (pts[:, 0] >= x_min) & (pts[:, 0] <= x_max)
    y = np.full(n_bins, -np.inf)
    np.maximum.at(y, idx[inside], pts[inside, 1])
    filled = np.isfinite(y)
    if not filled.any():
        raise ValueError("no grain lies between x_min and x_max")
    y[~filled] = np.interp(centres[~filled], centres[filled], y[filled])
    return SurfaceProfile(centres, y)


def dilated_envelope(profile, half_width):
    """Running maximum of a surface profile over +-half_width (metres).

    Returns a SurfaceProfile on the same bins that lies on or above every grain
    within half_width horizontally of each bin centre.
    """
    dx = profile.x[1] - profile.x[0] if profile.x.size > 1 else 1.0
    size = 2 * int(np.ceil(half_width / dx)) + 1
    return SurfaceProfile(profile.x, ndimage.maximum_filter1d(profile.y, size, mode="nearest"))


def polygon_area(xy):
    """Area of a simple polygon, m^2 (abs shoelace). xy : (k, 2) float64, metres."""
    xy = np.asarray(xy, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
