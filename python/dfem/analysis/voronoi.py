"""Set Voronoi tessellation of a bed of triangular grains (paper sec. 3.2.1).

The seven steps of the paper, as implemented by :func:`set_voronoi`:

1. read the grains: ``vertices : (n_grains, 3, 2)``, metres;
2. shrink every grain about its centroid by ``shrink`` (default
   ``defaults.SET_VORONOI_SHRINK``) so that sample points of touching or
   slightly overlapping grains never fall inside a neighbour;
3. discretise every edge at ``spacing`` (default ``SET_VORONOI_SPACING_FRACTION``
   x grain size), vertices included;
4. bound the bed: the sample points within two grain sizes of a bin wall or of
   the floor are mirrored across it, so the wall itself becomes a Voronoi
   boundary (a grain's cell stops at the wall, no clipping needed; any cell
   still crossing a wall is clipped with shapely as a safeguard); a line of
   points at ``top_offset`` above the dilated free-surface envelope closes the
   open top; optional obstacle points (e.g. the projectile's outline) bound
   grains that touch it;
5. point Voronoi of all points, read off Qhull's Delaunay triangulation
   (scipy.spatial.Delaunay; the same diagram as scipy.spatial.Voronoi, which
   the tests check, at about 1.5x the speed), computed on coordinates shifted
   and divided by the grain size so that Qhull's tolerances see numbers of
   order one whatever the units;
6. a grain's cell is the union of its points' cells. Its area is the sum of
   their areas (each in closed form from the Delaunay triangles, see
   :class:`_VoronoiDual`), so no polygon union is needed; :func:`cell_outlines`
   builds the merged outline with shapely when a figure asks for it;
7. ``phi_local = A_grain / A_cell`` with the grain's true (unshrunk) area.

Free surface. A grain whose cell meets a top or obstacle point has a cell
whose size depends on where those points were put, not only on its
neighbours; it is flagged ``at_surface`` (its ``phi`` is still reported,
computed with the cell ending half-way to the top points) and excluded from
every statistic and map by default. Grains whose centroid lies outside the bin
(ejecta thrown over a wall) are ``excluded``: not tessellated, phi = NaN.
Without ``bin_bounds`` the bed is closed by a ring of points around its
buffered convex hull, and every grain touching the ring is flagged.

By-products: Set Voronoi neighbours (grains whose cells share an edge) and the
length of the shared edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from scipy.spatial import Delaunay

from . import defaults
from .geometry import (
    as_vertices,
    dilated_envelope,
    free_surface_profile,
    grain_areas,
    grain_centroids,
    grain_size,
    sample_edges,
    shrink_grains,
)

# Kinds of Voronoi generator points.
GRAIN, TOP, OBSTACLE, RING = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class SetVoronoiResult:
    """Result of :func:`set_voronoi`. Arrays are indexed by grain unless stated.

    phi : (n_grains,) float64, local packing fraction A_grain / A_cell (NaN if excluded).
    cell_area : (n_grains,) float64, m^2 (inf if the cell is unbounded, NaN if excluded).
    grain_area : (n_grains,) float64, m^2, area of the unshrunk grain.
    at_surface : (n_grains,) bool, cell meets the top, obstacle or ring points.
    excluded : (n_grains,) bool, centroid outside the bin, not tessellated.
    neighbours : (m, 2) int64, pairs (i, j), i < j, of grains whose cells share an edge.
    shared_length : (m,) float64, metres, length of the edge they share.
    points : (p, 2) float64, metres, all generator points (mirrors included).
    point_grain : (p,) int64, owning grain of each point (-1 for bounding points).
    point_kind : (p,) int8, GRAIN, TOP, OBSTACLE or RING.
    point_mirrored : (p,) bool, point is a mirror image across a wall.
    spacing, shrink, grain_size : floats used (metres, -, metres).
    bin_bounds : (x_min, x_max, y_floor) metres or None.
    """

    phi: np.ndarray
    cell_area: np.ndarray
    grain_area: np.ndarray
    at_surface: np.ndarray
    excluded: np.ndarray
    neighbours: np.ndarray
    shared_length: np.ndarray
    points: np.ndarray
    point_grain: np.ndarray
    point_kind: np.ndarray
    point_mirrored: np.ndarray
    spacing: float
    shrink: float
    grain_size: float
    bin_bounds: tuple | None
    _diagram: "_VoronoiDual" = field(repr=False)
    _origin: np.ndarray = field(repr=False)
    _scale: float = field(repr=False)

    @property
    def valid(self):
        """(n_grains,) bool: grains whose phi is meaningful (not at the surface, not excluded)."""
        return ~self.at_surface & ~self.excluded & np.isfinite(self.phi)

    @property
    def n_grains(self):
        """Number of grains."""
        return self.phi.size


def _top_points(vertices, x_lo, x_hi, spacing, offset, size):
    """Points at ``offset`` above the free-surface envelope dilated by one grain diameter."""
    profile = free_surface_profile(vertices, x_lo, x_hi, dx=spacing)
    env = dilated_envelope(profile, 1.5 * size)
    x = np.concatenate([[x_lo], env.x, [x_hi]])
    y = np.concatenate([[env.y[0]], env.y, [env.y[-1]]]) + offset
    return np.column_stack([x, y])


def _ring_points(vertices, spacing, offset):
    """Points along the convex hull of all vertices buffered by ``offset``."""
    hull = shapely.MultiPoint(vertices.reshape(-1, 2)).convex_hull.buffer(offset)
    ring = hull.exterior
    n = max(8, int(np.ceil(ring.length / spacing)))
    d = np.linspace(0.0, ring.length, n, endpoint=False)
    return shapely.get_coordinates(shapely.line_interpolate_point(ring, d))


def _mirror(points, bin_bounds, band):
    """Mirror images of ``points`` within ``band`` of the walls and the floor.

    Returns (images (q, 2), source index (q,)).
    """
    x_min, x_max, y_floor = bin_bounds
    out, src = [], []
    for axis, wall in ((0, x_min), (0, x_max), (1, y_floor)):
        # Points on the wall itself would be their own image: skip them.
        dist = np.abs(points[:, axis] - wall)
        near = np.nonzero((dist < band) & (dist > 1e-12 * band))[0]
        img = points[near].copy()
        img[:, axis] = 2.0 * wall - img[:, axis]
        out.append(img)
        src.append(near)
    return np.concatenate(out), np.concatenate(src)


def set_voronoi(
    vertices,
    bin_bounds=None,
    *,
    shrink=defaults.SET_VORONOI_SHRINK,
    spacing=None,
    shrink_about="centroid",
    top_offset=None,
    obstacles=(),
):
    """Set Voronoi cells and local packing fractions of a bed of triangles.

    vertices : (n_grains, 3, 2) float64, metres.
    bin_bounds : (x_min, x_max, y_floor), metres, the rigid bin (open top); None
        for a bed with no walls (closed by a ring of points, see module doc).
    shrink : float in (0, 1], shrink factor of step 2.
    spacing : float, metres, edge discretisation; default
        ``SET_VORONOI_SPACING_FRACTION`` x grain size.
    shrink_about : "centroid" (paper) or "incentre".
    top_offset : float, metres, height of the top points above the dilated
        surface envelope; default ``SET_VORONOI_TOP_OFFSET_FRACTION`` x grain size.
    obstacles : sequence of (k, 2) float64 arrays, metres: outlines of bodies
        that are not grains (e.g. the projectile at rest in its crater), whose
        points bound the grains' cells.
    Returns SetVoronoiResult.
    """
    v = as_vertices(vertices)
    n = v.shape[0]
    size = grain_size(v)
    spacing = defaults.SET_VORONOI_SPACING_FRACTION * size if spacing is None else float(spacing)
    top_offset = defaults.SET_VORONOI_TOP_OFFSET_FRACTION * size if top_offset is None else float(top_offset)

    centroids = grain_centroids(v)
    if bin_bounds is not None:
        x_min, x_max, y_floor = map(float, bin_bounds)
        excluded = (centroids[:, 0] < x_min) | (centroids[:, 0] > x_max) | (centroids[:, 1] < y_floor)
    else:
        excluded = np.zeros(n, dtype=bool)
    kept = np.nonzero(~excluded)[0]
    if kept.size == 0:
        raise ValueError("no grain lies inside the bin")

    samples = sample_edges(shrink_grains(v[kept], shrink, shrink_about), spacing)
    groups = [(samples.points, kept[samples.grain], GRAIN)]
    if bin_bounds is not None:
        groups.append((_top_points(v[kept], x_min, x_max, spacing, top_offset, size), -1, TOP))
    else:
        groups.append((_ring_points(v[kept], spacing, top_offset), -1, RING))
    for outline in obstacles:
        groups.append((np.asarray(outline, dtype=float).reshape(-1, 2), -1, OBSTACLE))

    points = np.concatenate([g[0] for g in groups])
    owner = np.concatenate([np.broadcast_to(np.asarray(g[1]), (g[0].shape[0],)) for g in groups])
    kind = np.concatenate([np.full(g[0].shape[0], g[2], dtype=np.int8) for g in groups])
    mirrored = np.zeros(points.shape[0], dtype=bool)
    if bin_bounds is not None:
        images, src = _mirror(points, (x_min, x_max, y_floor), 2.0 * size)
        points = np.concatenate([points, images])
        owner = np.concatenate([owner, owner[src]])
        kind = np.concatenate([kind, kind[src]])
        mirrored = np.concatenate([mirrored, np.ones(src.size, dtype=bool)])

    origin = points.min(axis=0)
    diagram = _VoronoiDual((points - origin) / size)
    real = (kind == GRAIN) & ~mirrored
    area_pt = diagram.area * size * size
    unbounded_pt = diagram.unbounded
    if bin_bounds is not None:
        _clip_wall_crossings(diagram, origin, size, real, (x_min, x_max, y_floor), area_pt)

    grain_of_real = owner[real]
    cell_area = np.bincount(grain_of_real, weights=area_pt[real], minlength=n)
    unbounded = np.zeros(n, dtype=bool)
    unbounded[grain_of_real[unbounded_pt[real]]] = True
    cell_area[unbounded] = np.inf
    cell_area[excluded] = np.nan

    # Neighbours and surface flags from the ridges (Delaunay edges).
    # Only ridges of real (not mirrored) grain points count: a ridge between a
    # point and a mirror image lies on a wall or outside the bin.
    rp = diagram.ridge_points
    op, oq = owner[rp[:, 0]], owner[rp[:, 1]]
    kp, kq = kind[rp[:, 0]], kind[rp[:, 1]]
    rp_real, rq_real = real[rp[:, 0]], real[rp[:, 1]]
    length = diagram.ridge_length * size
    finite = np.isfinite(length)
    both = rp_real & rq_real & (op != oq) & finite
    at_surface = unbounded.copy()
    bound_p = rp_real & (kq != GRAIN) & (length > 0)
    bound_q = rq_real & (kp != GRAIN) & (length > 0)
    at_surface[op[bound_p]] = True
    at_surface[oq[bound_q]] = True
    at_surface[excluded] = False
    lo = np.minimum(op[both], oq[both]).astype(np.int64)
    hi = np.maximum(op[both], oq[both]).astype(np.int64)
    keys, inv = np.unique(lo * n + hi, return_inverse=True)
    shared = np.bincount(inv, weights=length[both], minlength=keys.size)
    keep = shared > 1e-9 * size
    neighbours = np.column_stack([keys[keep] // n, keys[keep] % n])
    shared = shared[keep]

    grain_area = grain_areas(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = grain_area / cell_area
    phi[excluded] = np.nan
    return SetVoronoiResult(
        phi=phi,
        cell_area=cell_area,
        grain_area=grain_area,
        at_surface=at_surface,
        excluded=excluded,
        neighbours=neighbours.astype(np.int64),
        shared_length=shared,
        points=points,
        point_grain=np.where(kind == GRAIN, owner, -1).astype(np.int64),
        point_kind=kind,
        point_mirrored=mirrored,
        spacing=spacing,
        shrink=float(shrink),
        grain_size=size,
        bin_bounds=None if bin_bounds is None else (x_min, x_max, y_floor),
        _diagram=diagram,
        _origin=origin,
        _scale=size,
    )


class _VoronoiDual:
    """Point Voronoi diagram of ``points`` (p, 2) as the dual of Qhull's Delaunay triangulation.

    Voronoi vertices are the triangles' circumcentres. The cell area of point
    i is the signed sum, over its triangles (i, j, l) taken counter-clockwise,
    of the quadrilateral (p_i, midpoint ij, circumcentre, midpoint il); the
    ridge between i and j joins the circumcentres of the two triangles that
    share edge ij. Identical to scipy.spatial.Voronoi (tested) and about
    1.5x as fast, because Qhull's Voronoi output is not built.

    area : (p,) cell areas (meaningless where unbounded); unbounded : (p,)
    bool, point on the convex hull; ridge_points : (r, 2) int; ridge_length :
    (r,) float (inf for hull edges).
    """

    def __init__(self, points):
        self.points = points
        tri = Delaunay(points, qhull_options="Qbb Qc Qz Q12 Qt")
        simplices = tri.simplices.copy()
        neighbors = tri.neighbors.copy()
        a, b, c = (points[simplices[:, k]] for k in range(3))
        ab, ac = b - a, c - a
        det = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
        flip = det < 0  # make every triangle counter-clockwise
        simplices[flip, 1], simplices[flip, 2] = simplices[flip, 2], simplices[flip, 1].copy()
        neighbors[flip, 1], neighbors[flip, 2] = neighbors[flip, 2], neighbors[flip, 1].copy()
        ab[flip], ac[flip] = ac[flip], ab[flip].copy()
        det = np.abs(det)
        ab2, ac2 = (ab * ab).sum(axis=1), (ac * ac).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):  # flat triangles: inf centres, dropped below
            centre = a + np.column_stack(
                [ac[:, 1] * ab2 - ab[:, 1] * ac2, ab[:, 0] * ac2 - ac[:, 0] * ab2]
            ) / (2.0 * det)[:, None]
        self.simplices, self.circumcentres = simplices, centre
        n = points.shape[0]
        area = np.zeros(n)
        flat = ~np.isfinite(centre).all(axis=1)
        centre[flat] = a[flat]  # zero-area simplices (Qt on degenerate input) contribute nothing
        for k in range(3):
            i, j, l = simplices[:, k], simplices[:, (k + 1) % 3], simplices[:, (k + 2) % 3]
            p = points[i]
            m_ij = 0.5 * (points[j] - p)
            m_il = 0.5 * (points[l] - p)
            q = centre - p
            part = 0.5 * ((m_ij[:, 0] * q[:, 1] - m_ij[:, 1] * q[:, 0]) + (q[:, 0] * m_il[:, 1] - q[:, 1] * m_il[:, 0]))
            part[flat] = 0.0
            area += np.bincount(i, weights=part, minlength=n)
        self.area = area
        self.unbounded = np.zeros(n, dtype=bool)
        self.unbounded[tri.convex_hull.ravel()] = True
        # Ridges: the edge opposite corner k of triangle t is shared with neighbors[t, k].
        t = np.repeat(np.arange(simplices.shape[0]), 3)
        k = np.tile(np.arange(3), simplices.shape[0])
        nb = neighbors.ravel()
        keep = (nb < 0) | (t < nb)
        t, k, nb = t[keep], k[keep], nb[keep]
        self.ridge_points = np.column_stack([simplices[t, (k + 1) % 3], simplices[t, (k + 2) % 3]])
        length = np.full(t.size, np.inf)
        inner = nb >= 0
        length[inner] = np.linalg.norm(centre[t[inner]] - centre[nb[inner]], axis=1)
        self.ridge_length = length
        self._incident = None

    def cell(self, i):
        """Bounded Voronoi cell of point i as a shapely Polygon (scaled coordinates), or None."""
        if self.unbounded[i]:
            return None
        if self._incident is None:
            flat = self.simplices.ravel()
            order = np.argsort(flat, kind="stable")
            self._incident = (order // 3, np.searchsorted(flat[order], np.arange(self.points.shape[0] + 1)))
        tris, ptr = self._incident
        return shapely.MultiPoint(self.circumcentres[tris[ptr[i] : ptr[i + 1]]]).convex_hull


def _clip_wall_crossings(diagram, origin, size, real, bin_bounds, area_pt):
    """Clip (in place) the areas of real cells that cross a wall or the floor.

    With mirrored points this only happens for cells far from any mirrored
    point; it is a safeguard, normally a no-op.
    """
    x_min, x_max, y_floor = ((np.asarray(bin_bounds) - np.r_[origin[0], origin[0], origin[1]]) / size).tolist()
    tol = 1e-9
    cc = diagram.circumcentres
    outside = (cc[:, 0] < x_min - tol) | (cc[:, 0] > x_max + tol) | (cc[:, 1] < y_floor - tol)
    if not outside.any():
        return
    cand = np.unique(diagram.simplices[outside].ravel())
    cand = cand[real[cand] & ~diagram.unbounded[cand]]
    box = shapely.box(x_min, y_floor, x_max, float(np.nanmax(cc[:, 1])) + 1.0)
    for i in cand:
        area_pt[i] = diagram.cell(i).intersection(box).area * size * size


def cell_outlines(result, grains=None):
    """Merged Set Voronoi cell of each grain as a shapely geometry, metres.

    result : SetVoronoiResult.
    grains : (k,) int, grains to build (default all non-excluded grains).
    Returns list of shapely Polygon (or None for unbounded cells), in the
    order of ``grains``, clipped to the bin if there is one. Costs a polygon
    union per grain: use it for figures and small beds.
    """
    diagram, origin, size = result._diagram, result._origin, result._scale
    if grains is None:
        grains = np.nonzero(~result.excluded)[0]
    grains = np.asarray(grains, dtype=np.int64)
    real = (result.point_kind == GRAIN) & ~result.point_mirrored
    idx = np.nonzero(real)[0]
    owner = result.point_grain[idx]
    order = np.argsort(owner, kind="stable")
    idx, owner = idx[order], owner[order]
    starts = np.searchsorted(owner, grains, side="left")
    stops = np.searchsorted(owner, grains, side="right")
    box = None
    if result.bin_bounds is not None:
        x_min, x_max, y_floor = result.bin_bounds
        box = shapely.box(x_min, y_floor, x_max, float(result.points[:, 1].max()) + result.grain_size)
    out = []
    for lo, hi in zip(starts, stops):
        cells = [diagram.cell(i) for i in idx[lo:hi]]
        if any(c is None for c in cells) or not cells:
            out.append(None)
            continue
        merged = shapely.union_all(cells)
        merged = shapely.transform(merged, lambda c: c * size + origin)
        out.append(merged.intersection(box) if box is not None else merged)
    return out
