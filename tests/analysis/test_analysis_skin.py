"""The skin zone on synthetic displacement fields: a known strained layer gives its depth,
a bed strained everywhere is reported saturated, with no depth, in metrics and figures."""

import dataclasses

import numpy as np
import pytest

from dfem.analysis import Track, measure
from dfem.analysis.report import ImpactRecord, check_metrics
from dfem.analysis.skin import skin_zone
from dfem.analysis.strain import grain_strain

A = 3e-3  # m, grain leg
NX, NY = 40, 20  # cells: a bed 120 mm wide and 60 mm deep
BOUNDS = (0.0, NX * A, 0.0)
THRESHOLD = 3e-4


def lattice():
    """Right-triangle grains, two per square cell of side A, floor at y = 0: (n, 3, 2) m."""
    tris = []
    for i in range(NX):
        for j in range(NY):
            x, y = i * A, j * A
            tris.append([[x, y], [x + A, y], [x, y + A]])
            tris.append([[x + A, y], [x + A, y + A], [x, y + A]])
    return np.array(tris)


def sheared_above(v, y_base, gamma):
    """Simple shear u_x = gamma (y - y_base) above y_base, at rest below: each grain moves
    rigidly with the displacement of its centroid (grains are stiff; the bed deforms)."""
    c = v.mean(axis=1)
    ux = gamma * np.maximum(c[:, 1] - y_base, 0.0)
    w = v.copy()
    w[..., 0] += ux[:, None]
    return w


@pytest.mark.parametrize("depth_cells", [4, 9])
def test_a_sheared_layer_gives_its_depth_within_a_grain(depth_cells):
    v = lattice()
    surface = NY * A
    depth = depth_cells * A
    gamma = 1e-2  # von Mises distortion ~ gamma / sqrt(3) = 5.8e-3, twenty times the threshold
    w = sheared_above(v, surface - depth, gamma)
    eps = grain_strain(v, w).distortion
    skin = skin_zone(w, eps, BOUNDS, threshold=THRESHOLD)
    assert skin.valid and not skin.saturated and skin.reason == ""
    # away from the side walls (where the fit has neighbours on one side only)
    inner = (skin.x > 0.15 * BOUNDS[1]) & (skin.x < 0.85 * BOUNDS[1])
    assert np.abs(skin.depth[inner] - depth).max() <= A
    assert np.mean(skin.depth[inner]) == pytest.approx(depth, abs=A)
    # next to the walls the fit is one-sided and the kink at the layer's base leaks deeper, never shallower
    assert skin.mean_depth >= depth - A
    # the strained fraction is the layer's share of the bed, nowhere near saturation
    assert skin.strained_fraction == pytest.approx(depth / surface, abs=2 * A / surface)


def test_a_bed_strained_everywhere_is_saturated_not_a_depth():
    v = lattice()
    w = sheared_above(v, 0.0, 1e-2)  # the whole bed, floor to surface
    eps = grain_strain(v, w).distortion
    skin = skin_zone(w, eps, BOUNDS, threshold=THRESHOLD)
    assert skin.saturated and not skin.valid
    assert skin.strained_fraction > 0.9 and skin.touches_floor
    assert "above the threshold" in skin.reason and "floor" in skin.reason


def test_a_zone_reaching_the_floor_is_saturated_even_when_most_grains_are_still():
    # a narrow strained column from the surface to the floor: few grains, but bounded by the bin
    v = lattice()
    c = v.mean(axis=1)
    w = v.copy()
    col = np.abs(c[:, 0] - 0.5 * BOUNDS[1]) < 4 * A
    w[col, :, 1] -= 1e-2 * c[col, 1][:, None]  # vertical compression of the column only
    skin = skin_zone(w, grain_strain(v, w).distortion, BOUNDS, threshold=THRESHOLD)
    assert skin.strained_fraction < 0.5
    assert skin.saturated and skin.touches_floor and not skin.valid


def _record(v_pre, v_post):
    n = 3
    track = Track(time=np.linspace(0.0, 1e-2, n), position=np.tile([0.06, 0.2], (n, 1)), velocity=np.zeros((n, 2)),
                  spin=np.zeros(n), in_contact=np.zeros(n, bool), contact_force=np.zeros((n, 2)), radius=8e-3)
    return ImpactRecord(vertices_pre=v_pre, vertices_post=v_post, track=track, bin_bounds=BOUNDS, angle_deg=30.0,
                        speed=2.0)


def test_metrics_give_no_depth_for_a_saturated_zone_and_say_which_threshold():
    v = lattice()
    full = measure(_record(v, sheared_above(v, 0.0, 1e-2)), only=("strain",))
    check_metrics(full)
    s = full["skin"]
    assert s["valid"] is False and s["saturated"] is True and s["reason"]
    assert s["mean_depth_m"] is None and s["max_depth_m"] is None
    assert s["raw_mean_depth_m"] == pytest.approx(NY * A, abs=A)  # what the old report printed as a depth
    assert s["threshold"] == THRESHOLD and s["threshold_source"].startswith("paper")
    layer = measure(_record(v, sheared_above(v, (NY - 5) * A, 1e-2)), only=("strain",), threshold=1e-3,
                    threshold_source="yield.json (test)")
    assert layer["skin"]["valid"] is True and layer["skin"]["mean_depth_m"] == pytest.approx(5 * A, abs=2 * A)
    assert layer["skin"]["threshold"] == 1e-3 and layer["skin"]["threshold_source"] == "yield.json (test)"
    with pytest.raises(ValueError, match="threshold = -1"):
        measure(_record(v, v), only=("strain",), threshold=-1.0)


def test_figures_of_a_saturated_zone_draw_no_lower_line(tmp_path):
    from dfem.analysis import analyze

    v = lattice()
    m = analyze(_record(v, sheared_above(v, 0.0, 1e-2)), tmp_path, only=("strain",), dpi=40)
    assert {"strain_contour.png", "skin_depth.png"} <= set(m["figures"])
    from dfem.analysis import figures

    skin = skin_zone(sheared_above(v, 0.0, 1e-2), grain_strain(v, sheared_above(v, 0.0, 1e-2)).distortion, BOUNDS)
    fig = figures.strain_contour(skin)
    labels = [line.get_label() for line in fig.axes[0].lines]
    assert "skin zone lower boundary" not in labels and "free surface" in labels
    assert any("no skin depth" in t.get_text() for t in fig.axes[0].texts)


def test_the_printed_summary_gives_a_depth_only_for_a_valid_zone():
    from dfem.cli import skin_summary

    v = lattice()
    full = measure(_record(v, sheared_above(v, 0.0, 1e-2)), only=("strain",))["skin"]
    text = skin_summary(full)
    assert text.startswith("skin zone fills the bed (threshold 0.0003, paper") and text.endswith("no depth")
    assert "mm" not in text
    layer = measure(_record(v, sheared_above(v, (NY - 5) * A, 1e-2)), only=("strain",))["skin"]
    assert skin_summary(layer) == f"mean skin depth {1e3 * layer['mean_depth_m']:.2f} mm (threshold 0.0003, paper)"


def compacted(v, strain):
    """The bed shortened vertically by `strain` (u_y = -strain y, the floor at y = 0 still),
    each grain moving rigidly with its centroid."""
    w = v.copy()
    w[..., 1] -= strain * v.mean(axis=1)[:, 1][:, None]
    return w


def test_the_bed_settlement_reads_a_uniform_compaction_and_leaves_out_the_crater_and_its_ejecta():
    from dfem.analysis.skin import bed_settlement

    v = lattice()
    strain, xc, r = 1e-3, 0.5 * BOUNDS[1], 8e-3
    w = compacted(v, strain)
    c = v.mean(axis=1)
    crater = np.abs(c[:, 0] - xc) < 3 * r
    w[crater, :, 1] -= 2e-3 * np.exp(-((c[crater, 0] - xc) / r) ** 2)[:, None]  # a crater, strained far beyond
    top = np.flatnonzero(~crater & (c[:, 1] > (NY - 1) * A))[::7]
    w[top, :, 0] += 2 * A  # ejecta-like grains, moved sideways by more than a grain size
    eps = grain_strain(v, w).distortion
    s = bed_settlement(v, w, eps, BOUNDS, xc, 5 * r)
    assert s.strain == pytest.approx(strain, rel=1e-9)  # the band medians of a linear field lie on it
    assert s.surface_drop == pytest.approx(strain * c[:, 1].max(), rel=0.1)
    assert s.distortion == pytest.approx(2 / 3 * strain, rel=1e-12)  # uniaxial: sqrt(2/3 e':e') = (2/3) |e|
    assert s.median_distortion == pytest.approx(2 / 3 * strain, rel=0.01)  # what the strain measure reads there
    moved_aside = np.zeros(len(v), bool)
    moved_aside[top] = True
    assert s.n_grains == int(((np.abs(c[:, 0] - xc) > 5 * r) & ~moved_aside).sum())
    assert bed_settlement(v, v, eps, BOUNDS, xc, 0.6 * BOUNDS[1]) is None  # no far grains left
    with pytest.raises(ValueError, match="clearance"):
        bed_settlement(v, w, eps, BOUNDS, xc, -1.0)


def test_a_zone_saturated_by_the_bed_compacting_as_a_whole_says_so_in_metrics_and_summary():
    from dfem.cli import skin_summary

    v = lattice()
    # distortion 6.7e-4 everywhere, above the paper's 3e-4, aimed at the bin's middle
    record = dataclasses.replace(_record(v, compacted(v, 1e-3)), aim_x=0.5 * BOUNDS[1])
    m = measure(record, only=("strain",))
    check_metrics(m)
    s = m["skin"]
    assert s["saturated"] and s["mean_depth_m"] is None
    assert s["bed_settlement"]["strain"] == pytest.approx(1e-3, rel=1e-9)
    assert "compacted vertically by 0.001" in s["reason"] and "median distortion of 0.00067" in s["reason"]
    assert "the bed compacted by 0.001" in skin_summary(s)
    still = measure(_record(v, sheared_above(v, (NY - 5) * A, 1e-2)), only=("strain",))["skin"]
    assert still["bed_settlement"] is None  # no impact point (no aim, no contact): not measured
