"""Set Voronoi tessellation: exactness on tilings, convergence, invariances, by-products."""

import numpy as np
import pytest
import shapely
from scipy.spatial import Voronoi, cKDTree

from dfem.analysis import cell_outlines, grain_areas, set_voronoi
from dfem.analysis.geometry import sample_edges
from dfem.analysis.voronoi import _VoronoiDual


def interior_lattice(ij, nx, ny):
    """Lattice sites away from the side walls, the floor and the two top rows."""
    i, j = ij[:, 0], ij[:, 1]
    return (i > 0) & (i < nx - 1) & (j > 0) & (j < ny - 2)


@pytest.mark.parametrize("spacing_fraction", [1.0, 1 / 4, 1 / 16])
@pytest.mark.parametrize("shrink", [1.0, 0.99, 0.9])
def test_translation_tiling_has_the_analytic_packing(synth, spacing_fraction, shrink):
    # One right triangle (legs a) per node of a square lattice of pitch L: the
    # cells of a periodic arrangement with one grain per period are translates
    # that tile the plane, so A_cell = L^2 and phi = (a^2 / 2) / L^2 exactly.
    a, pitch, nx, ny = synth.LEG, 1.3 * synth.LEG, 12, 9
    v, ij = synth.lattice_bed(nx, ny, pitch, origin=(0.1 * a, 0.1 * a))
    res = set_voronoi(v, (0.0, nx * pitch, 0.0), shrink=shrink, spacing=spacing_fraction * a)
    expected = 0.5 * a * a / pitch**2
    inner = interior_lattice(ij, nx, ny)
    assert not res.at_surface[inner].any()
    np.testing.assert_allclose(res.phi[inner], expected, rtol=5e-3)  # issue 4's 0.5 %
    np.testing.assert_allclose(res.phi[inner], expected, rtol=1e-9)  # and in fact exact


def test_two_orientation_tiling_pairs_fill_the_period(synth):
    # Two differently oriented triangles per lattice cell (not related by any
    # symmetry): each one's cell depends on the discretisation, but the two
    # cells of a period tile it, so A_cell(A) + A_cell(B) = L^2 exactly.
    a, pitch, nx, ny = synth.LEG, 2.3 * synth.LEG, 8, 7
    tri_a = synth.right_triangle()
    tri_b = (synth.right_triangle() - a / 3) @ synth.rotation(np.radians(37.0)).T + np.array([1.55, 1.45]) * a
    assert shapely.Polygon(tri_a).distance(shapely.Polygon(tri_b)) > 0.05 * a
    va, ij = synth.lattice_bed(nx, ny, pitch, tri=tri_a, origin=(0.2 * a, 0.2 * a))
    vb, _ = synth.lattice_bed(nx, ny, pitch, tri=tri_b, origin=(0.2 * a, 0.2 * a))
    v = np.concatenate([va, vb])
    inner = interior_lattice(ij, nx, ny)
    singles = []
    for frac in (1 / 2, 1 / 8):
        res = set_voronoi(v, (0.0, nx * pitch, 0.0), spacing=frac * a)
        ca, cb = res.cell_area[: nx * ny], res.cell_area[nx * ny:]
        np.testing.assert_allclose((ca + cb)[inner], pitch**2, rtol=1e-9)
        singles.append(ca[inner][0])
    assert abs(singles[0] - singles[1]) > 1e-4 * pitch**2  # the split itself does depend on the spacing


def _random_gapped_bed(rng, nx, ny, a, pitch, min_gap):
    """Randomly oriented right triangles, one per lattice cell, at least min_gap apart."""
    base = np.array([[0.0, 0.0], [a, 0.0], [0.0, a]]) - a / 3
    polys, out = [], []
    for i in range(nx):
        for j in range(ny):
            while True:
                th = rng.uniform(0, 2 * np.pi)
                rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
                centre = (np.array([i, j]) + 0.5 + rng.uniform(-0.2, 0.2, 2)) * pitch
                t = base @ rot.T + centre
                p = shapely.Polygon(t)
                if t.min() > min_gap and t[:, 0].max() < nx * pitch - min_gap and \
                        all(p.distance(q) > min_gap for q in polys):
                    polys.append(p)
                    out.append(t)
                    break
    return np.array(out)


def _exact_cell_areas(vertices, box, pitch):
    """Exact Set Voronoi cell areas by the definition, rasterised: each pixel of ``box``
    belongs to the grain whose boundary is nearest (points inside a grain are nearest
    to its own boundary), boundaries sampled 8x finer than the pixels."""
    s = sample_edges(vertices, pitch / 8)
    x0, x1, y0, y1 = box
    gx, gy = np.meshgrid(np.arange(x0 + pitch / 2, x1, pitch), np.arange(y0 + pitch / 2, y1, pitch))
    _, k = cKDTree(s.points).query(np.column_stack([gx.ravel(), gy.ravel()]))
    return np.bincount(s.grain[k], minlength=len(vertices)) * pitch * pitch


def test_cell_areas_converge_to_the_exact_set_voronoi(synth):
    a = synth.LEG
    pitch, nx, ny = 1.25 * a, 5, 5
    v = _random_gapped_bed(np.random.default_rng(7), nx, ny, a, pitch, 0.04 * a)
    box = (0.0, nx * pitch, 0.0)
    exact = _exact_cell_areas(v, (0.0, nx * pitch, 0.0, v[:, :, 1].max() + 2 * a), a / 100)
    errors = []
    for frac in (1 / 2, 1 / 4, 1 / 8):
        res = set_voronoi(v, box, shrink=1.0, spacing=frac * a)
        ok = res.valid
        assert ok.sum() >= 12
        errors.append(np.sqrt(np.mean((res.cell_area[ok] / exact[ok] - 1) ** 2)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] > 2.5 * errors[2]
    assert errors[2] < 3e-3
    # The defaults (shrink 0.99, spacing 1/8) stay within 0.5 % of the exact cells.
    res = set_voronoi(v, box)
    ok = res.valid
    np.testing.assert_allclose(res.cell_area[ok], exact[ok], rtol=5e-3)


def test_translating_the_bed_and_bin_changes_nothing(small_bed):
    v, (x0, x1, y0) = small_bed
    ref = set_voronoi(v, (x0, x1, y0))
    shift = np.array([0.37, -0.21])
    moved = set_voronoi(v + shift, (x0 + shift[0], x1 + shift[0], y0 + shift[1]))
    np.testing.assert_array_equal(ref.at_surface, moved.at_surface)
    np.testing.assert_allclose(moved.phi, ref.phi, rtol=1e-9)
    np.testing.assert_array_equal(ref.neighbours, moved.neighbours)


@pytest.mark.parametrize("degrees", [37.0, 90.0, 170.0])
def test_rotating_the_whole_bed_changes_no_interior_cell(small_bed, synth, degrees):
    v, _ = small_bed
    ref = set_voronoi(v, None)
    rot = synth.rotation(np.radians(degrees))
    turned = set_voronoi((v - [0.04, 0.02]) @ rot.T + [1.0, 2.0], None)
    both = ref.valid & turned.valid
    assert both.sum() > 0.6 * len(v)
    np.testing.assert_allclose(turned.phi[both], ref.phi[both], rtol=1e-9)


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_units_do_not_matter(small_bed, scale):
    # Coordinates in metres are small numbers; the result must be scale-free.
    v, bounds = small_bed
    ref = set_voronoi(v, bounds)
    scaled = set_voronoi(v * scale, tuple(b * scale for b in bounds))
    np.testing.assert_allclose(scaled.phi, ref.phi, rtol=1e-9)
    np.testing.assert_allclose(scaled.cell_area, ref.cell_area * scale**2, rtol=1e-9)


def test_dual_cell_areas_equal_scipy_voronoi():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 1, (400, 2))
    dual = _VoronoiDual(pts)
    vor = Voronoi(pts)
    for i in range(len(pts)):
        region = vor.regions[vor.point_region[i]]
        assert (-1 in region) == dual.unbounded[i]
        if -1 not in region:
            assert dual.area[i] == pytest.approx(shapely.MultiPoint(vor.vertices[region]).convex_hull.area, rel=1e-9)


def test_surface_grains_are_flagged_and_the_bulk_is_not(synth):
    pitch, nx, ny = 1.3 * synth.LEG, 10, 8
    v, ij = synth.lattice_bed(nx, ny, pitch)
    res = set_voronoi(v, (0.0, nx * pitch, 0.0))
    assert res.at_surface[ij[:, 1] == ny - 1].all()  # every grain of the top row
    assert not res.at_surface[ij[:, 1] < ny - 2].any()  # nothing below the two top rows
    assert res.valid.sum() == (~res.at_surface).sum()


def test_grains_outside_the_bin_are_excluded(small_bed):
    v, (x0, x1, y0) = small_bed
    v = v.copy()
    v[5] += [x1 + 0.01, 0.0]  # thrown over the right wall
    res = set_voronoi(v, (x0, x1, y0))
    assert res.excluded[5] and np.isnan(res.phi[5]) and not res.valid[5]
    assert res.excluded.sum() == 1
    assert np.isfinite(res.phi[~res.excluded]).all()


def test_cell_outlines_match_areas_and_neighbours(small_bed):
    v, bounds = small_bed
    res = set_voronoi(v, bounds)
    grains = np.arange(0, len(v), 23)
    outlines = cell_outlines(res, grains)
    areas = np.array([o.area for o in outlines])
    np.testing.assert_allclose(areas, res.cell_area[grains], rtol=1e-9)
    # Shared edges: two neighbouring cells share a boundary of the reported
    # length, measured as (perimeter_i + perimeter_j - perimeter(union)) / 2.
    def shared(p, q):
        return 0.5 * (p.length + q.length - shapely.union_all([p, q]).length)

    cells = dict(zip(grains.tolist(), outlines))
    for k in (0, len(res.neighbours) // 2, len(res.neighbours) - 1):
        i, j = res.neighbours[k]
        ci, cj = cell_outlines(res, [i, j])
        assert shared(ci, cj) == pytest.approx(res.shared_length[k], rel=1e-6)
    # Grains that are not neighbours share no edge.
    i = grains[3]
    mates = set(res.neighbours[res.neighbours[:, 0] == i, 1]) | set(res.neighbours[res.neighbours[:, 1] == i, 0])
    near = np.argsort(np.linalg.norm(v.mean(1) - v[i].mean(0), axis=1))[1:15]
    strangers = [g for g in near if g not in mates]
    assert mates and strangers
    ci = cells[i]
    for g in strangers:
        assert shared(ci, cell_outlines(res, [g])[0]) < 1e-9 * res.grain_size
    # Every grain's cell contains the grain, and phi is below one.
    for g, cell in cells.items():
        assert cell.buffer(1e-12).contains(shapely.Polygon(v[g]))
    assert (res.phi[res.valid] < 1).all()


def test_cells_tile_the_bin(small_bed):
    # Sum of all cells = area of the bin up to the line the top points close it
    # with; below the lowest top point every point of the bin belongs to a grain.
    v, bounds = small_bed
    res = set_voronoi(v, bounds)
    x0, x1, y0 = bounds
    outlines = cell_outlines(res)
    union = shapely.union_all([o for o in outlines if o is not None])
    assert union.area == pytest.approx(res.cell_area.sum(), rel=1e-9)
    y_low = v[:, :, 1].max() - 3 * res.grain_size
    band = shapely.box(x0, y0, x1, y_low)
    assert union.intersection(band).area == pytest.approx(band.area, rel=1e-9)


def test_an_obstacle_bounds_the_cells_under_it(small_bed, synth):
    v, bounds = small_bed
    free = set_voronoi(v, bounds)
    top = v[:, :, 1].max()
    centre = np.array([0.04, top + synth.RADIUS - 0.2 * synth.LEG])  # sits slightly in the bed
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    disk = centre + synth.RADIUS * np.column_stack([np.cos(t), np.sin(t)])
    inside = shapely.Polygon(disk)
    kept = np.array([not inside.intersects(shapely.Polygon(g)) for g in v])
    held = set_voronoi(v[kept], bounds, obstacles=[disk])
    plain = set_voronoi(v[kept], bounds)
    changed = ~np.isclose(held.cell_area, plain.cell_area, rtol=1e-12)
    assert changed.any()
    assert held.at_surface[changed].all()  # every grain the disk touches is flagged
    assert (held.cell_area[changed] <= plain.cell_area[changed] * (1 + 1e-12)).all()
    assert free.n_grains == len(v)


def test_grain_areas_are_unsigned(synth):
    t = synth.right_triangle()
    v = np.stack([t, t[::-1]])  # counter-clockwise and clockwise
    np.testing.assert_allclose(grain_areas(v), 0.5 * synth.LEG**2)
