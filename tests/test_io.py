"""Run files: the HDF5 layout of docs/file-format.md, written incrementally and read back."""

import json
import os
import subprocess
import sys
import textwrap
import zlib

import h5py
import numpy as np
import pytest

import dfem._core as core
from dfem.io import ModelInfo, RunWriter, describe, open_run

LEG = 3.0e-3  # m, grain leg
RADIUS = 4.0e-3  # m, disk radius (small, to keep the model tiny)
SCENE = 'preset = "test"\n[projectile]\nspeed = 5.0\n'


def make_model(nx=6, ny=4, projectile=True):
    """Synthetic bed: nx * ny cells of two right triangles (one body each, own nodes) plus a 32-quad disk."""
    nodes, tris = [], []
    for i in range(nx):
        for j in range(ny):
            x, y = 1.2 * LEG * i + 1e-4, 1.2 * LEG * j + 1e-4
            lower = [[x, y], [x + LEG, y], [x, y + LEG]]
            upper = [[x + LEG, y + LEG], [x, y + LEG + 1e-4], [x + LEG + 1e-4, y]]
            for tri in (lower, upper):
                tris.append([len(nodes), len(nodes) + 1, len(nodes) + 2])
                nodes += tri
    nodes, tris = np.array(nodes), np.array(tris)
    t = len(tris)
    body_role = [0] * t
    if projectile:
        disk_nodes, disk_quads = core.disk_mesh((0.5 * nx * 1.2 * LEG, ny * 1.2 * LEG + 2 * RADIUS), RADIUS)
        quads = disk_quads + len(nodes)
        nodes = np.vstack([nodes, disk_nodes])
        body_role.append(1)
    else:
        quads = np.zeros((0, 4), dtype=np.int64)
    width = nx * 1.2 * LEG + 2e-4
    nan4 = np.full((4, 2), np.nan)
    plate = np.array([[0.0, 0.05], [0.01, 0.05], [0.0, 0.06], [np.nan, np.nan]])
    return ModelInfo(
        nodes0=nodes, triangles=tris, quads=quads,
        triangle_body=np.arange(t), quad_body=np.full(len(quads), t),
        body_material=[0] * t + ([1] if projectile else []), body_role=body_role,
        materials=[[2600.0, 7.0e9, 0.2], [2500.0, 4.5e9, 0.2]],
        obstacle_names=["floor", "left_wall", "right_wall", "plate"],
        obstacle_vertices=np.stack([nan4, nan4, nan4, plate]),
        obstacle_normal=[[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [np.nan, np.nan]],
        obstacle_point=[[0.0, 0.0], [0.0, 0.0], [width, 0.0], [0.0, 0.05]],
        thickness=1.0, bin_width=width, bin_depth=0.03,
        projectile_body=t if projectile else -1, projectile_radius=RADIUS if projectile else float("nan"),
    )


def make_frames(model, n_frames=5, seed=0, dt_step=10, with_fields=True):
    """Random motion: list of dicts (time, step, positions, velocities, stress, strain, contacts)."""
    rng = np.random.default_rng(seed)
    n, e = model.n_nodes, model.n_elements
    pos = model.nodes0.copy()
    frames = []
    for k in range(n_frames):
        vel = rng.normal(0.0, 0.1, (n, 2))
        pos = pos + 1e-4 * vel
        m = [3, 0, 7, 1, 4, 2, 5, 0][k % 8]  # frame 1 has no contact
        contacts = {
            "element_a": rng.integers(0, e, m), "element_b": rng.integers(-4, e, m),
            "point": rng.uniform(0, 0.02, (m, 2)), "normal": rng.normal(size=(m, 2)),
            "depth": rng.uniform(0, 1e-7, m),  # given by the engine, not stored
            "normal_force": rng.uniform(0, 5, m), "tangential_force": rng.normal(size=m),
            "tangential_vector": rng.normal(size=(m, 2)),
        }
        frames.append(dict(
            time=1e-3 * k, step=dt_step * k, positions=pos.copy(), velocities=vel,
            stress=rng.normal(0, 1e6, (e, 4)) if with_fields else None,
            strain=rng.normal(0, 1e-4, (e, 4)) if with_fields else None,
            contacts=contacts if with_fields else None,
        ))
    return frames


def make_energies(steps, times):
    rng = np.random.default_rng(1)
    h = {"step": np.asarray(steps, dtype=np.uint64), "time": np.asarray(times, dtype=float)}
    for name in core.ENERGY_NAMES:
        h[name] = rng.normal(size=len(h["step"]))
    return h


def make_track(times):
    rng = np.random.default_rng(2)
    k = len(times)
    return {"time": np.asarray(times, dtype=float), "position": rng.normal(size=(k, 2)),
            "velocity": rng.normal(size=(k, 2)), "spin": rng.normal(size=k),
            "in_contact": rng.random(k) < 0.5, "contact_force": rng.normal(size=(k, 2))}


def write_run(path, model, frames, *, fields=True, close=True):
    w = RunWriter(path, "impact", SCENE, model, seed=7, attrs={"preset": "test"}, stress=fields, strain=fields,
                  contacts=fields)
    for fr in frames:
        w.write_frame(**fr)
    if close:
        w.close()
    return w


def assert_frame_equal(got, want):
    assert got.time == want["time"] and got.step == want["step"]
    np.testing.assert_array_equal(got.positions, want["positions"])
    np.testing.assert_array_equal(got.velocities, want["velocities"])
    for name in ("stress", "strain"):
        if want[name] is None:
            assert getattr(got, name) is None
        else:
            np.testing.assert_array_equal(getattr(got, name), want[name])
    if want["contacts"] is None:
        assert got.contacts is None
    else:
        assert set(got.contacts) == {"element_a", "element_b", "point", "normal", "normal_force",
                                     "tangential_force"}
        for key, value in got.contacts.items():
            np.testing.assert_array_equal(value, want["contacts"][key])


@pytest.fixture
def model():
    return make_model()


# ---------------------------------------------------------------------------- round trip


def test_round_trip_of_everything_written(tmp_path, model):
    path = tmp_path / "run.h5"
    frames = make_frames(model)
    energies = [make_energies(range(0, 25), np.arange(25) * 1e-4),
                make_energies(range(25, 41), np.arange(25, 41) * 1e-4)]
    track = [make_track(np.arange(10) * 2e-4), make_track(np.arange(10, 21) * 2e-4)]
    with write_run(path, model, frames, close=False) as w:
        for h in energies:
            w.append_energies(h)
        for rows in track:
            w.append_track(rows)
        w.set_track_attrs(radius=RADIUS, angle_deg=30.0, speed=5.0, aim_x=0.01, surface_y=0.012, launch="velocity")
        w.write_checkpoint(b"\x01\x02" * 5000, time=3e-3, step=30, frame=3)
        w.write_checkpoint(bytes(range(256)) * 3, time=4e-3, step=40, frame=4)  # replaces, smaller
        w.write_summary({"old": 1})
        w.write_summary({"grains": model.n_grains, "speed": np.float64(5.0), "profile": np.arange(3)})
        w.set_status("complete", "duration reached")

    with open_run(path) as run:
        assert run.kind == "impact"
        assert run.attrs["status"] == "complete" and run.attrs["stop_reason"] == "duration reached"
        assert run.attrs["seed"] == 7 and run.attrs["preset"] == "test"
        assert run.attrs["format"] == "dfem-run" and run.attrs["format_version"] == 1
        assert run.scene_text == SCENE
        m = run.model
        for name in ("nodes0", "triangles", "quads", "triangle_body", "quad_body", "body_material", "body_role",
                     "materials", "obstacle_vertices", "obstacle_normal", "obstacle_point"):
            np.testing.assert_array_equal(getattr(m, name), getattr(model, name), err_msg=name)
            assert getattr(m, name).dtype == getattr(model, name).dtype
        assert m.obstacle_names == model.obstacle_names
        for name in ("thickness", "bin_width", "bin_depth", "projectile_body", "projectile_radius"):
            assert getattr(m, name) == getattr(model, name)

        assert run.n_frames == len(run) == len(frames)
        np.testing.assert_array_equal(run.times, [f["time"] for f in frames])
        for i, want in enumerate(frames):
            assert_frame_equal(run.frame(i), want)
        assert_frame_equal(run.frame(-1), frames[-1])
        assert run.frame(-2).index == len(frames) - 2
        assert [f.index for f in run] == list(range(len(frames)))
        with pytest.raises(IndexError):
            run.frame(len(frames))
        np.testing.assert_array_equal(run.grain_vertices(2), frames[2]["positions"][model.triangles])

        e = run.energies
        assert list(e) == ["step", "time", *core.ENERGY_NAMES]
        for key in e:
            np.testing.assert_array_equal(e[key], np.concatenate([h[key] for h in energies]).astype(e[key].dtype))
        assert e["step"].dtype == np.int64

        tr = run.track
        for key in tr:
            np.testing.assert_array_equal(tr[key], np.concatenate([rows[key] for rows in track]))
        assert tr["in_contact"].dtype == bool
        assert tr.attrs == {"radius": RADIUS, "angle_deg": 30.0, "speed": 5.0, "aim_x": 0.01, "surface_y": 0.012,
                            "launch": "velocity"}

        state, meta = run.checkpoint
        assert state == bytes(range(256)) * 3
        assert meta == {"time": 4e-3, "step": 40, "frame": 4}
        assert run.summary == {"grains": model.n_grains, "speed": 5.0, "profile": [0, 1, 2]}


def test_bed_file_without_optional_parts(tmp_path):
    model = make_model(projectile=False)
    path = tmp_path / "bed.h5"
    frames = make_frames(model, 3, with_fields=False)
    w = RunWriter(path, "bed", SCENE, model, seed=1)
    for fr in frames:
        w.write_frame(fr["time"], fr["step"], fr["positions"], fr["velocities"])
    w.close()
    with open_run(path) as run:
        assert run.kind == "bed" and run.n_frames == 3
        assert run.energies == {} and run.track is None and run.checkpoint is None and run.summary is None
        assert run.frame(0).stress is None and run.frame(0).contacts is None
        assert run.model.projectile_body == -1 and np.isnan(run.model.projectile_radius)
        assert len(run.model.projectile_nodes) == 0 and len(run.model.quads) == 0
        assert_frame_equal(run.frame(-1), frames[-1])


def test_layout_readable_with_plain_h5py(tmp_path, model):
    """Names, shapes and dtypes exactly as docs/file-format.md lists them."""
    path = tmp_path / "run.h5"
    frames = make_frames(model, 4)
    with write_run(path, model, frames, close=False) as w:
        w.append_energies(make_energies(range(5), np.arange(5) * 1e-3))
        w.append_track(make_track(np.arange(6) * 1e-3))
        w.set_track_attrs(radius=RADIUS, angle_deg=30.0, speed=5.0, aim_x=0.01, surface_y=0.012, launch="impulse")
        w.write_checkpoint(b"state", 3e-3, 30, 3)
        w.write_summary({"a": 1})
    n, t, q, b, o = model.n_nodes, len(model.triangles), len(model.quads), model.n_bodies, 4
    e, f = t + q, len(frames)
    c = sum(len(fr["contacts"]["element_a"]) for fr in frames)
    with h5py.File(path, "r") as h:
        a = h.attrs
        assert a["format"] == "dfem-run" and a["format_version"] == 1 and a["kind"] == "impact"
        assert a["seed"] == 7 and a["status"] == "running" and a["stop_reason"] == ""
        assert a["dfem_version"] and a["created"].endswith("+00:00")
        assert h["scene"].shape == () and h["scene"].asstr()[()] == SCENE
        expect = {
            "model/nodes0": ((n, 2), "f8"), "model/triangles": ((t, 3), "i8"), "model/quads": ((q, 4), "i8"),
            "model/triangle_body": ((t,), "i8"), "model/quad_body": ((q,), "i8"),
            "model/body_material": ((b,), "i8"), "model/body_role": ((b,), "i1"),
            "model/materials": ((2, 3), "f8"), "model/obstacle_vertices": ((o, 4, 2), "f8"),
            "model/obstacle_normal": ((o, 2), "f8"), "model/obstacle_point": ((o, 2), "f8"),
            "frames/time": ((f,), "f8"), "frames/step": ((f,), "i8"),
            "frames/positions": ((f, n, 2), "f8"), "frames/velocities": ((f, n, 2), "f8"),
            "frames/stress": ((f, e, 4), "f8"), "frames/strain": ((f, e, 4), "f8"),
            "frames/contacts/offsets": ((f + 1,), "i8"),
            "frames/contacts/element_a": ((c,), "i8"), "frames/contacts/element_b": ((c,), "i8"),
            "frames/contacts/point": ((c, 2), "f8"), "frames/contacts/normal": ((c, 2), "f8"),
            "frames/contacts/normal_force": ((c,), "f8"), "frames/contacts/tangential_force": ((c,), "f8"),
            "energies/step": ((5,), "i8"), "energies/time": ((5,), "f8"),
            **{f"energies/{k}": ((5,), "f8") for k in core.ENERGY_NAMES},
            "track/time": ((6,), "f8"), "track/position": ((6, 2), "f8"), "track/velocity": ((6, 2), "f8"),
            "track/spin": ((6,), "f8"), "track/in_contact": ((6,), "?"), "track/contact_force": ((6, 2), "f8"),
            "checkpoint/state": ((5,), "u1"),
        }
        for name, (shape, dtype) in expect.items():
            assert h[name].shape == shape, name
            assert h[name].dtype == np.dtype(dtype), name
        assert list(h["model/obstacle_names"].asstr()[()]) == ["floor", "left_wall", "right_wall", "plate"]
        assert np.isnan(h["model/obstacle_vertices"][0]).all() and np.isnan(h["model/obstacle_vertices"][3, 3]).all()
        ma = h["model"].attrs
        assert ma["n_grains"] == t and ma["projectile_body"] == t and ma["projectile_radius"] == RADIUS
        assert ma["thickness"] == 1.0 and ma["bin_width"] == model.bin_width and ma["bin_depth"] == 0.03
        assert h["frames/positions"].chunks == (1, n, 2)
        assert h["frames/positions"].maxshape == (None, n, 2)
        assert h["frames/positions"].compression is None
        assert json.loads(h["summary"].asstr()[()]) == {"a": 1}
        ck = dict(h["checkpoint"].attrs)
        assert ck.pop("crc32") == zlib.crc32(h["checkpoint/state"][()].tobytes())
        assert "attrs_crc32" in ck
        ck.pop("attrs_crc32")
        assert ck == {"time": 3e-3, "step": 30, "frame": 3}
        assert h["checkpoint/state"][()].tobytes() == b"state"
        assert h["track"].attrs["launch"] == "impulse"
        off = h["frames/contacts/offsets"][()]
        assert off[0] == 0 and off[-1] == c
        for k, fr in enumerate(frames):  # frame k's contacts are rows offsets[k]:offsets[k+1]
            np.testing.assert_array_equal(h["frames/contacts/normal_force"][off[k]:off[k + 1]],
                                          fr["contacts"]["normal_force"])


def test_gzip_option(tmp_path, model):
    path = tmp_path / "run.h5"
    w = RunWriter(path, "bed", SCENE, model, seed=0, stress=True, gzip=True)
    fr = make_frames(model, 1)[0]
    w.write_frame(fr["time"], fr["step"], fr["positions"], fr["velocities"], stress=fr["stress"])
    w.close()
    with h5py.File(path, "r") as h:
        assert h["frames/positions"].compression == "gzip"
    with open_run(path) as run:
        np.testing.assert_array_equal(run.frame(0).stress, fr["stress"])


# ---------------------------------------------------------------------------- incremental writing


def test_every_write_is_readable_at_once(tmp_path, model):
    path = tmp_path / "run.h5"
    frames = make_frames(model, 4)
    w = write_run(path, model, [], close=False)
    for k, fr in enumerate(frames):
        assert w.write_frame(**fr) == k
        with open_run(path) as run:  # while the writer is still open
            assert run.n_frames == k + 1 and run.attrs["status"] == "running"
            assert_frame_equal(run.frame(-1), fr)
    w.append_energies(make_energies([0, 1], [0.0, 1e-4]))
    with open_run(path) as run:
        assert len(run.energies["time"]) == 2
    w.append_track(make_track([0.0]))
    with open_run(path) as run:
        assert len(run.track["time"]) == 1
    w.write_checkpoint(b"abc", 1e-3, 10, 1)
    with open_run(path) as run:
        assert run.checkpoint == (b"abc", {"time": 1e-3, "step": 10, "frame": 1})
    w.set_status("complete", "done")
    with open_run(path) as run:
        assert run.status == "complete"
    w.close()
    w.close()  # idempotent


def test_killed_writer_leaves_readable_running_file(tmp_path):
    """A process that dies (os._exit, no close, no atexit) after writing keeps every frame written."""
    path = tmp_path / "killed.h5"
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from test_io import make_model, make_frames, make_energies, write_run
        m = make_model()
        w = write_run({str(path)!r}, m, make_frames(m, 3), close=False)
        w.append_energies(make_energies([0, 1, 2], [0.0, 1e-3, 2e-3]))
        w.write_checkpoint(b"state-at-frame-2", 2e-3, 20, 2)
        os._exit(3)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3, proc.stderr
    model = make_model()
    frames = make_frames(model, 3)
    with open_run(path) as run:
        assert run.status == "running" and run.n_frames == 3
        assert_frame_equal(run.frame(2), frames[2])
        assert run.checkpoint[0] == b"state-at-frame-2"
    text = describe(path)
    assert "status: running" in text and "frames: 3" in text


def test_unreferenced_writer_leaves_readable_file(tmp_path, model):
    path = tmp_path / "dropped.h5"
    frames = make_frames(model, 2)
    write_run(path, model, frames, close=False)  # the writer is dropped without close()
    with open_run(path) as run:
        assert run.status == "running" and run.n_frames == 2


def test_exception_inside_with_marks_failed(tmp_path, model):
    path = tmp_path / "failed.h5"
    with pytest.raises(RuntimeError):
        with RunWriter(path, "bed", SCENE, model, seed=0) as w:
            w.write_frame(0.0, 0, model.nodes0, np.zeros_like(model.nodes0))
            raise RuntimeError("NaN in element 12 at t = 0.1 s")
    with open_run(path) as run:
        assert run.status == "failed: RuntimeError: NaN in element 12 at t = 0.1 s"
        assert run.n_frames == 1


def test_keyboard_interrupt_keeps_running_status(tmp_path, model):
    path = tmp_path / "interrupted.h5"
    with pytest.raises(KeyboardInterrupt):
        with RunWriter(path, "bed", SCENE, model, seed=0):
            raise KeyboardInterrupt
    with open_run(path) as run:
        assert run.status == "running" and run.attrs["stop_reason"] == "interrupted"


# ---------------------------------------------------------------------------- resume


def fill(path, model, frames):
    """A run with frames every 10 steps, energies every 5 steps, track every 2.5e-4 s, checkpoint at step 40."""
    w = write_run(path, model, frames, close=False)
    last = frames[-1]["step"]
    w.append_energies(make_energies(np.arange(0, last + 1, 5), np.arange(0, last + 1, 5) * 1e-4))
    w.append_track(make_track(np.arange(0, last * 1e-4 + 1e-12, 2.5e-4)))
    w.write_checkpoint(b"late", frames[-1]["time"], last, len(frames) - 1)
    return w


def test_truncate_after_step(tmp_path, model):
    path = tmp_path / "run.h5"
    frames = make_frames(model, 6)  # steps 0..50, times 0..5e-3 s
    w = fill(path, model, frames)
    w.truncate_after_step(20)
    w.close()
    with open_run(path) as run:
        assert run.n_frames == 3
        np.testing.assert_array_equal(run.steps, [0, 10, 20])
        for i in range(3):
            assert_frame_equal(run.frame(i), frames[i])
        with h5py.File(path, "r") as h:
            c = sum(len(fr["contacts"]["element_a"]) for fr in frames[:3])
            assert h["frames/contacts/offsets"].shape == (4,) and h["frames/contacts/offsets"][-1] == c
            assert h["frames/contacts/element_a"].shape == (c,)
            assert h["frames/stress"].shape[0] == 3
        np.testing.assert_array_equal(run.energies["step"], [0, 5, 10, 15])  # the engine re-emits step 20
        assert run.track["time"].max() <= 2e-3 and len(run.track["time"]) == 9  # 0, 2.5e-4, ..., 2e-3
        assert run.checkpoint is None  # the checkpoint at step 50 is after the cut


def test_truncate_needs_a_time_for_the_track(tmp_path, model):
    path = tmp_path / "run.h5"
    w = fill(path, model, make_frames(model, 3))
    with pytest.raises(ValueError, match="time="):
        w.truncate_after_step(13)  # no frame, record or checkpoint at step 13
    assert w.n_frames == 3  # nothing was dropped
    w.truncate_after_step(13, time=1.3e-3)
    w.close()
    with open_run(path) as run:
        assert run.n_frames == 2 and run.track["time"].max() <= 1.3e-3
        assert run.energies["step"].max() == 10  # < 13


def test_resume_with_append(tmp_path, model):
    path = tmp_path / "run.h5"
    frames = make_frames(model, 8)
    w = fill(path, model, frames[:6])  # checkpoint at step 50
    w.write_checkpoint(b"at-30", frames[3]["time"], frames[3]["step"], 3)
    w.close()  # the run "died" after frame 5; its checkpoint is at frame 3

    with open_run(path) as run:
        state, meta = run.checkpoint
    w = RunWriter.append(path)
    assert w.n_frames == 6 and w.has_stress and w.has_contacts
    w.truncate_after_step(meta["step"])
    assert w.n_frames == 4
    for fr in frames[4:]:
        w.write_frame(**fr)
    w.append_energies(make_energies([30, 35, 40], [3e-3, 3.5e-3, 4e-3]))
    w.set_status("complete", "duration reached")
    w.close()
    with open_run(path) as run:
        assert run.status == "complete" and run.n_frames == 8
        for i, want in enumerate(frames):
            assert_frame_equal(run.frame(i), want)
        np.testing.assert_array_equal(run.energies["step"], [0, 5, 10, 15, 20, 25, 30, 35, 40])
        assert run.checkpoint == (b"at-30", meta)
        offsets = run.file["frames/contacts/offsets"][()]
        np.testing.assert_array_equal(np.diff(offsets), [len(f["contacts"]["element_a"]) for f in frames])


def test_append_sets_running_and_rejects_other_files(tmp_path, model):
    path = tmp_path / "run.h5"
    w = write_run(path, model, make_frames(model, 1), close=False)
    w.set_status("complete", "done")
    w.close()
    with pytest.raises(ValueError, match="complete"):
        RunWriter.append(path)
    with RunWriter.append(path, reopen_complete=True) as w:
        assert w.file.attrs["status"] == "running"
    with h5py.File(tmp_path / "other.h5", "w") as h:
        h["x"] = 1
    with pytest.raises(ValueError, match="format"):
        RunWriter.append(tmp_path / "other.h5")


def build_engine_run():
    """A tiny real model: 8 grains on a floor and a disk falling on them."""
    leg = LEG
    nodes, tris = [], []
    for i in range(8):
        x0 = 1e-3 + i * 4e-3
        nodes += [[x0, 5e-4], [x0 + leg, 5e-4], [x0, 5e-4 + leg]]
        tris.append([3 * i, 3 * i + 1, 3 * i + 2])
    disk_nodes, disk_quads = core.disk_mesh((0.016, 0.0085), RADIUS)
    quads = disk_quads + len(nodes)
    nodes = np.vstack([np.array(nodes), disk_nodes])
    tris = np.array(tris)
    t = len(tris)
    args = dict(nodes=nodes, materials=np.array([[2600, 7e9, 0.2], [2500, 4.5e9, 0.2]]),
                body_material=np.array([0] * t + [1]), triangles=tris, triangle_body=np.arange(t), quads=quads,
                quad_body=np.full(len(quads), t))
    obstacles = [("floor", (0.0, 0.0), (0.0, 1.0)), ("left_wall", (0.0, 0.0), (1.0, 0.0)),
                 ("right_wall", (0.034, 0.0), (-1.0, 0.0))]

    def make_sim():
        sim = core.Simulation(**args)
        for name, point, normal in obstacles:
            sim.add_half_plane(name, point, normal)
        sim.set_gravity([0.0], [[0.0, -9.81]])
        sim.set_body_velocity(t, (0.3, -1.0))
        return sim

    nan4 = np.full((len(obstacles), 4, 2), np.nan)
    model = ModelInfo(nodes0=nodes, triangles=tris, quads=quads, triangle_body=np.arange(t),
                      quad_body=np.full(len(quads), t), body_material=args["body_material"],
                      body_role=[0] * t + [1], materials=args["materials"],
                      obstacle_names=[o[0] for o in obstacles], obstacle_vertices=nan4,
                      obstacle_normal=[o[2] for o in obstacles], obstacle_point=[o[1] for o in obstacles],
                      thickness=1.0, bin_width=0.034, bin_depth=0.02, projectile_body=t, projectile_radius=RADIUS)
    return model, make_sim


def engine_frame(sim):
    s, e = sim.element_stress_strain()
    return dict(time=sim.time, step=sim.step_count, positions=sim.positions, velocities=sim.velocities,
                stress=s, strain=e, contacts=sim.contacts())


def engine_track(sim, model):
    body = model.projectile_body
    _, _, centroid = sim.body_properties(body)
    v = sim.velocities[model.projectile_nodes].mean(axis=0)
    c = sim.contacts()
    touching = np.isin(c["element_a"], model.projectile_elements) | np.isin(c["element_b"],
                                                                             model.projectile_elements)
    return {"time": [sim.time], "position": [centroid], "velocity": [v], "spin": [0.0],
            "in_contact": [bool(touching.any())], "contact_force": [[0.0, 0.0]]}


def run_engine(path, model, sim, until, every, writer=None, stop_at=None):
    """Frames every ``every`` s until ``until``, checkpoint at every frame; returns the writer if stopped."""
    w = writer or RunWriter(path, "impact", SCENE, model, seed=0, stress=True, strain=True, contacts=True)
    if writer is None:
        w.write_frame(**engine_frame(sim))
        w.write_checkpoint(sim.save_state(), sim.time, sim.step_count, 0)
    while sim.time < until - 1e-12:
        target = sim.time + every
        while sim.time < target - 1e-12:
            sim.step(20)
            w.append_track(engine_track(sim, model))
        w.append_energies(sim.energy_history(clear=True))
        k = w.write_frame(**engine_frame(sim))
        w.write_checkpoint(sim.save_state(), sim.time, sim.step_count, k)
        if stop_at is not None and k == stop_at:
            return w
    w.set_status("complete", "duration reached")
    w.close()
    return None


def test_resume_from_checkpoint_reproduces_the_uninterrupted_run(tmp_path):
    """Engine outputs go in unchanged; a run resumed from its checkpoint writes the same frames."""
    model, make_sim = build_engine_run()
    full = tmp_path / "full.h5"
    run_engine(full, model, make_sim(), until=2.4e-3, every=4e-4)

    part = tmp_path / "part.h5"
    sim = make_sim()
    w = run_engine(part, model, sim, until=2.4e-3, every=4e-4, stop_at=3)
    sim.step(300)  # progress after the last checkpoint, lost in the "crash"
    w.append_track(engine_track(sim, model))
    w.append_energies(sim.energy_history(clear=True))
    w.write_frame(**engine_frame(sim))
    del w  # dies without close or status

    with open_run(part) as run:
        assert run.n_frames == 5 and run.status == "running"
        state, meta = run.checkpoint
    assert meta["frame"] == 3
    sim = make_sim()
    sim.load_state(state)
    w = RunWriter.append(part)
    w.truncate_after_step(meta["step"])
    run_engine(part, model, sim, until=2.4e-3, every=4e-4, writer=w)

    with open_run(full) as a, open_run(part) as b:
        assert a.n_frames == b.n_frames == 7 and b.status == "complete"
        # the disk is on the grains after the checkpoint (so the resumed part carries contacts)
        after = np.asarray(a.track["time"]) > a.frame(meta["frame"]).time
        assert np.asarray(a.track["in_contact"], dtype=bool)[after].any()
        for fa, fb in zip(a, b):
            assert fa.step == fb.step and fa.time == fb.time
            np.testing.assert_array_equal(fa.positions, fb.positions)
            np.testing.assert_array_equal(fa.stress, fb.stress)
            for key in fa.contacts:
                np.testing.assert_array_equal(fa.contacts[key], fb.contacts[key])
        for key in a.energies:
            np.testing.assert_array_equal(a.energies[key], b.energies[key])
        for key in a.track:
            np.testing.assert_array_equal(a.track[key], b.track[key])


# ---------------------------------------------------------------------------- model, errors, describe


def test_model_helpers(model):
    t = len(model.triangles)
    assert model.n_nodes == 144 + 41 and model.n_elements == t + 32 and model.n_grains == t
    np.testing.assert_array_equal(model.grain_elements, np.arange(t))
    np.testing.assert_array_equal(model.projectile_elements, np.arange(t, t + 32))
    np.testing.assert_array_equal(model.projectile_nodes, np.arange(144, 144 + 41))
    np.testing.assert_array_equal(model.element_body, np.r_[np.arange(t), np.full(32, t)])
    np.testing.assert_array_equal(model.element_role, np.r_[np.zeros(t), np.ones(32)])
    np.testing.assert_array_equal(model.element_material, np.r_[np.zeros(t), np.ones(32)])
    assert model.body_role.dtype == np.int8 and model.triangles.dtype == np.int64


def test_model_validation():
    good = make_model()
    with pytest.raises(ValueError, match="triangles"):
        ModelInfo(**{**vars(good), "triangles": good.triangles + good.n_nodes})
    with pytest.raises(ValueError, match="body_role"):
        ModelInfo(**{**vars(good), "body_role": np.full(good.n_bodies, 2)})
    with pytest.raises(ValueError, match="obstacle_normal"):
        ModelInfo(**{**vars(good), "obstacle_normal": np.zeros((3, 2))})


def test_write_frame_validation(tmp_path, model):
    fr = make_frames(model, 1)[0]
    with RunWriter(tmp_path / "run.h5", "impact", SCENE, model, seed=0, stress=True) as w:
        with pytest.raises(ValueError, match="positions"):
            w.write_frame(0.0, 0, fr["positions"][:-1], fr["velocities"], stress=fr["stress"])
        with pytest.raises(ValueError, match="stress is required"):
            w.write_frame(0.0, 0, fr["positions"], fr["velocities"])
        with pytest.raises(ValueError, match="strain given"):
            w.write_frame(0.0, 0, fr["positions"], fr["velocities"], stress=fr["stress"], strain=fr["strain"])
        with pytest.raises(ValueError, match="contacts given"):
            w.write_frame(0.0, 0, fr["positions"], fr["velocities"], stress=fr["stress"], contacts=fr["contacts"])
        assert w.n_frames == 0
        with pytest.raises(ValueError, match="keys"):
            w.append_track({"time": [0.0]})
    with pytest.raises(ValueError, match="kind"):
        RunWriter(tmp_path / "x.h5", "sweep", SCENE, model, seed=0)
    with pytest.raises(ValueError, match="seed"):
        RunWriter(tmp_path / "x.h5", "bed", SCENE, model, seed=0, attrs={"seed": 3})


def test_not_a_run_file_raises_value_error(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as h:
        h["data"] = np.arange(3)
    with pytest.raises(ValueError, match=r"other\.h5.*'format'"):
        open_run(other)
    with h5py.File(other, "a") as h:
        h.attrs["format"] = "dfem-run"
        h.attrs["format_version"] = 1
    with pytest.raises(ValueError, match="missing kind, status, scene, model, frames"):
        open_run(other)
    with h5py.File(other, "a") as h:
        h.attrs["format_version"] = 99
    with pytest.raises(ValueError, match="newer"):
        open_run(other)
    text = tmp_path / "scene.toml"
    text.write_text(SCENE)
    with pytest.raises(ValueError, match=r"scene\.toml.*HDF5"):
        open_run(text)
    with pytest.raises(ValueError, match="format"):
        describe(other)
    with pytest.raises(FileNotFoundError):
        open_run(tmp_path / "missing.h5")


def test_describe_names_the_key_facts(tmp_path, model):
    path = tmp_path / "run.h5"
    with write_run(path, model, make_frames(model, 5), close=False) as w:
        w.append_energies(make_energies(range(3), [0.0, 1e-3, 2e-3]))
        w.append_track(make_track([0.0, 1e-3]))
        w.write_checkpoint(b"x" * 2000, 4e-3, 40, 4)
        w.write_summary({"crater_depth_m": 0.01, "class": "roll-out"})
        w.set_status("complete", "projectile stopped")
    text = describe(path)
    for fact in ("impact", "status: complete", "stop reason: projectile stopped", "185 nodes", "80 elements",
                 "48 triangles", "32 quads", "48 grains", "frames: 5, t = 0 .. 0.004 s", "/frames/positions",
                 "(5, 185, 2)", "/frames/stress", "energies: 3 records", "track: 2 samples",
                 "checkpoint: frame 4, step 40", "summary keys: crater_depth_m, class", "size on disk:",
                 "floor, left_wall, right_wall, plate", "preset: test"):
        assert fact in text, fact
