"""The projectile: its quad mesh and where and how it is launched.

Two definitions of an impact (``projectile.launch_at``):

``"contact"`` (the default)
    ``speed`` and ``angle_deg`` are the velocity *at first contact*. The disk is
    placed on the ballistic parabola, under the impact's gravity g (zero when
    ``effects.gravity`` is off), that brings its bottom onto the surface at the
    aim point with that velocity. With the touch point T (the disk centre above
    aim_x, lowered until it touches the grains, :func:`dfem.bed.touch_height`;
    about surface_y + r; then moved by :func:`dfem.impact.impact` to where the disk's
    mesh polygon first meets a grain along the path, :func:`dfem.bed.first_touch`)
    and the touch velocity v_T = V (cos θ, -sin θ), a time τ before
    the touch the disk is at

        x = x_T - V cos θ τ,   y = y_T + V sin θ τ - g τ² / 2,
        v = (V cos θ, -V sin θ + g τ),

    and τ is the smaller root of  V sin θ τ - g τ²/2 = start_height  (the last time
    the disk is ``start_height`` above the touch point before it lands). A slow,
    shallow shot whose path never rises that high (apex V² sin²θ / 2g below
    ``start_height``) starts at the apex, τ = V sin θ / g; :attr:`Launch.start_gap`
    says how high that is.

``"start"``
    The reference study's set-up: ``speed`` and ``angle_deg`` are the launch
    velocity, and the disk starts ``start_height`` above the surface on the
    *straight* line through the aim point (gravity then bends slow shots: a nominal
    20° at 1 m/s reaches the bed at about 39°).

With ``launch = "impulse"`` the disk starts at rest and a uniform acceleration a
acts on it during [0, T_L), T_L = ``launch_duration``, together with gravity. For
it to leave the impulse at the point P1 with the velocity v1 computed above,
``a + g_vec = v1 / T_L`` and it starts at ``P0 = P1 - v1 T_L / 2``: both exact for
a constant load (the engine changes the velocity by exactly a x T_L). In the
``"start"`` mode the old rule is kept: a = V / T_L along the straight line,
gravity not compensated.
"""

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


def outline(scene: Scene) -> np.ndarray:
    """The disk mesh's boundary polygon relative to its centre, counter-clockwise, (k, 2) m:
    its outer ring of nodes (on the radius; 16 at refinement 0), what it touches with."""
    nodes, _ = mesh(scene)
    r = 0.5 * scene.projectile.diameter
    ring = nodes[np.hypot(nodes[:, 0], nodes[:, 1]) > r * (1.0 - 1e-9)]
    return ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))]


@dataclass(frozen=True)
class Launch:
    """Where the projectile starts and how it is set going (SI units, y up)."""

    start: tuple[float, float]  #: disk centre at t = 0, m
    velocity: tuple[float, float]  #: velocity at t = 0 (velocity launch) or at the end of the impulse, m/s
    aim: tuple[float, float]  #: point of the free surface the path meets, m
    surface_y: float  #: free-surface height under the aim point, m
    acceleration: tuple[float, float] = (0.0, 0.0)  #: impulse body load during [0, launch_duration), m/s^2
    touch: tuple[float, float] = (math.nan, math.nan)  #: disk centre when its bottom reaches the aim point, m
    touch_velocity: tuple[float, float] = (math.nan, math.nan)  #: velocity there (launch_at = "contact"), m/s
    flight_time: float = math.nan  #: s, from the end of the launch (t = 0, or the impulse's end) to the touch
    start_gap: float = math.nan  #: m, height of the disk above its touch height where the free flight begins
    gravity: float = 0.0  #: m/s^2, the g the path was computed for


def mesh_mass_properties(nodes, quads, density: float, thickness: float = 1.0) -> tuple[float, float, tuple[float, float]]:
    """Mass (kg), polar moment of inertia about its centroid (kg m^2) and centroid (m) of a
    uniform body meshed by `quads`, exact for its polygons (what the engine integrates: the
    32-quad disk is a polygon inscribed in the circle, lighter than pi r^2 rho).

    nodes : (n, 2) float64, m. quads : (q, 4) int, counter-clockwise. density : kg/m^3.
    thickness : m (out of plane).
    """
    v = np.asarray(nodes, dtype=float)[np.asarray(quads, dtype=np.intp)]  # (q, 4, 2)
    if v.ndim != 3 or v.shape[1:] != (4, 2):
        raise ValueError(f"quads must index (q, 4) nodes of (n, 2) coordinates, got vertices of shape {v.shape}")
    if not (math.isfinite(density) and density > 0 and math.isfinite(thickness) and thickness > 0):
        raise ValueError(f"density = {density}, thickness = {thickness}: must be finite and > 0 (kg/m^3, m)")
    a, b = v, np.roll(v, -1, axis=1)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]  # (q, 4): shoelace terms
    area = 0.5 * cross.sum()
    if not area > 0:
        raise ValueError(f"the quads enclose no area ({area} m^2): are they counter-clockwise?")
    c = ((a + b) * cross[..., None]).sum(axis=(0, 1)) / (6.0 * area)
    j0 = (cross * (a[..., 0] ** 2 + a[..., 0] * b[..., 0] + b[..., 0] ** 2
                   + a[..., 1] ** 2 + a[..., 1] * b[..., 1] + b[..., 1] ** 2)).sum() / 12.0  # about the origin
    mass = density * thickness * area
    inertia = density * thickness * j0 - mass * float(c @ c)
    return float(mass), float(inertia), (float(c[0]), float(c[1]))


def lumped_mass_properties(nodes, quads, density: float, thickness: float = 1.0) -> tuple[float, float]:
    """Mass (kg) and polar moment of inertia about its mass centre (kg m^2) of a body meshed by
    `quads` as the engine has them: the sum of its lumped node masses (the polygon's mass) and
    their moment, what the engine turns the body with, rigid or deformable (for the 32-quad
    disk 8 % above the polygon's exact moment). Arguments as for :func:`mesh_mass_properties`.
    """
    from . import _core

    q = np.asarray(quads, dtype=np.int64)
    used, local = np.unique(q, return_inverse=True)
    sim = _core.Simulation(np.asarray(nodes, dtype=float)[used], np.array([[float(density), 1.0e9, 0.2]]),
                           np.zeros(1, np.int64), quads=local.reshape(q.shape), quad_body=np.zeros(len(q), np.int64),
                           config={"threads": 1, "thickness": float(thickness)})
    mass, inertia, _ = sim.body_properties(0)
    return float(mass), float(inertia)


def impact_gravity(scene: Scene) -> float:
    """The gravitational acceleration of an impact, m/s^2: ``gravity.g``, or 0 with ``effects.gravity`` off."""
    return scene.gravity.g if scene.effects.gravity else 0.0


def ballistic_state(touch, touch_velocity, g: float, tau: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Centre (m) and velocity (m/s) a time `tau` (s) before reaching `touch` with `touch_velocity`
    on a free flight under gravity `g` (m/s^2, acting along -y)."""
    (xt, yt), (vx, vy) = touch, touch_velocity
    return (xt - vx * tau, yt - vy * tau - 0.5 * g * tau * tau), (vx, vy + g * tau)


def rise_time(speed: float, angle_deg: float, g: float, height: float) -> float:
    """Time (s) before the touch at which a shot arriving at `speed` (m/s) and `angle_deg` (below the
    horizontal) under gravity `g` (m/s^2) was `height` (m) above the touch point: the smaller root of
    ``V sin(theta) tau - g tau^2 / 2 = height``, or the time of the apex when the path never rises that
    high (and ``inf`` for a path that never rises that high without gravity, V sin(theta) = 0)."""
    vs = speed * math.sin(math.radians(angle_deg))
    if height <= 0.0:
        return 0.0
    if g <= 0.0:
        return height / vs if vs > 0.0 else math.inf
    disc = vs * vs - 2.0 * g * height
    if disc <= 0.0:
        return vs / g  # the apex
    # smaller root, written without cancellation: 2 h / (vs + sqrt(vs^2 - 2 g h))
    return 2.0 * height / (vs + math.sqrt(disc))


def launch(scene: Scene, surface_y: float, touch_y: float | None = None, touch_x: float | None = None,
           aim_x: float | None = None) -> Launch:
    """Start point and velocity for an impact on a surface at height `surface_y` (m).

    The disk travels toward +x; ``launch_at = "contact"`` puts it on the ballistic path
    that meets the aim point at ``speed`` and ``angle_deg``, ``"start"`` on the straight
    path of the reference study (see the module doc). `touch_y` (m) is the centre height
    at which the disk above the aim point touches the bed (:func:`dfem.bed.touch_height`;
    default ``surface_y + r``), `touch_x` (m) where the disk first touches (default: the aim
    point; see :func:`dfem.bed.first_touch`); the ``"start"`` mode always uses the aim point
    and ``surface_y + r``. `aim_x` (m) is the aim point (default: ``projectile.aim_x``, else
    mid-bin; a shot from ``projectile.start_x`` is aimed by :func:`dfem.impact.aim_from_start`).
    Raises ValueError when the start puts the disk outside the bin, or when a shot
    without gravity cannot rise to ``start_height``.
    """
    p = scene.projectile
    r = 0.5 * p.diameter
    theta = math.radians(p.angle_deg)
    d = (math.cos(theta), -math.sin(theta))
    if aim_x is None:
        aim_x = p.aim_x if p.aim_x is not None else 0.5 * scene.bed.width
    touch = (aim_x, surface_y + r)  # centre when the bottom reaches the surface
    g = impact_gravity(scene)
    if p.launch_at == "contact" and touch_y is not None:
        touch = (aim_x if touch_x is None else float(touch_x), float(touch_y))
    if p.launch_at == "start":
        back = p.start_height / math.sin(theta)
        start = (touch[0] - back * d[0], touch[1] - back * d[1])
        velocity = (p.speed * d[0], p.speed * d[1])
        accel = (0.0, 0.0)
        if p.launch == "impulse":
            run = 0.5 * p.speed * p.launch_duration
            start = (start[0] - run * d[0], start[1] - run * d[1])
            a = p.speed / p.launch_duration
            accel = (a * d[0], a * d[1])
        plan = Launch(start=start, velocity=velocity, aim=(aim_x, surface_y), surface_y=surface_y, acceleration=accel,
                      start_gap=p.start_height, gravity=g)
    else:
        v_touch = (p.speed * d[0], p.speed * d[1])
        tau = rise_time(p.speed, p.angle_deg, g, p.start_height)
        if not math.isfinite(tau):
            raise ValueError(
                f"projectile.speed = {p.speed!r} at projectile.angle_deg = {p.angle_deg!r} without gravity never rises "
                f"projectile.start_height = {p.start_height!r} m above the surface: give a speed > 0, "
                "or projectile.start_height = 0, or projectile.launch_at = 'start'")
        p1, v1 = ballistic_state(touch, v_touch, g, tau)
        start, accel = p1, (0.0, 0.0)
        if p.launch == "impulse":
            T = p.launch_duration
            start = (p1[0] - 0.5 * v1[0] * T, p1[1] - 0.5 * v1[1] * T)
            accel = (v1[0] / T, v1[1] / T + g)  # a + (0, -g) = v1 / T
        plan = Launch(start=start, velocity=v1, aim=(aim_x, surface_y), surface_y=surface_y, acceleration=accel,
                      touch=touch, touch_velocity=v_touch, flight_time=tau, start_gap=p1[1] - touch[1], gravity=g)
    left = plan.start[0] - r  # the path runs toward +x: the start is its leftmost point
    if left < 0.0:
        raise ValueError(
            f"projectile start x = {plan.start[0]:.4f} m puts the disk outside the bin (its left edge at "
            f"{left:.4f} m < 0): aim further right (projectile.aim_x), lower projectile.start_height or steepen projectile.angle_deg"
        )
    return plan
