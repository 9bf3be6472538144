"""Transient crater depth (paper sec. 3.2.2, Fig. 12).

The transient crater depth (TCD) is "the deepest point to exist in the crater
during the impact event". dfem takes it as the deepest the projectile's bottom
(centre y - radius) gets below the *pre-impact* surface under its centre, over
the track up to the impact's decision (a ricochet's later landing is another
crater) and only while the centre is over the bed (a disk that flew over a wall
and falls beside the bin is not in a crater); zero if it never goes below.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import defaults
from .track import penetration


class CraterDepth(NamedTuple):
    """Transient crater depth: depth (m, >= 0), and the time (s), centre x (m) and track index where reached."""

    depth: float
    time: float
    x: float
    index: int


def transient_crater_depth(track, surface, x_range=None):
    """Deepest penetration of the projectile's bottom below the pre-impact surface.

    track : Track (pass ``track.until(decided_at)`` to stop at the class's decision).
    surface : pre-impact surface, SurfaceProfile, callable h(x) or (x, y) arrays, metres.
    x_range : (x_lo, x_hi), metres, where the surface exists (the bin's width): samples
        with the centre outside are not in a crater (default: every sample counts).
    Returns CraterDepth (depth 0 and index of the lowest approach over the bed if it
    never goes below the surface; NaN time and x and index -1 if it is never over it).
    """
    d = penetration(track, surface, x_range)
    i = int(np.argmax(d))
    if not np.isfinite(d[i]):
        return CraterDepth(0.0, float("nan"), float("nan"), -1)
    return CraterDepth(max(0.0, float(d[i])), float(track.time[i]), float(track.position[i, 0]), i)


class SurfaceCraterDepth(NamedTuple):
    """Deepest lowering of the bed surface: depth (m, >= 0), time (s) and x (m) where reached."""

    depth: float
    time: float
    x: float


def surface_crater_depth(vertices_pre, frames, bin_bounds, x_range=None, dx=None):
    """Deepest the *grain* surface gets below the pre-impact surface over a set of frames.

    A second, projectile-independent estimate of the transient crater depth:
    max over frames and x of h_pre(x) - h_t(x), with h the upper envelope of
    the grains (:func:`dfem.analysis.geometry.free_surface_profile`, same bins
    for every frame). While the projectile sits in the crater the grains under
    it are the crater floor.

    vertices_pre : (n_grains, 3, 2) float64, metres, the pre-impact bed.
    frames : sequence of (time s, vertices (m_grains, 3, 2) metres).
    bin_bounds : (x_min, x_max, y_floor), metres.
    x_range : (x_lo, x_hi), metres, where to look (default the whole bin).
    dx : bin width, metres (default that of free_surface_profile).
    Returns SurfaceCraterDepth (depth 0, NaN time and x if no frame is lower).
    """
    from .geometry import free_surface_profile, grain_size

    dx = defaults.SURFACE_BIN_FACTOR * grain_size(vertices_pre) if dx is None else float(dx)
    pre = free_surface_profile(vertices_pre, bin_bounds[0], bin_bounds[1], dx=dx)
    best = SurfaceCraterDepth(0.0, float("nan"), float("nan"))
    for t, vertices in frames:
        prof = free_surface_profile(vertices, bin_bounds[0], bin_bounds[1], dx=dx)
        drop = pre.y - prof.y
        if x_range is not None:
            drop = np.where((prof.x >= x_range[0]) & (prof.x <= x_range[1]), drop, -np.inf)
        i = int(np.argmax(drop))
        if drop[i] > best.depth:
            best = SurfaceCraterDepth(float(drop[i]), float(t), float(prof.x[i]))
    return best
