"""The projectile: its quad mesh and where and how it is launched."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from .scene import Scene


def mesh(scene: Scene, centre: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Quad mesh of the disk: ``nodes (n, 2)`` m and ``quads (q, 4)`` (32 x 4^refinement quads)."""
    p = scene.projectile
    return _core.disk_mesh(centre, 0.5 * p.diameter, p.refinement)


@dataclass(frozen=True)
class Launch:
    """Where the projectile starts and how fast it goes."""

    start: tuple[float, float]  #: disk centre at t = 0, m
    velocity: tuple[float, float]  #: launch velocity, m/s
    aim: tuple[float, float]  #: point of the free surface the straight path meets, m
    surface_y: float  #: free-surface height under the aim point, m


def launch(scene: Scene, surface_y: float) -> Launch:
    """Start point and velocity for an impact on a surface at height `surface_y` (m).

    The disk travels toward +x at ``angle_deg`` below the horizontal. Its straight
    path (gravity neglected, as in the reference study) touches the surface at the
    aim point; it starts ``start_height`` above the surface along that path. With an
    impulse launch it starts at rest half the launch distance further back, so that
    it is on the same path at full speed when the impulse ends.
    """
    p = scene.projectile
    r = 0.5 * p.diameter
    theta = math.radians(p.angle_deg)
    d = (math.cos(theta), -math.sin(theta))
    aim_x = p.aim_x if p.aim_x is not None else 0.5 * scene.bed.width
    touch = (aim_x, surface_y + r)  # centre when the bottom reaches the surface
    back = p.start_height / math.sin(theta)
    start = (touch[0] - back * d[0], touch[1] - back * d[1])
    if p.launch == "impulse":
        run = 0.5 * p.speed * p.launch_duration
        start = (start[0] - run * d[0], start[1] - run * d[1])
    if start[0] - r < 0.0:
        raise ValueError(
            f"projectile start x = {start[0]:.4f} m puts the disk outside the bin (its left edge at "
            f"{start[0] - r:.4f} m < 0): aim further right (projectile.aim_x), lower projectile.start_height or steepen projectile.angle_deg"
        )
    return Launch(start=start, velocity=(p.speed * d[0], p.speed * d[1]), aim=(aim_x, surface_y), surface_y=surface_y)
