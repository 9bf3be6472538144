"""Impacts defined at contact: the ballistic launch, checked against its theory and in the engine.

The disk must reach the bed at the aim point with the requested speed and angle
(``projectile.launch_at = "contact"``), with an initial velocity or with the
reference study's 1 ms impulse, under gravity; the ``"start"`` mode keeps the
study's straight-line set-up. The engine runs use a tiny bed (about 100 grains,
settled under constant gravity for 0.3 s with mass scaling, still to 1e-6 m/s
rms) and stop a few milliseconds after the contact.
"""

import math

import numpy as np
import pytest

from dfem import io
from dfem.bed import touch_height
from dfem.impact import aim_from_start, contact_velocity, impact
from dfem.projectile import launch, rise_time
from dfem.scene import SceneError, from_dict, from_toml, preset
from dfem.settle import settle
from tiny import interrupt_after

G = 9.81

# The tiny bed is settled with mass scaling 4 and unloaded to rest under its true weight (a bed
# still moving would move its surface under the planned touch; the impact warns of the scaling).
pytestmark = pytest.mark.filterwarnings("ignore:.*mass scaling:RuntimeWarning")

TINY = """
preset = "small"
[bed]
width = 0.06
depth = 0.01
[gravity]
schedule = "constant"
[settle]
max_time = 0.6
mass_scaling = 4.0
frame_interval = 0.05
[numerics]
threads = 2
[effects]
stress_output = false
"""


def scene(angle, speed, kind="velocity", at="contact", **projectile):
    return from_dict({"projectile": {"angle_deg": angle, "speed": speed, "launch": kind, "launch_at": at,
                                     "aim_x": 0.1, **projectile}}, base=preset("small"))


def fly(plan, scene_, t):
    """Centre and velocity a time t after t = 0, integrated by hand: the impulse phase (constant
    acceleration a - g for launch_duration from rest) and then free flight under g."""
    p = scene_.projectile
    x0, v0, a = np.array(plan.start), np.array(plan.velocity), np.array(plan.acceleration)
    g = np.array([0.0, -plan.gravity])
    if p.launch == "impulse":
        T = p.launch_duration
        x0 = x0 + 0.5 * (a + g) * T * T
        v0 = (a + g) * T
        t = t - T
    return x0 + v0 * t + 0.5 * g * t * t, v0 + g * t


@pytest.mark.parametrize("kind", ["velocity", "impulse"])
@pytest.mark.parametrize("angle, speed", [(20.0, 1.0), (45.0, 3.0), (70.0, 7.0), (90.0, 2.0), (30.0, 0.5)])
def test_the_path_reaches_the_touch_point_with_the_requested_velocity(angle, speed, kind):
    # Integrate the launch forward (by hand, not with the formulas of dfem.projectile) to the
    # flight time it reports: the centre must be at the touch point with v = V (cos t, -sin t).
    sc = scene(angle, speed, kind)
    touch_y = 0.05 + sc.projectile.diameter / 2 + 1.0e-4
    plan = launch(sc, 0.05, touch_y)
    t_end = plan.flight_time + (sc.projectile.launch_duration if kind == "impulse" else 0.0)
    x, v = fly(plan, sc, t_end)
    th = math.radians(angle)
    np.testing.assert_allclose(x, [0.1, touch_y], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, [speed * math.cos(th), -speed * math.sin(th)], rtol=0, atol=1e-12)
    # Where the free flight begins the disk is start_height above the touch point, or at the apex
    # of a path that never rises that high (V^2 sin^2 / 2g).
    apex = (speed * math.sin(th)) ** 2 / (2 * G)
    assert plan.start_gap == pytest.approx(min(sc.projectile.start_height, apex), rel=1e-9)
    if kind == "impulse":  # starts at rest: the velocity change of the impulse is v1 + g T
        assert np.hypot(*plan.acceleration) * sc.projectile.launch_duration > 0


def test_without_gravity_the_path_is_straight():
    sc = from_dict({"effects": {"gravity": False}}, base=scene(20.0, 1.0))
    plan = launch(sc, 0.05)
    th = math.radians(20.0)
    assert plan.gravity == 0.0
    assert plan.velocity == pytest.approx((math.cos(th), -math.sin(th)), abs=1e-15)
    assert plan.start_gap == pytest.approx(sc.projectile.start_height)
    assert rise_time(1.0, 20.0, 0.0, 0.0) == 0.0


def test_the_start_mode_is_the_straight_line_set_up():
    # launch_at = "start": start_height above the surface on the straight line through the aim
    # point at the launch velocity; with the impulse half the launch distance further back.
    for kind in ("velocity", "impulse"):
        sc = scene(20.0, 1.0, kind, at="start", aim_x=0.13)
        p, r, th = sc.projectile, sc.projectile.diameter / 2, math.radians(20.0)
        d = np.array([math.cos(th), -math.sin(th)])
        back = p.start_height / math.sin(th) + (0.5 * p.speed * p.launch_duration if kind == "impulse" else 0.0)
        plan = launch(sc, 0.05)
        np.testing.assert_allclose(plan.start, np.array([0.13, 0.05 + r]) - back * d, rtol=0, atol=1e-15)
        np.testing.assert_allclose(plan.velocity, p.speed * d, rtol=0, atol=1e-15)
        if kind == "impulse":
            np.testing.assert_allclose(plan.acceleration, p.speed / p.launch_duration * d, rtol=1e-15)


def test_a_start_outside_the_bin_is_named():
    with pytest.raises(ValueError, match="outside the bin"):
        launch(scene(20.0, 1.0, aim_x=0.02), 0.05)


def _shipped_bed():
    from importlib.resources import files

    with io.open_run(files("dfem") / "data" / "small_bed.h5") as b:
        return from_toml(b.scene_text), b.grain_vertices(-1)


@pytest.mark.parametrize("at", ["start", "contact"])
@pytest.mark.parametrize("kind", ["velocity", "impulse"])
def test_a_fixed_start_moves_the_aim_with_the_angle(at, kind):
    # projectile.start_x: every shot leaves from one x (the reference study's set-up), so its
    # aim moves downrange as the angle flattens, by start_height / tan(angle) on the straight path.
    base, vertices = _shipped_bed()
    aims = []
    for angle in (20.0, 30.0, 45.0, 60.0, 70.0):
        sc = from_dict({"projectile": {"angle_deg": angle, "speed": 3.0, "launch": kind, "launch_at": at,
                                       "aim_x": None, "start_x": 0.03}}, base=base)
        p, th = sc.projectile, math.radians(angle)
        aim, (plan, *_rest) = aim_from_start(sc, vertices)
        vx, impulse = p.speed * math.cos(th), p.launch_duration if kind == "impulse" else 0.0
        if at == "start":
            # The straight path through the aim point, start_height above it (and half the
            # impulse's run further back).
            run = p.start_height / math.tan(th)
        else:
            # The ballistic path that rises start_height from the touch in rise_time.
            run = vx * rise_time(p.speed, angle, G, p.start_height)
        assert aim - 0.03 == pytest.approx(run + 0.5 * vx * impulse, abs=1e-12)
        assert abs(plan.start[0] - 0.03) < 1e-12
        aims.append(aim)
    assert all(a > b for a, b in zip(aims, aims[1:])), aims


def test_a_fixed_start_that_cannot_be_is_named():
    base, vertices = _shipped_bed()
    with pytest.raises(SceneError, match="start_x .* and projectile.aim_x"):
        from_dict({"projectile": {"aim_x": 0.05, "start_x": 0.03}}, base=base)
    with pytest.raises(SceneError, match="start_x = 0.2: must be inside the bin"):
        from_dict({"projectile": {"aim_x": None, "start_x": 0.2}}, base=base)
    shallow = from_dict({"projectile": {"angle_deg": 10.0, "aim_x": None, "start_x": 0.12}}, base=base)
    with pytest.raises(ValueError, match="the path meets the surface at x = .* outside the bin"):
        aim_from_start(shallow, vertices)
    wall = from_dict({"projectile": {"aim_x": None, "start_x": 0.005}}, base=base)
    with pytest.raises(ValueError, match="left edge"):
        aim_from_start(wall, vertices)


def test_touch_height_is_exact_for_an_edge_and_a_vertex():
    r = 0.008
    flat = np.array([[[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]]])
    assert touch_height(flat, 0.3, r) == pytest.approx(r, abs=1e-15)
    # a lone corner at (3 mm, 1 mm): touched by the disk's lower arc, y + sqrt(r^2 - u^2)
    spike = np.array([[[0.003, 0.001], [0.003, -0.01], [0.0031, -0.01]]])
    assert touch_height(spike, 0.0, r) == pytest.approx(0.001 + math.sqrt(r * r - 0.003**2), rel=1e-12)
    # a 45 degree slope y = x: tangent where the circle's normal is perpendicular to it, r sqrt(2)
    slope = np.array([[[-0.05, -0.05], [0.05, 0.05], [0.05, -0.05]]])
    assert touch_height(slope, 0.0, r) == pytest.approx(r * math.sqrt(2.0), rel=1e-12)
    assert math.isnan(touch_height(flat + [5.0, 0.0], 0.0, r))


def test_contact_velocity_advances_the_last_free_sample_ballistically():
    # A free fall sampled at 1 ms that reaches touch_y = 0 between samples 3 and 4.
    t = np.arange(6) * 1e-3
    y0, vy0 = 0.01, -3.0
    y = y0 + vy0 * t - 0.5 * G * t * t
    pos = np.column_stack([t, y])
    vel = np.column_stack([np.ones(6), vy0 - G * t])
    contact = y <= 0.0
    tc, v = contact_velocity(t, pos, vel, contact, 0.0, G)
    t_exact = (vy0 + math.sqrt(vy0 * vy0 + 2 * G * y0)) / G  # y0 + vy0 t - g t^2/2 = 0
    assert tc == pytest.approx(t_exact, rel=1e-12)
    assert v[1] == pytest.approx(vy0 - G * t_exact, rel=1e-12) and v[0] == 1.0
    assert math.isnan(contact_velocity(t, pos, vel, np.zeros(6, bool), 0.0, G)[0])


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("bed") / "tiny_settled_bed.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


SHOTS = {(20.0, 1.0): dict(start_height=0.003, duration=0.0125), (70.0, 7.0): dict(start_height=0.022, duration=0.0045)}


@pytest.mark.parametrize("angle, speed", list(SHOTS))
def test_a_touch_shorter_than_a_track_sample_is_the_first_contact(tiny_bed, tmp_path, angle, speed):
    """Samples 0.5 ms apart: the disk's first touches of the grains end between two samples, so
    touching at a sample instant misses them (the 20 deg shot then reads no contact at all, the 70
    deg one 66.3 deg and 5.6 m/s). A sample marks contact when the disk's velocity changed by
    more than gravity's since the last one."""
    shot = SHOTS[(angle, speed)]
    sc = from_dict({"projectile": {"angle_deg": angle, "speed": speed, "aim_x": 0.04, "start_height": shot["start_height"]},
                    "run": {"duration": shot["duration"]}, "outputs": {"frame_interval": 0.02, "track_interval": 5e-4}},
                   base=from_toml(TINY))
    s = impact(tiny_bed, tmp_path / "shot.h5", sc, quiet=True)
    assert s["first_contact_s"] is not None, s["stop_reason"]
    assert abs(s["angle_at_contact_deg"] - angle) < 0.5, s
    assert abs(s["speed_at_contact_m_s"] / speed - 1) < 0.01, s


@pytest.mark.parametrize("kind", ["velocity", "impulse"])
@pytest.mark.parametrize("angle, speed", list(SHOTS))
def test_the_disk_reaches_the_bed_at_the_requested_angle_and_speed(tiny_bed, tmp_path, angle, speed, kind):
    shot = SHOTS[(angle, speed)]
    sc = from_dict({"projectile": {"angle_deg": angle, "speed": speed, "launch": kind, "aim_x": 0.04,
                                   "start_height": shot["start_height"]},
                    "run": {"duration": shot["duration"] + (1e-3 if kind == "impulse" else 0.0)},
                    "outputs": {"frame_interval": 0.02}}, base=from_toml(TINY))
    out = tmp_path / "shot.h5"
    s = impact(tiny_bed, out, sc, quiet=True)
    assert s["first_contact_s"] is not None, s["stop_reason"]
    assert abs(s["angle_at_contact_deg"] - angle) < 0.5, s
    assert abs(s["speed_at_contact_m_s"] / speed - 1) < 0.01, s
    assert s["impact_angle_deg"] == s["angle_at_contact_deg"]
    # Stopped by the duration a few ms after the contact: the class is not decided yet.
    assert s["stop_reason"].startswith("duration") and s["class"] == "unresolved" and s["class_reason"]
    assert math.hypot(*s["impact_velocity_m_s"]) == pytest.approx(s["speed_at_contact_m_s"], rel=1e-12)
    # The track itself: the last sample before contact is on the requested path (less than one
    # sample interval, g dt, from the contact velocity).
    with io.open_run(out) as run:
        tr = run.track
        i = int(np.argmax(np.asarray(tr["in_contact"]))) - 1
        v = np.asarray(tr["velocity"][i])
        dt = sc.outputs.track_interval
    assert abs(math.degrees(math.atan2(-v[1], v[0])) - angle) < 0.5
    assert abs(np.hypot(*v) / speed - 1) < 0.01 + G * dt / speed


def test_the_start_mode_launches_on_the_straight_line_in_the_engine(tiny_bed, tmp_path):
    # launch_at = "start": the first sample is the launch itself, V along the nominal angle,
    # and gravity then steepens the path, so the disk reaches the bed steeper and faster.
    sc = from_dict({"projectile": {"angle_deg": 70.0, "speed": 3.0, "launch_at": "start", "aim_x": 0.04},
                    "run": {"duration": 0.012}, "outputs": {"frame_interval": 0.02}}, base=from_toml(TINY))
    s = impact(tiny_bed, tmp_path / "start.h5", sc, quiet=True)
    with io.open_run(tmp_path / "start.h5") as run:
        v0, x0 = np.asarray(run.track["velocity"][0]), np.asarray(run.track["position"][0])
    th = math.radians(70.0)
    np.testing.assert_allclose(v0, [3.0 * math.cos(th), -3.0 * math.sin(th)], rtol=1e-12)
    r = sc.projectile.diameter / 2
    back = sc.projectile.start_height / math.sin(th)
    np.testing.assert_allclose(x0, [0.04 - back * math.cos(th), s["surface_y_m"] + r + sc.projectile.start_height],
                               rtol=0, atol=1e-9)
    assert s["angle_at_contact_deg"] > 70.0 and s["speed_at_contact_m_s"] > 3.0


def test_a_shot_from_a_fixed_start_starts_there_in_the_engine(tiny_bed, tmp_path):
    sc = from_dict({"projectile": {"angle_deg": 60.0, "speed": 3.0, "launch_at": "start", "aim_x": None, "start_x": 0.02},
                    "run": {"duration": 0.012}, "outputs": {"frame_interval": 0.02}}, base=from_toml(TINY))
    s = impact(tiny_bed, tmp_path / "fixed.h5", sc, quiet=True)
    with io.open_run(tmp_path / "fixed.h5") as run:
        x0, attrs = np.asarray(run.track["position"][0]), dict(run.track.attrs)
    assert x0[0] == pytest.approx(0.02, abs=1e-9) and attrs["start_x"] == pytest.approx(0.02, abs=1e-9)
    assert attrs["aim_x"] == pytest.approx(0.02 + sc.projectile.start_height / math.tan(math.radians(60.0)), abs=1e-12)
    assert s["first_contact_s"] is not None


def test_an_impact_scene_that_changes_the_beds_materials_is_refused(tiny_bed, tmp_path):
    # The bed rests under its own materials: a scene with other grain density or friction would
    # fire into a bed out of equilibrium. Refused, naming each field with both values.
    sc = from_dict({"materials": {"friction": 0.3, "grain": {"density": 3000.0}}}, base=from_toml(TINY))
    with pytest.raises(ValueError) as e:
        impact(tiny_bed, tmp_path / "x.h5", sc, quiet=True)
    msg = str(e.value)
    bed = from_toml(TINY).materials
    assert f"materials.friction = 0.3 (the bed has {bed.friction!r})" in msg
    assert f"materials.grain.density = 3000.0 (the bed has {bed.grain.density!r})" in msg
    assert "restitution" not in msg and "settle a bed with these materials" in msg
    assert not (tmp_path / "x.h5").exists()
    # The disk's material is the impact's own: no refusal.
    ok = from_dict({"materials": {"disk": {"density": 7800.0}}, "projectile": {"aim_x": 0.04, "speed": 7.0, "angle_deg": 70.0},
                    "run": {"duration": 1e-3}}, base=from_toml(TINY))
    assert impact(tiny_bed, tmp_path / "steel.h5", ok, quiet=True)["first_contact_s"] is None


def test_a_run_ends_when_its_ricochet_is_decided_and_the_file_says_the_same(tiny_bed, tmp_path):
    # 25 deg at 6 m/s, from 1 mm above the bed, skips off the tiny bed: the run stops once the flight has gone a diameter
    # (the classifier's ricochet rule), well before run.duration, and the summary's class is
    # what the analysis reads from the stored track.
    from dfem.analysis.classify import classify_impact
    from dfem.analysis.geometry import free_surface_profile
    from dfem.records import impact_record

    over = {"projectile": {"angle_deg": 25.0, "speed": 6.0, "aim_x": 0.02, "start_height": 0.001},
            "run": {"duration": 0.05}, "outputs": {"frame_interval": 0.05}}
    s = impact(tiny_bed, tmp_path / "skip.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    assert s["stop_reason"].startswith("ricochet") and s["class"] == "ricochet"
    assert s["simulated_time_s"] < 0.05
    rec = impact_record(tmp_path / "skip.h5")
    x0, x1, _ = rec.bin_bounds
    c = classify_impact(rec.track, free_surface_profile(rec.vertices_pre, x0, x1), gravity=rec.gravity)
    assert c.label == "ricochet" and c.reason == s["class_reason"]
    # With the stop off it flies on (and lands or leaves) until another stop or the duration.
    over["run"].update(stop_at_ricochet=False, duration=s["simulated_time_s"] + 0.002)
    s2 = impact(tiny_bed, tmp_path / "on.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    assert not s2["stop_reason"].startswith("ricochet") and s2["simulated_time_s"] > s["simulated_time_s"]


def test_an_impact_interrupted_in_flight_resumes_to_the_same_track_and_stop(tiny_bed, tmp_path, monkeypatch):
    # Interrupted while the 25 deg / 6 m/s shot is airborne (the checkpoint then holds the flight
    # in progress) and an impulse launch (re-applied on resume): the resumed run stops at the same
    # sample, for the same reason, with the same track and summary class.
    over = {"projectile": {"angle_deg": 25.0, "speed": 6.0, "aim_x": 0.02, "start_height": 0.001, "launch": "impulse"},
            "run": {"duration": 0.05}, "outputs": {"frame_interval": 0.05}}
    sc = from_dict(over, base=from_toml(TINY))
    whole = impact(tiny_bed, tmp_path / "whole.h5", sc, quiet=True)
    with io.open_run(tmp_path / "whole.h5") as run:
        tr = run.track
        contact = np.asarray(tr["in_contact"])
        i0 = int(np.argmax(contact))
        airborne = [i for i in range(i0 + 5, len(contact)) if not contact[i - 4:i + 1].any()]
    assert airborne, "the shot never flew"
    interrupt_after(monkeypatch, airborne[0])
    with pytest.raises(KeyboardInterrupt):
        impact(tiny_bed, tmp_path / "cut.h5", sc, quiet=False)
    monkeypatch.undo()
    with io.open_run(tmp_path / "cut.h5") as run:
        assert int(run.checkpoint[1]["free_run"]) > 0  # stopped in flight
    again = impact(tiny_bed, tmp_path / "cut.h5", quiet=True, resume=True)
    assert again["stop_reason"] == whole["stop_reason"] and again["class"] == whole["class"] == "ricochet"
    with io.open_run(tmp_path / "whole.h5") as x, io.open_run(tmp_path / "cut.h5") as y:
        for k in x.track:
            assert np.array_equal(x.track[k], y.track[k]), k


def _floor(x0=-0.05, x1=0.05, n=50):
    """A row of flat triangles whose tops are the line y = 0 (m)."""
    xs = np.linspace(x0, x1, n + 1)
    return np.array([[[a, -0.002], [b, -0.002], [b, 0.0]] for a, b in zip(xs[:-1], xs[1:])] +
                    [[[a, -0.002], [b, 0.0], [a, 0.0]] for a, b in zip(xs[:-1], xs[1:])])


def _outline(r=0.008, n=16, turn=0.0):
    a = np.radians(-90.0 + turn) + 2 * np.pi * np.arange(n) / n
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _path(angle=20.0, speed=1.0, height=0.003, r=0.008):
    from dfem.projectile import rise_time

    th = math.radians(angle)
    return (0.0, r), (speed * math.cos(th), -speed * math.sin(th)), rise_time(speed, angle, G, height)


def test_first_touch_finds_the_grain_in_the_way_and_the_polygon_s_own_touch():
    import shapely

    from dfem.bed import first_touch
    from dfem.projectile import ballistic_state

    from dfem.projectile import outline

    # The shipped disk's outline is that 16-gon: a vertex at the bottom, all on the radius.
    disk = outline(preset("small"))
    r = 0.5 * preset("small").projectile.diameter
    assert len(disk) == 16 and np.allclose(np.hypot(*disk.T), r) and np.allclose(disk[np.argmin(disk[:, 1])], [0.0, -r])
    touch, vt, tau = _path()
    # On a flat floor a 16-gon with a vertex at the bottom touches where the circle would.
    assert abs(first_touch(_floor(), touch, vt, G, tau, _outline())) * 1.0 < 1e-8
    # Turned by half a side, its lowest point is r (1 - cos 11.25 deg) = 154 um higher: it
    # reaches y = 0 later, where the path has come down by that much.
    u = first_touch(_floor(), touch, vt, G, tau, _outline(turn=11.25))
    (xc, yc), _ = ballistic_state(touch, vt, G, u)
    assert u < 0 and yc == pytest.approx(0.008 * math.cos(math.radians(11.25)), abs=1e-8)
    # A grain standing 2 mm up, 6 mm before the aim point, is met first, on its apex.
    bump = np.array([[[-0.008, 0.0], [-0.004, 0.0], [-0.006, 0.002]]])
    beds = np.concatenate([_floor(), bump])
    u = first_touch(beds, touch, vt, G, tau, _outline())
    assert u > 0
    (xc, yc), _ = ballistic_state(touch, vt, G, u)
    disk = shapely.Polygon(np.array([xc, yc]) + _outline())
    assert disk.distance(shapely.Polygon(bump[0])) < 1e-8
    assert disk.distance(shapely.union_all([shapely.Polygon(t) for t in _floor()])) > 1e-5


def test_a_run_can_go_on_until_the_bed_is_at_rest_and_keeps_the_class_it_decided(tiny_bed, tmp_path):
    # The same ricochet, now with run.bed_rest_speed: the class is decided at the same sample,
    # the run goes on until the bed is still (or the duration), and the analysis of the longer
    # file reads the class from the track up to the decision.
    from dfem.analysis import measure
    from dfem.records import impact_record

    over = {"projectile": {"angle_deg": 25.0, "speed": 6.0, "aim_x": 0.02, "start_height": 0.001},
            "run": {"duration": 0.05}, "outputs": {"frame_interval": 0.05}}
    stopped = impact(tiny_bed, tmp_path / "stop.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    over["run"]["bed_rest_speed"] = 2e-3
    s = impact(tiny_bed, tmp_path / "rest.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    assert s["decided_at_s"] == stopped["simulated_time_s"]
    assert s["class"] == stopped["class"] == "ricochet" and s["class_reason"] == stopped["class_reason"]
    assert s["class_decided_by"] == stopped["stop_reason"]
    assert s["stop_reason"].startswith(stopped["stop_reason"] + "; ")
    assert s["simulated_time_s"] > stopped["simulated_time_s"]
    if "then the bed at rest" in s["stop_reason"]:
        assert s["bed_rms_speed_at_end_m_s"] < 2e-3
    else:
        assert "before the bed came to rest" in s["stop_reason"] and s["simulated_time_s"] >= 0.05
    assert isinstance(s["grains_out_of_bin"], int) and s["grains_out_of_bin"] >= 0
    m = measure(impact_record(tmp_path / "rest.h5"), only=["class"])
    assert m["class"]["label"] == "ricochet" and m["class"]["reason"] == s["class_reason"]


def test_grains_thrown_over_a_wall_are_not_the_bed_whose_rest_is_awaited():
    # A grain that left the bin falls for ever: counted, it would keep the bed's rms speed
    # up (one grain of 8,533 falling for 0.2 s is 0.02 m/s rms) and no run would end at rest.
    from types import SimpleNamespace

    from dfem.analysis.geometry import inside_bin
    from dfem.settle import rms_speed

    x = np.array([[0.01, 0.05], [0.15, 0.02], [-0.02, -0.3], [0.21, -1.0], [0.2, 0.4]])
    v = np.array([[1e-5, 0.0], [0.0, -1e-5], [0.0, -3.0], [0.5, -4.0], [0.0, -1e-5]])
    sim = SimpleNamespace(positions=x, velocities=v)
    masses = np.array([1.0, 2.0, 1.0, 1.0, 1.0])
    # the walls at x = 0 and 0.2 (a wall's own line is inside); above the bin counts
    np.testing.assert_array_equal(inside_bin(x, (0.0, 0.2, -math.inf)), [True, True, False, False, True])
    assert rms_speed(sim, masses, 0.2) == pytest.approx(1e-5)
    assert rms_speed(sim, masses) > 1.0  # all nodes


def test_the_closed_form_flight_ends_clear_of_the_grains_and_the_bin():
    # A floor of grains with its top at y = 1 cm in a 10 cm bin, the shipped disk's 16-gon (r = 8 mm),
    # a gap of 0.5 mm: the flight ends at a distance in [gap / 2, gap), and is clear before it.
    import shapely

    from dfem.bed import clear_flight

    floor = _floor(0.0, 0.1) + np.array([0.0, 0.01])
    disk, gap, width = _outline(), 5e-4, 0.1

    def distance(grains, start, v, g, t):
        c = np.array(start) + np.array(v) * t + np.array([0.0, -0.5 * g * t * t])
        return shapely.Polygon(c + disk).distance(shapely.union_all(shapely.polygons(grains)))

    # Straight down at 1 m/s without gravity from 5 mm above the floor.
    start, v = (0.05, 0.01 + 0.008 + 0.005), (0.0, -1.0)
    t = clear_flight(floor, start, v, (0.0, 0.0), disk, width, gap, 1.0)
    assert gap / 2 <= distance(floor, start, v, 0.0, t) < gap
    assert 0.005 - gap < t <= 0.005 - gap / 2 + 1e-15  # the bottom vertex 5 mm above the floor, at 1 m/s
    # A slow, shallow shot from 22 mm under gravity: clear at every instant before its end.
    start, v = (0.02, 0.01 + 0.008 + 0.022), (0.5, -0.1)
    t = clear_flight(floor, start, v, (0.0, -G), disk, width, gap, 1.0)
    assert gap / 2 <= distance(floor, start, v, G, t) < gap
    assert min(distance(floor, start, v, G, s) for s in np.linspace(0.0, t, 400)) >= gap / 2
    # A grain standing 1 cm up on the path ends it earlier, at that grain.
    spike = np.array([[[0.044, 0.01], [0.046, 0.01], [0.045, 0.02]]])
    t2 = clear_flight(np.concatenate([floor, spike]), start, v, (0.0, -G), disk, width, gap, 1.0)
    assert t2 < t and gap / 2 <= distance(spike, start, v, G, t2) < gap
    # The bin counts: a disk that starts within the gap of its wall has no closed-form flight ...
    assert clear_flight(floor, (0.008 + gap / 4, 0.05), (1.0, -1.0), (0.0, -G), disk, width, gap, 1.0) == 0.0
    # ... and one that meets nothing flies in closed form up to t_max.
    assert clear_flight(floor, (0.05, 0.05), (0.1, 0.0), (0.0, 0.0), disk, width, gap, 0.01) == 0.01


@pytest.mark.parametrize("kind", ["velocity", "impulse"])
def test_an_impact_steps_only_from_the_end_of_its_closed_form_flight(tiny_bed, tmp_path, kind):
    # 45 deg at 2 m/s from 22 mm: about 16 ms of flight (an impulse launch's 1 ms impulse first).
    # With run.ballistic_approach (the default) it is computed in closed form up to
    # run.approach_gap from the bed, and the engine starts there, the bed as its file holds it;
    # the same shot stepped from its launch arrives with the same velocity, at the same time.
    from dfem.impact import free_flight

    over = {"projectile": {"angle_deg": 45.0, "speed": 2.0, "aim_x": 0.04, "start_height": 0.022, "launch": kind},
            "run": {"duration": 0.02}, "outputs": {"frame_interval": 0.05}}
    on = impact(tiny_bed, tmp_path / "on.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    over["run"]["ballistic_approach"] = False
    off = impact(tiny_bed, tmp_path / "off.h5", from_dict(over, base=from_toml(TINY)), quiet=True)
    flight = on["flight_closed_form_s"]
    assert off["flight_closed_form_s"] == 0.0 and 0.01 < flight < on["contact_time_s"]
    assert off["steps"] - on["steps"] == pytest.approx(flight / on["dt_s"], rel=0.02)
    assert on["speed_at_contact_m_s"] == pytest.approx(off["speed_at_contact_m_s"], rel=1e-5)
    assert on["angle_at_contact_deg"] == pytest.approx(off["angle_at_contact_deg"], abs=1e-3)
    assert on["contact_time_s"] == pytest.approx(off["contact_time_s"], abs=1e-6)
    with io.open_run(tmp_path / "on.h5") as run, io.open_run(tiny_bed) as bed:
        tr = {k: np.asarray(v) for k, v in run.track.items()}
        at = dict(run.track.attrs)
        sc = from_toml(run.scene_text)
        # The track covers the whole flight: closed-form samples from the launch, free of contact,
        # then the engine's from the end of the flight, on the same path.
        before = tr["time"] < flight
        assert tr["time"][0] == 0.0 and before.sum() > 10 and not tr["in_contact"][before].any()
        np.testing.assert_allclose(tr["position"][0], on["start_m"], rtol=0, atol=1e-12)
        k = int(np.argmax(~before))
        assert tr["time"][k] == pytest.approx(flight, abs=1e-15)
        plan = launch(sc, at["surface_y"], at["touch_y"], at["touch_x"], at["aim_x"])
        c, v = free_flight(plan, flight, sc.projectile.launch_duration if kind == "impulse" else None)
        np.testing.assert_allclose(tr["position"][k], c, rtol=0, atol=1e-12)
        np.testing.assert_allclose(tr["velocity"][k], v, rtol=0, atol=1e-12)
        # Frame 0, at the end of the flight, is the bed as its file holds it.
        assert run.times[0] == pytest.approx(flight, abs=1e-15)
        x_bed = bed.positions(bed.n_frames - 1)
        assert np.array_equal(run.positions(0)[:len(x_bed)], x_bed)
