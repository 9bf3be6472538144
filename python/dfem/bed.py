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


def _grains_in_box(vertices: np.ndarray, lo, hi) -> np.ndarray:
    """The grains (`vertices` (n, 3, 2) m, or their flat (3 n, 2) nodes) that lie wholly inside the
    box from `lo` to `hi` (m) or cross it: the only ones a projectile kept in that box can meet."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 3, 2)
    return v[((v.max(axis=1) >= lo) & (v.min(axis=1) <= hi)).all(axis=1)]


def first_touch(vertices: np.ndarray, touch, touch_velocity, g: float, flight_time: float, outline: np.ndarray) -> float:
    """When a projectile of boundary `outline` (its convex polygon's vertices relative to its
    centre, (k, 2) m, counter-clockwise) on a free flight under `g` (m/s^2 along -y), planned to
    reach `touch` (m, its centre) with `touch_velocity` (m/s) after `flight_time` (s), first
    touches a grain: the time (s) before the planned touch, > 0 when a grain is met earlier,
    < 0 when the polygon (inside its circumscribed circle) meets the bed only later, along the
    continued path (up to two diameters further); `flight_time` when it touches at the start,
    and 0 when it meets nothing.

    The path is sampled every 1/50 of the outline's radius and the first touch refined by
    bisection to 1 nm along the path (polygon distances by shapely).
    """
    import shapely

    (xt, yt), (vx, vy) = touch, touch_velocity
    outline = np.asarray(outline, dtype=float).reshape(-1, 2)
    radius = float(np.max(np.hypot(outline[:, 0], outline[:, 1])))
    t0 = max(float(flight_time), 0.0)
    speed = max(math.hypot(vx, vy + g * t0), math.hypot(vx, vy), 1e-12)
    after = 4.0 * radius / speed  # how far past the planned touch to look

    def centre(u):
        u = np.asarray(u, dtype=float)
        return np.stack([xt - vx * u, yt - vy * u - 0.5 * g * u * u], axis=-1)

    path = centre(np.linspace(t0, -after, 16))
    v = _grains_in_box(vertices, path.min(axis=0) - 2.0 * radius, path.max(axis=0) + 2.0 * radius)
    if not len(v):
        return 0.0
    grains = shapely.union_all(shapely.polygons(v))
    shapely.prepare(grains)

    def gaps(u):
        """Distance (m) between the outline on the path and the grains at times u (0 once they overlap)."""
        c = centre(np.atleast_1d(u))
        return shapely.distance(shapely.polygons(c[:, None, :] + outline[None, :, :]), grains)

    n = int(min(20000, max(16, math.ceil((t0 + after) * speed / (radius / 50.0)))))
    u = np.linspace(t0, -after, n + 1)  # from the start toward and past the planned touch
    touching = gaps(u) <= 0.0
    if not touching.any():
        return 0.0
    k = int(np.argmax(touching))
    if k == 0:
        return t0
    a, b = float(u[k - 1]), float(u[k])  # clear at a, touching at b (a > b)
    while (a - b) * speed > 1e-9:
        m = 0.5 * (a + b)
        if gaps(m)[0] > 0.0:
            a = m
        else:
            b = m
    return a


def clear_flight(vertices: np.ndarray, start, velocity, acceleration, outline: np.ndarray, width: float, gap: float,
                 t_max: float) -> float:
    """How long (s) a projectile of boundary `outline` (vertices relative to its centre, (k, 2) m)
    moving from `start` (m, its centre at t = 0) with `velocity` (m/s) and a constant
    `acceleration` ((2,) m/s^2: gravity, and a launch's load) stays clear of the grains
    (`vertices`, (n, 3, 2) m, held still) and of the bin (walls at x = 0 and `width`, floor
    y = 0): the first time, at most `t_max`, at which its distance to them is below `gap` (m),
    and at every time before it the distance is positive. 0 if it starts within `gap`.

    Conservative advancement: from a time at distance d, the disk, translating at most at the
    path's top speed v_max (at one end of the interval: the speed squared is a convex
    parabola in t), cannot close d - gap/2 in less than (d - gap/2) / v_max; so every
    advance is safe and the time returned is at a distance of at least gap/2.
    """
    import shapely

    (x0, y0), (vx, vy), (ax, ay) = start, velocity, acceleration
    outline = np.asarray(outline, dtype=float).reshape(-1, 2)
    reach = float(np.max(np.hypot(outline[:, 0], outline[:, 1])))
    v_max = max(math.hypot(vx, vy), math.hypot(vx + ax * t_max, vy + ay * t_max), 1e-12)

    def centre(t: float) -> tuple[float, float]:
        return x0 + vx * t + 0.5 * ax * t * t, y0 + vy * t + 0.5 * ay * t * t

    # Only grains within reach of the path's box can come within the gap; the rest are never
    # tested. The box of a parabola: its ends and, per axis, its turning point if it lies between.
    turns = [-u / a for u, a in ((vx, ax), (vy, ay)) if a != 0.0 and 0.0 < -u / a < t_max]
    ends = np.array([centre(t) for t in (0.0, t_max, *turns)])
    near = _grains_in_box(vertices, ends.min(axis=0) - reach - gap, ends.max(axis=0) + reach + gap)
    tree = shapely.STRtree(shapely.polygons(near)) if len(near) else None

    def distance(t: float) -> float:
        cx, cy = centre(t)
        d = min(cx - reach, width - cx - reach, cy - reach)
        if tree is not None:
            disk = shapely.Polygon(outline + (cx, cy))
            _, dist = tree.query_nearest(disk, return_distance=True)
            d = min(d, float(dist[0]))
        return d

    t = 0.0
    while True:  # each advance is at least gap / (2 v_max): at most 2 t_max v_max / gap of them
        d = distance(t)
        if d < gap or t >= t_max:
            return t
        t = min(t + (d - 0.5 * gap) / v_max, t_max)


def bulk_packing(vertices: np.ndarray, width: float, bin_size: float) -> float:
    """Grain area over the bin area under the mean free surface (a bulk packing fraction)."""
    e1 = vertices[:, 1] - vertices[:, 0]
    e2 = vertices[:, 2] - vertices[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    _, y = surface_profile(vertices, width, bin_size)
    return float(area / (width * np.mean(y)))
