"""analyze / analyze_many on synthetic impacts, and the metrics JSON schema."""

import copy
import dataclasses
import json
import os

import numpy as np
import pytest

from dfem.analysis import ImpactRecord, analyze, analyze_many, check_metrics, free_surface_profile, measure
from dfem.analysis import report


@pytest.fixture(scope="module")
def analysed(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    return analyze(record, str(out)), str(out)


def test_metrics_follow_the_schema_and_are_written(analysed):
    m, out = analysed
    check_metrics(m)
    with open(os.path.join(out, "metrics.json")) as fh:
        on_disk = json.load(fh)
    check_metrics(on_disk)
    assert on_disk == json.loads(json.dumps(m))
    for name in m["figures"]:
        path = os.path.join(out, name)
        assert os.path.getsize(path) > 1000 and open(path, "rb").read(4) == b"\x89PNG"
    assert set(m["figures"]) == {"packing_map_pre.png", "packing_map_post.png", "packing_histogram.png",
                                 "packing_change_map.png", "strain_contour.png", "skin_depth.png", "stress_map_00.png",
                                 "force_network_00.png", "kinetic_energy.png"}


def test_every_schema_key_is_documented():
    doc = report.__doc__

    def keys(schema):
        for k, v in schema.items():
            yield k
            if isinstance(v, dict):
                yield from keys(v)

    for k in list(keys(report.METRICS_SCHEMA)) + list(report.STRESS_FRAME_SCHEMA):
        assert f"``{k}``" in doc, k


def test_schema_check_rejects_bad_metrics(analysed):
    m, _ = analysed
    missing = copy.deepcopy(m)
    del missing["crater"]["surface_depth_m"]
    with pytest.raises(ValueError, match="surface_depth_m"):
        check_metrics(missing)
    wrong = copy.deepcopy(m)
    wrong["class"]["n_hops"] = 1.5
    with pytest.raises(ValueError, match="n_hops"):
        check_metrics(wrong)
    extra = copy.deepcopy(m)
    extra["impact"]["colour"] = "red"
    with pytest.raises(ValueError):
        check_metrics(extra)


def test_metric_values_match_the_synthetic_impact(analysed, record, synth):
    m, _ = analysed
    r = synth.RADIUS
    assert m["class"]["label"] == "full-stop"
    # Froude: v / sqrt(g r) and with the diameter.
    assert m["impact"]["froude"] == pytest.approx(3.0 / np.sqrt(synth.G * r))
    assert m["impact"]["froude_diameter"] == pytest.approx(3.0 / np.sqrt(synth.G * 2 * r))
    # The track rests with its centre 0.6 r above the surface height at the aim
    # point, 0.5 r downrange: depth = h(x_i + 0.5 r) - (h(x_i) + 0.6 r - r).
    h = free_surface_profile(record.vertices_pre, *record.bin_bounds[:2])
    expected = float(h(0.04 + 0.5 * r) - (h(0.04) - 0.4 * r))
    assert m["crater"]["transient_depth_m"] == pytest.approx(expected, rel=1e-9)
    # The imposed displacement digs a crater in the grain surface too.
    assert 0.0 < m["crater"]["surface_depth_m"] < 0.01
    # Compaction under the crater: mean packing change positive, packing stats sane.
    assert m["packing"]["change"]["mean"] > 0
    assert 0.6 < m["packing"]["pre"]["mean"] < 0.8
    assert m["packing"]["impact_site"]["n_grains"] > 3
    assert m["skin"]["mean_depth_m"] > 0 and len(m["skin"]["x_m"]) == len(m["skin"]["depth_m"])
    assert m["energy"]["kinetic_final_j"] == 0.0
    assert m["stress"]["frames"][0]["n_contacts"] == len(record.fields[0].contacts["normal_force"])


def test_only_restricts_the_work(record, tmp_path):
    m = analyze(record, str(tmp_path), only=("class", "crater"))
    check_metrics(m)
    assert m["packing"] is None and m["skin"] is None and m["stress"] is None and m["energy"] is None
    assert m["figures"] == []
    assert m["class"]["label"] == "full-stop"
    assert sorted(os.listdir(tmp_path)) == ["metrics.json"]
    with pytest.raises(ValueError, match="unknown sections"):
        analyze(record, str(tmp_path), only=("skin-care",))


def test_record_validation(record):
    with pytest.raises(ValueError, match="projectile_radius"):
        ImpactRecord(record.vertices_pre, record.vertices_post, record.track, record.bin_bounds, 30.0, 2.0,
                     projectile_radius=0.01)
    with pytest.raises(ValueError):
        ImpactRecord(record.vertices_pre, record.vertices_post[:-1], record.track, record.bin_bounds, 30.0, 2.0)
    assert record.projectile_radius == record.track.radius


@pytest.fixture(scope="module")
def runs(record_factory):
    recs = [record_factory(label=f"{a}-{v}", angle=a, speed=v, bed_label=b, seed=s, with_fields=False)
            for a in (30.0, 60.0) for v in (2.0, 5.0) for b, s in (("AA", 3), ("BB", 4))]
    return recs, [measure(r, only=("packing", "strain", "crater", "class")) for r in recs]


def test_analyze_many_from_metrics(runs, tmp_path):
    _, metrics = runs
    # Round trip through JSON, as a sweep would read metrics.json files back.
    loaded = [json.loads(json.dumps(m)) for m in metrics]
    figs = analyze_many(loaded, out_dir=str(tmp_path))
    assert set(figs) == {"skin_depth_curves_30deg", "skin_depth_curves_60deg", "depth_versus_speed",
                         "behaviour_map_AA", "behaviour_map_BB", "site_packing_versus_angle", "behaviour_map_uncertain"}
    assert sorted(os.listdir(tmp_path)) == sorted(f"{k}.png" for k in figs)
    # One curve per run of that angle, one MSD + one TCD line per angle, one line per bed.
    assert len(figs["skin_depth_curves_30deg"].axes[0].get_lines()) == 4
    assert len(figs["depth_versus_speed"].axes[0].get_lines()) == 4
    site = figs["site_packing_versus_angle"].axes[0].get_lines()
    assert [line.get_label() for line in site] == ["AA", "BB"]
    aa = [m for m in metrics if m["bed_label"] == "AA" and m["impact"]["angle_deg"] == 30.0]
    expected = np.mean([m["packing"]["impact_site"]["mean_phi"] for m in aa])
    assert site[0].get_ydata()[0] == pytest.approx(expected)
    assert sum(len(c.get_offsets()) for c in figs["behaviour_map_AA"].axes[0].collections) == 4
    # Beds AA and BB share the four cells: the pooled map has one marker per cell (both runs agree).
    pooled = figs["behaviour_map_uncertain"].axes[0]
    assert sorted(tuple(c.get_offsets()[0]) for c in pooled.collections) == [(2.0, 30.0), (2.0, 60.0), (5.0, 30.0),
                                                                              (5.0, 60.0)]
    assert all(c.get_alpha() == 1.0 for c in pooled.collections)


def test_cross_run_figures_name_their_threshold_and_flag_mixed_ones_and_unresolved_runs(runs):
    _, metrics = runs
    thirty = [json.loads(json.dumps(m)) for m in metrics if m["impact"]["angle_deg"] == 30.0]
    thr = thirty[0]["skin"]["threshold"]
    figs = analyze_many(thirty)
    assert f"threshold {thr:.3g}" in figs["skin_depth_curves_30deg"].axes[0].get_title()
    assert f"threshold {thr:.3g}" in figs["depth_versus_speed"].axes[0].get_title()
    # Depths read at two thresholds do not compare: the titles say so.
    thirty[0]["skin"]["threshold"] = 2 * thr
    mixed = analyze_many(thirty)
    for name in ("skin_depth_curves_30deg", "depth_versus_speed"):
        assert "MIXED thresholds" in mixed[name].axes[0].get_title()
    # A run that ended with its class undecided is named as such in the legend.
    thirty[0]["skin"]["threshold"] = thr
    thirty[0]["class"] = {**thirty[0]["class"], "label": "unresolved"}
    flagged = analyze_many(thirty)
    labels = [line.get_label() for line in flagged["skin_depth_curves_30deg"].axes[0].get_lines()]
    assert sum("unresolved" in label for label in labels) == 1
    # ... and its MSD point is drawn hollow, apart from the resolved runs' points.
    lines = {line.get_label(): line for line in flagged["depth_versus_speed"].axes[0].get_lines()}
    hollow = lines["MSD 30 deg, unresolved (disk still moving)"]
    assert hollow.get_markerfacecolor() == "none"
    np.testing.assert_allclose(hollow.get_xdata(), [thirty[0]["impact"]["speed_m_s"]])
    assert len(lines["MSD 30 deg"].get_xdata()) == len(thirty) - 1


def test_analyze_many_writes_figures_of_beds_named_by_paths(runs, tmp_path):
    # Impacts fired with dfem impact carry their bed's file name; a label that is a path
    # (or has characters a file name cannot) still gives one file per bed in out_dir.
    _, metrics = runs
    named = [{**m, "bed_label": "/beds/deep/AA.h5" if m["bed_label"] == "AA" else "bed BB: v2"} for m in metrics]
    figs = analyze_many(named, out_dir=str(tmp_path))
    maps = sorted(k for k in figs if k.startswith("behaviour_map_") and k != "behaviour_map_uncertain")
    assert maps == ["behaviour_map__beds_deep_AA.h5", "behaviour_map_bed_BB__v2"]
    assert sorted(os.listdir(tmp_path)) == sorted(f"{k}.png" for k in figs)


def test_analyze_many_from_records_matches(runs):
    recs, metrics = runs
    from_records = analyze_many(recs[:2])
    from_metrics = analyze_many(metrics[:2])
    assert set(from_records) == set(from_metrics)
    a = from_records["depth_versus_speed"].axes[0].get_lines()[0].get_ydata()
    b = from_metrics["depth_versus_speed"].axes[0].get_lines()[0].get_ydata()
    np.testing.assert_allclose(a, b)


def test_a_miss_without_aim_point_has_null_site_and_no_contact_class(record, tmp_path, synth):
    # The projectile flies over the bed and out of the bin: no contact, no impact point, so no
    # impact site. (Had the record ended with it still over the bed, the class would be open.)
    b = synth.TrackBuilder().start(0.0, 0.1).to(0.08, 0.1, 0.02, contact=False)
    miss = ImpactRecord(record.vertices_pre, record.vertices_post, b.build(), record.bin_bounds, 20.0, 4.0,
                        left_bin=True)
    m = analyze(miss, str(tmp_path), only=("packing", "class", "crater"))
    check_metrics(m)
    assert m["class"]["label"] == "no-contact" and m["class"]["first_contact_time_s"] is None
    still_over = dataclasses.replace(miss, left_bin=False)
    c = analyze(still_over, str(tmp_path / "open"), only=("class",))["class"]
    assert c["label"] == "unresolved" and c["provisional"] == "no-contact"
    assert m["impact"]["impact_x_m"] is None
    assert all(v is None for v in m["packing"]["impact_site"].values())
    assert m["crater"]["transient_depth_m"] == 0.0
    assert m["packing"]["pre"]["mean"] is not None
