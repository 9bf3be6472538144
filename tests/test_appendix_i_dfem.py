"""The dfem half of Appendix I (benchmarks/appendix_i_dfem.py): its pour leaves the grains
apart, and its bed of disk or triangle grains runs under gravity without a failure."""

import sys
from pathlib import Path

import numpy as np
import pytest
import shapely

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import appendix_i_dfem as ad  # noqa: E402

D = ad.ai.GRAIN_DIAMETER


@pytest.mark.parametrize("triangles", [False, True])
def test_the_pour_leaves_every_grain_apart_and_inside_the_bin(triangles):
    n, width = 60, 0.03
    extent = 2 * np.sqrt(5.0) / 3 * ad.LEG if triangles else D
    centres, v, turn = ad.pour(n, width, extent, seed=3)
    assert np.allclose(np.hypot(*v.T), 0.05)
    nodes, tris = ad.grain_mesh(centres, turn, 0.5 * D, triangles)
    if triangles:
        shapes = shapely.polygons(nodes[tris])
        # the right triangle of 3 mm legs has the disk's area
        assert shapely.area(shapes) == pytest.approx(0.5 * ad.LEG ** 2)
    else:
        shapes = shapely.buffer(shapely.points(centres), 0.5 * D, quad_segs=32)
    assert shapely.intersects(shapes[:, None], shapes[None, :]).sum() == n  # each only with itself
    assert nodes[:, 0].min() > 0.0 and nodes[:, 0].max() < width and nodes[:, 1].min() > 0.0


@pytest.mark.parametrize("triangles", [False, True])
def test_a_small_bed_falls_without_a_failure(triangles):
    n, width = 40, 0.03
    extent = 2 * np.sqrt(5.0) / 3 * ad.LEG if triangles else D
    centres, v, turn = ad.pour(n, width, extent, seed=1)
    nodes, tris = ad.grain_mesh(centres, turn, 0.5 * D, triangles)
    sim = ad.simulation(nodes, tris, n, 0.5 * D, not triangles, threads=1)
    ad.add_bin(sim, width)
    sim.run_until(0.02)
    x, _ = ad.grain_centres(sim, n)
    assert np.isfinite(x).all() and x[:, 1].min() > 0.0
    assert abs(sim.energies["balance_relative"]) < 0.01
