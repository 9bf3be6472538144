"""The projectile track of one impact, and how to read a surface profile.

A :class:`Track` is what the classifier, the crater depth and the energy plot
need from a run: the disk centre's motion and its contact state, sampled at the
output times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import SurfaceProfile


@dataclass(frozen=True)
class Track:
    """Projectile track, SI units, y up.

    time : (n,) float64, s, increasing.
    position : (n, 2) float64, m, disk centre.
    velocity : (n, 2) float64, m/s, disk centre.
    spin : (n,) float64, rad/s, counter-clockwise positive.
    in_contact : (n,) bool, the projectile touches at least one grain.
    contact_force : (n, 2) float64, N (per metre of thickness), total force of the grains on it.
    radius : float, m.
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    in_contact: np.ndarray
    contact_force: np.ndarray
    radius: float

    def __post_init__(self):
        n = np.asarray(self.time).shape[0]
        shapes = {
            "time": (n,),
            "position": (n, 2),
            "velocity": (n, 2),
            "spin": (n,),
            "in_contact": (n,),
            "contact_force": (n, 2),
        }
        for name, shape in shapes.items():
            arr = np.asarray(getattr(self, name), dtype=bool if name == "in_contact" else float)
            if arr.shape != shape:
                raise ValueError(f"Track.{name} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, name, arr)
        bad = np.zeros(n, dtype=bool)
        for name in ("time", "position", "velocity", "spin", "contact_force"):
            a = getattr(self, name)
            bad |= ~np.isfinite(a.reshape(n, -1)).all(axis=1)
        if bad.any():
            rows = np.flatnonzero(bad)
            cols = [name for name in ("time", "position", "velocity", "spin", "contact_force")
                    if not np.isfinite(getattr(self, name)[rows]).all()]
            shown = ", ".join(str(r) for r in rows[:10]) + (f" and {len(rows) - 10} more" if len(rows) > 10 else "")
            raise ValueError(f"Track: rows {shown} (of {n}) hold non-finite values in {', '.join(cols)}; "
                             "the analysis needs a finite track")
        if n > 1 and np.any(np.diff(self.time) < 0):
            k = int(np.flatnonzero(np.diff(self.time) < 0)[0]) + 1
            raise ValueError(f"Track.time must be non-decreasing: row {k} ({self.time[k]!r} s) is before row {k - 1}")
        if not (isinstance(self.radius, (int, float, np.floating)) and self.radius > 0 and math.isfinite(self.radius)):
            raise ValueError(f"Track.radius must be finite and positive, got {self.radius}")
        object.__setattr__(self, "radius", float(self.radius))

    def until(self, t):
        """The track up to time `t` (s) inclusive (itself when `t` is None or past its end)."""
        if t is None or not (t < self.time[-1]):
            return self
        k = int(np.searchsorted(self.time, t, side="right"))
        return Track(self.time[:k], self.position[:k], self.velocity[:k], self.spin[:k], self.in_contact[:k],
                     self.contact_force[:k], self.radius)

    @property
    def speed(self):
        """(n,) float64, m/s, |velocity|."""
        return np.hypot(self.velocity[:, 0], self.velocity[:, 1])

    @property
    def bottom(self):
        """(n,) float64, m, height of the lowest point of the disk (centre y - radius)."""
        return self.position[:, 1] - self.radius


def as_surface(surface):
    """Turn a surface description into a callable ``h(x)`` (metres -> metres).

    surface : SurfaceProfile, a callable, or a pair (x (k,), y (k,)) of arrays
        interpolated linearly (constant beyond the ends).
    """
    if isinstance(surface, SurfaceProfile) or callable(surface):
        return surface
    sx, sy = (np.asarray(a, dtype=float) for a in surface)
    return lambda x: np.interp(x, sx, sy)


def penetration(track, surface, x_range=None):
    """Depth of the disk bottom below the surface under its centre, (n,) metres.

    Positive below the surface, negative above: ``h(x_c) - (y_c - r)``. With `x_range`
    (x_lo, x_hi), metres, where the bed is: -inf with the centre outside (not in a crater).
    """
    h = as_surface(surface)
    x = track.position[:, 0]
    d = np.asarray(h(x), dtype=float) - track.bottom
    return d if x_range is None else np.where((x >= x_range[0]) & (x <= x_range[1]), d, -np.inf)
