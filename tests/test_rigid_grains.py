"""Rigid grains on demand: settling phases with rigid grains that end deformable, rigid-grain
beds, and rigid-grain impacts (``settle.rigid_phases``, ``bed.grains_rigid``, ``run.grains_rigid``)."""

import numpy as np
import pytest

from dfem import io
from dfem.impact import impact
from dfem.scene import SceneError, from_dict, from_toml
from dfem.settle import PENALTY_RAMP, settle
from tiny import interrupt_after, tiny_text

# Fall with rigid grains (landed at 5 cm/s rms, about 0.15 s), then the shake with deformable
# ones, cut at MAX_TIME: room for frames after the switch whenever the landing falls.
MAX_TIME = 0.22
RIGID_FALL = {"gravity": {"schedule": "shake"},
              "settle": {"rigid_phases": ["fall"], "rest_speed": 0.05, "max_time": MAX_TIME, "frame_interval": 0.01}}


def edge_lengths(vertices):
    return np.linalg.norm(vertices - np.roll(vertices, -1, axis=1), axis=2)


@pytest.fixture(scope="module")
def rigid_fall_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("rigid") / "bed.h5"
    summary = settle(from_dict(RIGID_FALL, base=from_toml(tiny_text())), path, quiet=True)
    return path, summary


def test_grains_are_rigid_in_the_listed_phases_and_deformable_after(rigid_fall_bed):
    path, s = rigid_fall_bed
    switch = s["phases"]["deformable_from_s"]
    assert switch == s["phases"]["shake_start_s"] and 0.0 < switch < MAX_TIME - 0.02, s["phases"]
    assert s["rigid_phases"] == ["fall"] and s["grains_rigid"] is False
    with io.open_run(path) as b:
        tris = b.model.triangles
        reference = edge_lengths(b.model.nodes0[tris])
        before = [i for i in range(b.n_frames) if b.times[i] < switch]
        after = [i for i in range(b.n_frames) if b.times[i] > switch + 0.005]
        assert len(before) >= 3 and len(after) >= 1
        for i in before:
            f = b.frame(i)
            # A rigid grain keeps its reference shape (round-off) and carries no strain.
            assert np.abs(edge_lengths(f.positions[tris]) - reference).max() < 1e-15
            assert np.abs(f.strain).max() == 0.0
        # Deformable again: loaded grains strain under the bed's weight (well below 1e-3).
        strain = np.abs(b.frame(after[-1]).strain).max()
        assert 1e-9 < strain < 1e-3, strain


def resumed_after_cut(over, tmp_path, monkeypatch, check_checkpoint):
    """The tiny bed of `over` settled with a Ctrl-C at the shake's third progress update,
    its checkpoint passed to `check_checkpoint`, then resumed; returns its path."""
    interrupt_after(monkeypatch, 3, phase="shake")
    cut = tmp_path / "cut.h5"
    scene = from_dict(over, base=from_toml(tiny_text()))
    with pytest.raises(KeyboardInterrupt):
        settle(scene, cut, quiet=False)
    monkeypatch.undo()
    with io.open_run(cut) as run:
        check_checkpoint(run.checkpoint[1])
    settle(scene, cut, quiet=True, resume=True)
    return cut


def assert_same_frames(a_path, b_path):
    with io.open_run(a_path) as a, io.open_run(b_path) as b:
        assert a.n_frames == b.n_frames
        for i in range(a.n_frames):
            assert np.array_equal(a.positions(i), b.positions(i)), i


def test_settling_interrupted_after_the_switch_resumes_to_the_same_bed(rigid_fall_bed, tmp_path, monkeypatch):
    def in_shake(cp):
        assert cp["phase"] == "shake"

    assert_same_frames(rigid_fall_bed[0], resumed_after_cut(RIGID_FALL, tmp_path, monkeypatch, in_shake))


SOFT_FALL = {**RIGID_FALL, "settle": {**RIGID_FALL["settle"], "rigid_penalty_scale": 0.1}}


@pytest.fixture(scope="module")
def soft_fall_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("soft") / "bed.h5"
    summary = settle(from_dict(SOFT_FALL, base=from_toml(tiny_text())), path, quiet=True)
    return path, summary


def step_lengths(path, before=None, after=None):
    """Mean step (s) between the bed's consecutive frames before `before` or after `after` (s)."""
    with io.open_run(path) as b:
        t, n = b.times, b.steps
    keep = [i for i in range(1, len(t)) if (before is None or t[i] < before) and (after is None or t[i - 1] > after)]
    assert len(keep) >= 2, (t, before, after)
    return np.array([(t[i] - t[i - 1]) / (n[i] - n[i - 1]) for i in keep])


def test_a_soft_settling_penalty_lengthens_the_rigid_step_and_is_restored(rigid_fall_bed, soft_fall_bed):
    (plain, p), (soft, s) = rigid_fall_bed, soft_fall_bed
    switch = s["phases"]["deformable_from_s"]
    assert s["phases"]["penalty_ramp_from_s"] == switch == s["phases"]["shake_start_s"], s["phases"]
    soft_scale = SOFT_FALL["settle"]["rigid_penalty_scale"]
    assert s["rigid_penalty_scale"] == soft_scale and p["rigid_penalty_scale"] is None
    assert p["phases"]["penalty_ramp_from_s"] != p["phases"]["penalty_ramp_from_s"]  # NaN: never soft
    # Rigid grains: the step is the contact's, which grows as the penalty's inverse square
    # root (within the multi-contact estimate's changes from frame to frame).
    ratio = step_lengths(soft, before=switch).mean() / step_lengths(plain, before=p["phases"]["deformable_from_s"]).mean()
    assert abs(ratio - np.sqrt(1.0 / soft_scale)) < 0.05 * np.sqrt(1.0 / soft_scale), ratio
    # After the ramp the penalty is the scene's again: the contact limit of the plain bed (to
    # the few per cent its multi-contact estimate moves with the contacts; soft, 3.2 times it).
    assert s["stable_step"]["contact"] == pytest.approx(p["stable_step"]["contact"], rel=0.05)
    assert s["phases"]["penalty_ramp_from_s"] + PENALTY_RAMP < MAX_TIME


def test_settling_interrupted_in_the_penalty_ramp_resumes_to_the_same_bed(soft_fall_bed, tmp_path, monkeypatch):
    def in_ramp(cp):
        # Cut inside the ramp: the resumed run must pick up the penalty of its checkpoint.
        assert cp["phase"] == "shake" and 0.0 < cp["time"] - cp["penalty_from"] < PENALTY_RAMP, dict(cp)

    assert_same_frames(soft_fall_bed[0], resumed_after_cut(SOFT_FALL, tmp_path, monkeypatch, in_ramp))


def test_an_impact_with_rigid_grains_strains_no_grain(rigid_fall_bed, tmp_path):
    path, _ = rigid_fall_bed
    with io.open_run(path) as b:
        scene = from_dict({"projectile": {"angle_deg": 70.0, "speed": 2.0, "aim_x": 0.03}, "run": {"duration": 0.01, "grains_rigid": True},
                           "outputs": {"frame_interval": 0.005}}, base=from_toml(b.scene_text))
        tris, nodes0 = b.model.triangles, b.model.nodes0
    out = tmp_path / "rigid_impact.h5"
    s = impact(path, out, scene, quiet=True)
    assert s["steps"] > 0
    with io.open_run(out) as r:
        grains = r.model.grain_elements
        last = r.frame(-1)
        assert np.abs(last.strain[grains]).max() == 0.0
        assert np.abs(edge_lengths(last.positions[tris]) - edge_lengths(nodes0[tris])).max() < 1e-15
        # The disk itself stays deformable.
        assert np.abs(last.strain[r.model.projectile_elements]).max() > 0.0


def test_a_rigid_grain_bed_stays_rigid_in_its_impacts(tmp_path):
    bed = tmp_path / "rigid_bed.h5"
    s = settle(from_dict({"bed": {"grains_rigid": True}, "settle": {"max_time": 0.02}}, base=from_toml(tiny_text())), bed, quiet=True)
    assert s["grains_rigid"] is True and s["stable_step"]["element"] == float("inf")
    with io.open_run(bed) as b:
        scene = from_dict({"projectile": {"angle_deg": 70.0, "speed": 2.0, "aim_x": 0.03}, "run": {"duration": 0.004},
                           "outputs": {"frame_interval": 0.002}}, base=from_toml(b.scene_text))
    out = tmp_path / "impact.h5"
    impact(bed, out, scene, quiet=True)
    with io.open_run(out) as r:
        assert np.abs(r.frame(-1).strain[r.model.grain_elements]).max() == 0.0


@pytest.mark.parametrize("over, message", [
    ({"settle": {"rigid_phases": ["final"]}}, "settle.rigid_phases = ['final']: must be the first phases of the protocol, in order: "
     "[], ['fall'] or ['fall', 'shake']"),
    ({"settle": {"rigid_phases": ["fall", "fall"]}}, "settle.rigid_phases = ['fall', 'fall']: must be the first phases"),
    # The grains turn deformable once: a rigid shake after a deformable fall is refused
    # (it used to run deformable at the soft penalty, silently).
    ({"settle": {"rigid_phases": ["shake"]}}, "settle.rigid_phases = ['shake']: must be the first phases of the protocol"),
    ({"settle": {"rigid_phases": ["shake", "fall"]}}, "(the grains can turn deformable once, not back)"),
    ({"gravity": {"schedule": "constant"}, "settle": {"rigid_phases": ["fall"]}},
     "the fall and shake phases exist with gravity.schedule = 'shake' only"),
    ({"settle": {"rigid_contact_resolution": 0.0}}, "settle.rigid_contact_resolution = 0.0: must be None or finite and > 0"),
    ({"run": {"grains_rigid": "yes"}}, "run.grains_rigid = 'yes': must be true or false"),
    ({"settle": {"rigid_phases": ["fall"], "rigid_penalty_scale": 0.0}},
     "settle.rigid_penalty_scale = 0.0: must be None or in (0, 1] (a fraction of numerics.penalty_scale)"),
    ({"settle": {"rigid_phases": ["fall"], "rigid_penalty_scale": 3.0}}, "settle.rigid_penalty_scale = 3.0: must be None or in (0, 1]"),
    ({"gravity": {"schedule": "shake"}, "settle": {"rigid_penalty_scale": 0.1}},
     "settle.rigid_penalty_scale = 0.1: applies during settle.rigid_phases, which is empty"),
])
def test_rigid_options_are_checked(over, message):
    with pytest.raises(SceneError) as e:
        from_dict(over, base=from_toml(tiny_text())).validate()
    assert message in str(e.value)


def test_rigid_grains_in_an_impact_on_the_shipped_bed_start_where_the_bed_rests(tmp_path):
    # The shipped bed's checkpoint predates the stored rigid set: the grains made rigid for
    # the impact take their motion from the bed's nodes, not from the pour.
    from importlib.resources import files

    bed = files("dfem") / "data" / "small_bed.h5"
    with io.open_run(bed) as b:
        scene = from_dict({"run": {"duration": 0.001, "grains_rigid": True}, "outputs": {"frame_interval": 0.001},
                           "projectile": {"start_height": 0.01}}, base=from_toml(b.scene_text))
        rest = b.positions(-1)
    out = tmp_path / "rigid_on_shipped.h5"
    impact(bed, out, scene, quiet=True)
    with io.open_run(out) as r:
        moved = np.linalg.norm(r.positions(-1)[: len(rest)] - rest, axis=1)
    # Before the disk arrives (10 mm up) nothing moves more than the bed's own creep.
    assert moved.max() < 1e-6, moved.max()
