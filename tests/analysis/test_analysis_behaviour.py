"""Class probabilities per cell and the full-stop / ricochet boundary, on synthetic result rows."""

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection, PolyCollection

from dfem.analysis import figures
from dfem.analysis.behaviour import behaviour_statistics, cell_statistics
from dfem.analysis.classify import froude_number


def rows_for(angle, speed, classes, bed="AA", **extra):
    """One row per label of `classes` (None: unresolved; "failed": a failed run) at one cell."""
    out = []
    for k, c in enumerate(classes):
        failed = c == "failed"
        out.append(dict(angle_deg=angle, speed_m_s=speed, status="failed" if failed else "ok",
                        **{"class": None if failed else c}, bed=bed, replicate=k, **extra))
    return out


def ladder(angle, p_by_speed, n):
    """At `angle`, for each speed, n runs of which round(p n) ricochet and the rest full stops."""
    rows = []
    for v, p in p_by_speed.items():
        k = round(p * n)
        rows += rows_for(angle, v, ["ricochet"] * k + ["full-stop"] * (n - k))
    return rows


def test_counts_probabilities_majority_and_agreement():
    rows = rows_for(30.0, 4.0, ["ricochet"] * 3 + ["roll-out"] + [None, "unresolved", "failed"], crater_depth_m=0.002)
    rows[0]["crater_depth_m"] = 0.004
    (c,) = cell_statistics(rows)
    # Unresolved and failed runs are counted apart: the probabilities are over the 4 resolved runs.
    assert (c.n, c.n_runs, c.n_unresolved, c.n_failed) == (4, 7, 2, 1)
    assert c.counts == {"ricochet": 3, "roll-out": 1}
    assert c.probability["ricochet"] == 0.75 and c.probability["roll-out"] == 0.25 and c.probability["full-stop"] == 0.0
    assert "unresolved" not in c.probability
    assert c.majority == "ricochet" and c.agreement == 0.75
    assert c.beds == ("AA",)
    d = [0.004, 0.002, 0.002, 0.002]
    assert c.crater_depth_mean_m == pytest.approx(np.mean(d)) and c.crater_depth_std_m == pytest.approx(np.std(d, ddof=1))


def test_a_cell_of_unresolved_and_failed_runs_has_no_class():
    (c,) = cell_statistics(rows_for(70.0, 1.0, [None, "failed"]))
    assert c.n == 0 and c.majority is None and math.isnan(c.agreement) and math.isnan(c.probability["ricochet"])


def test_a_tie_goes_to_the_class_listed_first():
    (c,) = cell_statistics(rows_for(45.0, 3.0, ["roll-out", "ricochet"]))
    assert c.majority == "ricochet" and c.agreement == 0.5


def test_cells_are_grouped_by_angle_and_speed_and_sorted():
    rows = rows_for(60.0, 2.0, ["full-stop"]) + rows_for(30.0, 5.0, ["ricochet"]) + rows_for(30.0, 2.0, ["roll-out"])
    rows += rows_for(30.0, 2.0 + 1e-12, ["roll-out"], bed="BB")  # the same cell up to rounding
    cells = cell_statistics(rows)
    assert [(c.angle_deg, c.speed_m_s) for c in cells] == [(30.0, 2.0), (30.0, 5.0), (60.0, 2.0)]
    assert cells[0].n == 2 and cells[0].beds == ("AA", "BB")


def test_the_boundary_is_where_p_ricochet_crosses_one_half():
    # P = 0, 0.2, 0.6, 1 at 2, 3, 4, 5 m/s: 0.5 is crossed between 3 and 4 m/s, linearly at
    # 3 + (0.5 - 0.2) / (0.6 - 0.2) = 3.75 m/s; 0.25 at 3 + 0.05 / 0.4, 0.75 at 4 + 0.15 / 0.4.
    bm = behaviour_statistics(ladder(30.0, {2.0: 0.0, 3.0: 0.2, 4.0: 0.6, 5.0: 1.0}, 10), n_boot=200)
    (b,) = bm.boundaries
    assert b.side == "inside"
    assert b.speed_m_s == pytest.approx(3.75)
    assert b.p25_m_s == pytest.approx(3.125) and b.p75_m_s == pytest.approx(4.375)
    assert b.low_m_s <= b.speed_m_s <= b.high_m_s and b.low_m_s < b.high_m_s
    assert 3.0 <= b.low_m_s and b.high_m_s <= 5.0


def test_a_wiggle_is_pooled_so_the_boundary_is_one_crossing():
    # Raw P = 0, 0.6, 0.4, 1: the isotonic fit pools 0.6 and 0.4 to 0.5 at 3 and 4 m/s, so the
    # fit reaches 0.5 first at 3 m/s: 2 + (0.5 - 0) / (0.5 - 0) = 3 m/s.
    (b,) = behaviour_statistics(ladder(45.0, {2.0: 0.0, 3.0: 0.6, 4.0: 0.4, 5.0: 1.0}, 5), n_boot=0).boundaries
    np.testing.assert_allclose(b.p_fit, [0.0, 0.5, 0.5, 1.0])
    assert b.speed_m_s == pytest.approx(3.0)


@pytest.mark.parametrize("p, side", [(1.0, "below"), (0.0, "above")])
def test_no_crossing_inside_the_speeds_says_which_side(p, side):
    (b,) = behaviour_statistics(ladder(20.0, {1.0: p, 2.0: p}, 4), n_boot=50).boundaries
    assert math.isnan(b.speed_m_s) and b.side == side and b.boot_found == 0.0


def test_more_replicates_narrow_the_spread_and_unanimous_cells_have_none():
    p = {2.0: 0.0, 3.0: 0.25, 4.0: 0.75, 5.0: 1.0}
    few = behaviour_statistics(ladder(30.0, p, 4), n_boot=400, seed=1).boundaries[0]
    many = behaviour_statistics(ladder(30.0, p, 40), n_boot=400, seed=1).boundaries[0]
    assert few.speed_m_s == pytest.approx(3.5) and many.speed_m_s == pytest.approx(3.5)
    assert (many.high_m_s - many.low_m_s) < 0.6 * (few.high_m_s - few.low_m_s)
    sharp = behaviour_statistics(ladder(30.0, {2.0: 0.0, 3.0: 1.0}, 6), n_boot=100).boundaries[0]
    assert sharp.low_m_s == sharp.high_m_s == sharp.speed_m_s == pytest.approx(2.5)


def test_unresolved_and_failed_runs_do_not_move_the_boundary():
    base = ladder(30.0, {2.0: 0.0, 3.0: 0.2, 4.0: 0.6, 5.0: 1.0}, 10)
    noisy = base + rows_for(30.0, 3.0, [None] * 5) + rows_for(30.0, 4.0, ["failed"] * 5)
    a = behaviour_statistics(base, n_boot=100, seed=3).boundaries[0]
    b = behaviour_statistics(noisy, n_boot=100, seed=3).boundaries[0]
    assert a.speed_m_s == b.speed_m_s and a.low_m_s == b.low_m_s and a.high_m_s == b.high_m_s


def test_roll_out_ricochet_can_count_as_ricochet():
    rows = rows_for(30.0, 2.0, ["full-stop"] * 2) + rows_for(30.0, 3.0, ["roll-out/ricochet"] * 2)
    assert behaviour_statistics(rows, n_boot=0).boundaries[0].side == "above"
    b = behaviour_statistics(rows, ricochet_classes=("ricochet", "roll-out/ricochet"), n_boot=0).boundaries[0]
    assert b.speed_m_s == pytest.approx(2.5)


@pytest.mark.parametrize("row, expect", [
    (dict(angle_deg=30.0, speed_m_s=2.0, status="ok", **{"class": "bounce"}), "class = 'bounce': must be one of"),
    (dict(angle_deg=30.0, speed_m_s=2.0, status="done", **{"class": "ricochet"}), "status = 'done'"),
    (dict(angle_deg=30.0, status="ok", **{"class": "ricochet"}), "missing 'speed_m_s'"),
    (dict(angle_deg=math.nan, speed_m_s=2.0, status="ok", **{"class": "ricochet"}), "must be finite numbers"),
])
def test_a_malformed_row_is_named(row, expect):
    with pytest.raises(ValueError) as e:
        cell_statistics([dict(angle_deg=30.0, speed_m_s=1.0, status="ok", **{"class": "full-stop"}), row])
    assert str(e.value).startswith("rows[1]: ") and expect in str(e.value)
    with pytest.raises(ValueError, match="ricochet_classes"):
        behaviour_statistics([], ricochet_classes=("unresolved",))


def test_the_uncertain_map_shows_majority_agreement_no_class_cells_and_the_boundary(synth):
    rows = ladder(30.0, {2.0: 0.0, 3.0: 0.25, 4.0: 0.75, 5.0: 1.0}, 4)
    rows += rows_for(60.0, 2.0, ["full-stop"] * 3 + ["roll-out"]) + rows_for(60.0, 5.0, ["ricochet"] * 4)
    rows += rows_for(70.0, 1.0, [None, None]) + rows_for(70.0, 2.0, ["failed"])
    fig = figures.behaviour_map_uncertain(rows, radius=synth.RADIUS, gravity=synth.G)
    ax = fig.axes[0]
    pts = [c for c in ax.collections if isinstance(c, PathCollection)]
    at = {tuple(c.get_offsets()[0]): c for c in pts}
    # The majority class's marker, opacity = agreement (3 of 4 at 60 deg, 2 m/s).
    fs = at[(2.0, 60.0)]
    np.testing.assert_allclose(fs.get_facecolor()[0][:3], (0, 0, 0))
    assert fs.get_alpha() == pytest.approx(0.75)
    assert at[(5.0, 60.0)].get_alpha() == pytest.approx(1.0)
    # 3 m/s at 30 deg: 3 of 4 full stops; annotated with the count.
    assert at[(3.0, 30.0)].get_alpha() == pytest.approx(0.75)
    texts = [t.get_text() for t in ax.texts]
    assert "3/4" in texts and "2u" in texts and "1f" in texts
    # No-class cells: their own markers, never a class's.
    assert at[(1.0, 70.0)].get_label() == "unresolved only" and at[(2.0, 70.0)].get_label() == "failed only"
    # The boundary at 30 deg (3.5 m/s) and at 60 deg, with a shaded spread.
    (line,) = [ln for ln in ax.lines if ln.get_label().startswith("boundary")]
    np.testing.assert_allclose(line.get_ydata(), [30.0, 60.0])
    assert line.get_xdata()[0] == pytest.approx(3.5)
    assert any(isinstance(c, PolyCollection) for c in ax.collections)
    FigureCanvasAgg(fig).draw()
    top = ax.child_axes[0]
    assert "Froude" in top.get_xlabel()
    np.testing.assert_allclose(top.get_xlim(), np.array(ax.get_xlim()) * froude_number(1.0, synth.RADIUS, synth.G))
