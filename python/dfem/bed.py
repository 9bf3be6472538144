"""Bed preparation: grains poured on a lattice above the bin, and the settled
bed's free surface and packing.

The reference study places one randomly shifted and randomly turned grain in
each cell of a lattice above the bin; they then fall and settle under gravity
and the shake schedule (:mod:`dfem.settle`).
"""

from __future__ import annotations

import math

import numpy as np

from .resources import check_scene
from .scene import Scene


def pour(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Grains of `scene` on the pouring lattice, reproducible from ``scene.bed.seed``.

    Cells of ``bed.spacing()`` fill the bin width (centred) and are filled row by
    row from the floor up; each grain is turned by a uniform random angle and its
    centroid shifted uniformly within the room the cell leaves (so grains never
    overlap each other, the floor or the walls).

    Returns ``nodes : (3 n, 2) float64, metres`` and ``triangles : (n, 3) int64``
    (grain ``k`` owns nodes ``3k .. 3k+2``, counter-clockwise).

    Raises :class:`dfem.resources.ResourceError` before allocating a bed that
    cannot fit in the memory available.
    """
    check_scene(scene)
    bed = scene.bed
    n = bed.grain_count()
    a = bed.spacing()
    cols = int(math.floor(bed.width / a))
    x0 = 0.5 * (bed.width - cols * a)
    corners = np.array(bed.grain.corners())  # (3, 2), centroid at the origin
    room = 0.5 * a - bed.grain.radius()
    rng = np.random.default_rng(bed.seed)
    k = np.arange(n)
    centre = np.stack([x0 + (k % cols + 0.5) * a, (k // cols + 0.5) * a], axis=1)
    centre += rng.uniform(-room, room, size=(n, 2))
    theta = rng.uniform(0.0, 2.0 * math.pi, size=n)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    vertices = centre[:, None, :] + np.einsum("nij,kj->nki", rot, corners)
    return vertices.reshape(-1, 2), k[:, None] * 3 + np.arange(3)[None, :]


def lattice_top(scene: Scene) -> float:
    """Height of the top of the pouring lattice, m."""
    bed = scene.bed
    cols = int(math.floor(bed.width / bed.spacing()))
    return math.ceil(bed.grain_count() / cols) * bed.spacing()


def surface_profile(vertices: np.ndarray, width: float, bin_size: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The bed's free surface over the bin [0, `width`] (m): bin centres ``x (k,)`` and heights
    ``y (k,)``, metres. The one definition, :func:`dfem.analysis.geometry.free_surface_profile`
    (the upper envelope of the grains' edges, bins of `bin_size`, default half a grain),
    also used by the analysis for every depth.

    vertices : (n_grains, 3, 2) float64, metres.
    """
    from .analysis.geometry import free_surface_profile

    p = free_surface_profile(np.asarray(vertices, dtype=float).reshape(-1, 3, 2), 0.0, width, dx=bin_size)
    return p.x, p.y


def surface_height(vertices: np.ndarray, x: float, width: float) -> float:
    """Height (m) of the free surface at `x` (m): the profile of :func:`surface_profile` over the bin
    [0, `width`] at its default bins, interpolated between bin centres; the zero of every depth
    (the aim, the summary's crater depth and the analysis' transient crater depth)."""
    xs, ys = surface_profile(vertices, width)
    return float(np.interp(x, xs, ys))


def touch_height(vertices: np.ndarray, x: float, radius: float) -> float:
    """Centre height (m) of a disk of `radius` (m) centred above `x` (m) and lowered vertically
    until it touches a grain: the largest over the grains' edges of ``y_p + sqrt(r^2 - (x_p - x)^2)``
    (exact for straight edges); NaN if no edge comes within `radius` of x horizontally.

    vertices : (n_grains, 3, 2) float64, m.
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 3, 2)
    p0 = v.reshape(-1, 2)
    p1 = v[:, [1, 2, 0], :].reshape(-1, 2)
    u0 = p0[:, 0] - x
    dx, dy = p1[:, 0] - p0[:, 0], p1[:, 1] - p0[:, 1]
    # the part of each edge within |u| <= r, as an interval [lo, hi] of the edge parameter s
    with np.errstate(divide="ignore", invalid="ignore"):
        sa, sb = (-radius - u0) / dx, (radius - u0) / dx
        lo = np.where(dx != 0, np.minimum(sa, sb), np.where(np.abs(u0) <= radius, 0.0, np.inf))
        hi = np.where(dx != 0, np.maximum(sa, sb), np.where(np.abs(u0) <= radius, 1.0, -np.inf))
        lo, hi = np.maximum(lo, 0.0), np.minimum(hi, 1.0)
        ok = lo <= hi
        # where the edge is tangent to the circle: u / sqrt(r^2 - u^2) = dy / dx
        m = dy / dx
        u_star = radius * m / np.sqrt(1.0 + m * m)
        s_star = np.where(dx != 0, (u_star - u0) / dx, lo)
    if not ok.any():
        return float("nan")
    best = -np.inf
    for s in (lo, hi, np.clip(s_star, lo, hi)):  # the height is concave along an edge: the max is among these
        s = np.where(ok, s, 0.0)
        u = u0 + s * dx
        h = p0[:, 1] + s * dy + np.sqrt(np.clip(radius * radius - u * u, 0.0, None))
        best = max(best, float(np.max(np.where(ok, h, -np.inf))))
    return best


def bulk_packing(vertices: np.ndarray, width: float, bin_size: float) -> float:
    """Grain area over the bin area under the mean free surface (a bulk packing fraction)."""
    e1 = vertices[:, 1] - vertices[:, 0]
    e2 = vertices[:, 2] - vertices[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    _, y = surface_profile(vertices, width, bin_size)
    return float(area / (width * np.mean(y)))
