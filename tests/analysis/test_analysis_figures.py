"""Every figure function, on a small synthetic bed, checked for what it draws."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.colors import LogNorm

from dfem.analysis import figures, froude_number, grain_strain, set_voronoi, skin_zone
from dfem.analysis.stress import normalised_von_mises


@pytest.fixture(scope="module")
def tessellated(record):
    pre = set_voronoi(record.vertices_pre, record.bin_bounds)
    post = set_voronoi(record.vertices_post, record.bin_bounds)
    return pre, post


def polys(ax):
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def test_packing_map(record, tessellated):
    pre, _ = tessellated
    fig = figures.packing_map(record.vertices_pre, pre.phi, pre.valid)
    ax = fig.axes[0]
    assert len(fig.axes) == 2  # the map and its colour bar
    coloured = [c for c in polys(ax) if c.get_array() is not None]
    assert len(coloured) == 1
    np.testing.assert_allclose(coloured[0].get_array(), pre.phi[pre.valid])
    assert coloured[0].norm.vmin == 0.5 and coloured[0].norm.vmax == 1.0
    assert sum(len(c.get_paths()) for c in polys(ax)) == record.vertices_pre.shape[0]
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    assert "packing" in fig.axes[1].get_ylabel()


def test_packing_histogram(tessellated):
    pre, post = tessellated
    fig = figures.packing_histogram(pre.phi, post.phi, pre.valid, post.valid, bins=30)
    ax = fig.axes[0]
    assert len(ax.patches) == 60  # two overlaid histograms of 30 bars
    heights = np.array([p.get_height() for p in ax.patches[:30]])
    assert heights.sum() == np.count_nonzero(pre.valid & (pre.phi >= 0.4) & (pre.phi <= 1.0))
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(texts) == 2 and all("mean" in t and "std" in t for t in texts)
    colours = {tuple(np.round(ax.patches[0].get_facecolor()[:3], 3)), tuple(np.round(ax.patches[-1].get_facecolor()[:3], 3))}
    assert colours == {(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)}  # black pre, red post, as the paper


@pytest.mark.parametrize("limit", [0.087, 0.05])
def test_packing_change_map(record, tessellated, limit):
    pre, post = tessellated
    delta = np.where(pre.valid & post.valid, post.phi - pre.phi, np.nan)
    fig = figures.packing_change_map(record.vertices_post, delta, limit=limit)
    coloured = [c for c in polys(fig.axes[0]) if c.get_array() is not None][0]
    assert coloured.norm.vmin == -limit and coloured.norm.vmax == limit
    assert len(coloured.get_array()) == np.isfinite(delta).sum()


def test_packing_maps_within_the_bin_count_the_grains_that_left_it(record, tessellated):
    # Ejecta thrown over a wall would stretch the map to wherever they fly: with the bin's
    # bounds the axes stay on the bin and a note counts the grains left out.
    pre, post = tessellated
    v = record.vertices_post.copy()
    v[:3, :, 0] += 10.0  # three grains far outside the bin
    x_min, x_max, y_floor = record.bin_bounds
    for fig in (figures.packing_change_map(v, post.phi - pre.phi, bounds=record.bin_bounds),
                figures.packing_map(v, post.phi, bounds=record.bin_bounds)):
        ax = fig.axes[0]
        assert ax.get_xlim() == (x_min, x_max) and ax.get_ylim()[0] == y_floor
        assert [t.get_text() for t in ax.texts] == ["3 grains outside the bin not shown"]
    assert figures.packing_map(v, post.phi).axes[0].get_xlim()[1] > 10.0  # without bounds: every grain
    assert not figures.packing_map(record.vertices_post, post.phi, bounds=record.bin_bounds).axes[0].texts


def test_default_change_limit_is_the_papers():
    import inspect

    assert inspect.signature(figures.packing_change_map).parameters["limit"].default == 0.087


def test_strain_contour(record):
    field = grain_strain(record.vertices_pre, record.vertices_post)
    skin = skin_zone(record.vertices_post, field.distortion, record.bin_bounds)
    fig = figures.strain_contour(skin)
    ax = fig.axes[0]
    assert len(ax.images) == 1
    img = np.ma.filled(ax.images[0].get_array().astype(float), np.nan)
    finite = np.isfinite(skin.distortion_grid)
    np.testing.assert_array_equal(img[finite], (skin.distortion_grid[finite] > skin.threshold).astype(float))
    lines = ax.get_lines()
    assert len(lines) == 2 and all(line.get_color() == "red" for line in lines)
    np.testing.assert_allclose(lines[0].get_ydata(), skin.surface)
    np.testing.assert_allclose(lines[1].get_ydata(), skin.lower)


def test_skin_depth_curves_align_left():
    x = np.linspace(0, 0.1, 50)
    curves = [(f"{v} m/s", x, 0.002 + v * 1e-3 * np.exp(-((x - 0.05) / 0.01) ** 2)) for v in (2, 4, 6)]
    fig = figures.skin_depth_curves(curves)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 3
    for line, (_, _, d) in zip(lines, curves):
        np.testing.assert_allclose(line.get_ydata(), (d - d[0]) * 1e3)  # mm, shifted to start at 0
    assert fig.axes[0].get_ylabel() == "skin depth (mm)"
    raw = figures.skin_depth_curves(curves, align_left=False).axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(raw, curves[0][2] * 1e3)


def test_depth_versus_speed():
    s = np.array([4.0, 2.0, 6.0])
    fig = figures.depth_versus_speed([("30 deg", s, s * 1e-3, s * 2e-3), ("60 deg", s, s * 1.5e-3, s * 3e-3)])
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4
    msd30, tcd30, msd60, tcd60 = lines
    assert msd30.get_marker() == "s" and msd30.get_color() == "red"  # paper: 30 deg red squares
    assert msd60.get_marker() == "o" and msd60.get_color() == "blue"  # 60 deg blue circles
    assert tcd30.get_linestyle() == "--" and tcd60.get_linestyle() == "--"
    assert tcd30.get_marker() == "."  # a series of one speed still shows its TCD
    np.testing.assert_allclose(msd30.get_xdata(), [2.0, 4.0, 6.0])
    np.testing.assert_allclose(tcd60.get_ydata(), np.array([2.0, 4.0, 6.0]) * 3.0)


def test_behaviour_map_markers_and_froude_axis(synth):
    labels = ["ricochet", "roll-out", "full-stop", "roll-out/ricochet", "full-stop/roll-out", "ricochet"]
    angles = [20, 30, 40, 50, 60, 25]
    speeds = [7, 5, 2, 6, 3, 6]
    fig = figures.behaviour_map(angles, speeds, labels, radius=synth.RADIUS, gravity=synth.G)
    ax = fig.axes[0]
    cols = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(cols) == 5
    by_label = {c.get_label(): c for c in cols}
    expected = {  # the paper's Fig. 3 legend
        "ricochet (ric)": ((1, 0, 0), 2),
        "roll-out (ro)": ((0, 0, 1), 1),
        "full stop (fs)": ((0, 0, 0), 1),
        "ro/ric": ((1, 0, 0), 1),
        "fs/ro": ((0, 0, 1), 1),
    }
    for label, (rgb, n) in expected.items():
        c = by_label[label]
        assert len(c.get_offsets()) == n
        np.testing.assert_allclose(c.get_facecolor()[0][:3], rgb)
    assert figures.CLASS_MARKERS["ricochet"]["marker"] == "s" and figures.CLASS_MARKERS["roll-out"]["marker"] == "D"
    assert figures.CLASS_MARKERS["full-stop"]["marker"] == "o"
    np.testing.assert_allclose(by_label["ricochet (ric)"].get_offsets(), [[7, 20], [6, 25]])
    # Froude on the top axis: v -> v / sqrt(g r).
    FigureCanvasAgg(fig).draw()
    top = ax.child_axes[0]
    assert "Froude" in top.get_xlabel()
    np.testing.assert_allclose(top.get_xlim(), np.array(ax.get_xlim()) * froude_number(1.0, synth.RADIUS, synth.G))


def test_stress_map(record):
    fr = record.fields[0]
    fig = figures.stress_map(fr.vertices, fr.stress, 7e9)
    coloured = polys(fig.axes[0])[0]
    assert isinstance(coloured.norm, LogNorm)
    assert (coloured.norm.vmin, coloured.norm.vmax) == (1e-7, 1e-3)
    np.testing.assert_allclose(coloured.get_array(), np.clip(normalised_von_mises(fr.stress, 7e9), 1e-7, None))
    assert "E" in fig.axes[1].get_ylabel()


def test_force_network_map(record):
    fr = record.fields[0]
    fig = figures.force_network_map(fr.vertices, fr.contacts, max_width=4.0)
    lines = [c for c in fig.axes[0].collections if isinstance(c, LineCollection)]
    assert len(lines) == 1
    n = len(fr.contacts["normal_force"])
    assert len(lines[0].get_segments()) == 2 * n  # both grains of every grain-grain contact
    widths = lines[0].get_linewidths()
    assert max(widths) == pytest.approx(4.0)
    fn = np.concatenate([fr.contacts["normal_force"]] * 2)
    np.testing.assert_allclose(widths, 4.0 * fn / fn.max())


def test_kinetic_energy_plot(record):
    fig = figures.kinetic_energy_plot(record.energy_time, record.kinetic)
    (line,) = fig.axes[0].get_lines()
    np.testing.assert_allclose(line.get_ydata(), record.kinetic)
    assert fig.axes[0].get_xlabel() == "time (s)" and fig.axes[0].get_ylabel() == "kinetic energy (J)"


def test_site_packing_versus_angle():
    fig = figures.site_packing_versus_angle([("AA", [60, 20, 40], [0.8, 0.74, 0.76]), ("BB", [20, 40], [0.75, 0.7])])
    a, b = fig.axes[0].get_lines()
    np.testing.assert_allclose(a.get_xdata(), [20, 40, 60])
    np.testing.assert_allclose(a.get_ydata(), [0.74, 0.76, 0.8])
    assert a.get_color() == "red" and b.get_color() == "blue"  # the paper's bed AA red, BB blue
