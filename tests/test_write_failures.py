"""Nothing lost: write failures, damaged files, resume misuse, two writers.

A run that cannot write (file-size limit under ``ulimit -f``, a full disk) exits
3 with one line, never crashes, and leaves a file that opens with every complete
frame intact; ``--resume`` then completes it to the frames of an uninterrupted
run. A damaged part of a file is refused by name; resume refuses what does not
match; a second writer is refused while the first holds the file.
"""

import errno
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from dfem import cli, io
from dfem.scene import from_dict, from_toml
from dfem.settle import settle

from test_workflow import SHOT, TINY

FRAME_INTERVAL = 0.0005  # s: many frames, so that a size limit falls in the middle of the run


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("bed") / "bed.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


def shot_args(bed, out):
    return ["impact", str(bed), "-o", str(out), "--angle", "70", "--speed", "3", "--aim-x", "0.03",
            "--duration", "0.012", "--scene", str(out.parent / "shot.toml"), "--quiet"]


@pytest.fixture(scope="module")
def full(bed, tmp_path_factory):
    """The uninterrupted impact, and the scene file its command line uses."""
    d = tmp_path_factory.mktemp("full")
    with io.open_run(bed) as b:
        scene = from_dict({**SHOT, "outputs": {"frame_interval": FRAME_INTERVAL}}, base=from_toml(b.scene_text))
    from dfem.scene import to_toml

    (d / "shot.toml").write_text(to_toml(scene))
    path = d / "full.h5"
    assert cli.main(shot_args(bed, path)) == 0
    return path


def frames_of(path):
    with io.open_run(path) as run:
        run.verify()
        return [run.frame(i) for i in range(run.n_frames)]


def same_frames(cut, whole):
    for a, b in zip(cut, whole):
        assert a.step == b.step and a.time == b.time
        for name in ("positions", "velocities", "stress", "strain"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), (a.index, name)
        for name in io.CONTACT_FIELDS:
            assert np.array_equal(a.contacts[name], b.contacts[name]), (a.index, name)


def run_limited(args, limit_bytes, cwd, pre=""):
    """`dfem ARGS` in a child process under ``ulimit -f`` (KiB blocks)."""
    code = pre + "import sys; from dfem.cli import main; sys.exit(main(sys.argv[1:]))"
    quoted = " ".join("'" + a + "'" for a in args)
    cmd = f"ulimit -f {max(1, limit_bytes // 1024)}; exec '{sys.executable}' -c \"{code}\" {quoted}"
    return subprocess.run(["bash", "-c", cmd], cwd=cwd, capture_output=True, text=True, timeout=300)


def limit_before_end(full, frames_left):
    """A file size (bytes) that the run of ``full`` reaches about ``frames_left`` frames before its
    end: late enough that checkpoints exist, early enough that frames are lost."""
    with h5py.File(full, "r") as f:
        fr = f["frames"]
        n = int(fr.attrs["n_frames"])
        per_frame = sum(ds.id.get_storage_size() for ds in _datasets(fr)) / n
    size = os.path.getsize(full)
    limit = int(size - frames_left * per_frame)
    assert 0.5 * size < limit < size, (size, per_frame)
    return limit


def _datasets(group):
    out = []
    group.visititems(lambda name, obj: out.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return out


def copy_scene(full, d):
    (d / "shot.toml").write_text((full.parent / "shot.toml").read_text())


@pytest.mark.parametrize("frames_left", [12, 4])
def test_a_size_limit_exits_3_keeps_complete_frames_and_resume_completes(bed, full, tmp_path, frames_left):
    copy_scene(full, tmp_path)
    cut = tmp_path / "cut.h5"
    whole = frames_of(full)
    p = run_limited(shot_args(bed, cut), limit_before_end(full, frames_left), tmp_path)
    assert p.returncode == cli.EXIT_RUN, p.stderr
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "file size limit" in lines[0] and str(cut) in lines[0], p.stderr
    with io.open_run(cut) as run:
        assert run.status.startswith("failed: write: file size limit")
        n = run.n_frames
    assert 1 <= n < len(whole)
    same_frames(frames_of(cut), whole)
    # Resume (no limit now) gives the frames of the uninterrupted run.
    assert cli.main(shot_args(bed, cut)[:-1] + ["--resume", "--quiet"]) == 0
    got = frames_of(cut)
    assert len(got) == len(whole)
    same_frames(got, whole)


def test_a_failure_during_resume_is_handled_the_same_way(bed, full, tmp_path):
    copy_scene(full, tmp_path)
    cut = tmp_path / "cut.h5"
    assert run_limited(shot_args(bed, cut), limit_before_end(full, 14), tmp_path).returncode == cli.EXIT_RUN
    with io.open_run(cut) as run:
        first = run.n_frames
    p = run_limited(shot_args(bed, cut) + ["--resume"], limit_before_end(full, 5), tmp_path)
    assert p.returncode == cli.EXIT_RUN and "file size limit" in p.stderr
    with io.open_run(cut) as run:
        assert run.status.startswith("failed: write") and first < run.n_frames < len(frames_of(full))
    same_frames(frames_of(cut), frames_of(full))
    assert cli.main(shot_args(bed, cut) + ["--resume"]) == 0
    same_frames(frames_of(cut), frames_of(full))
    assert len(frames_of(cut)) == len(frames_of(full))


def test_hdf5_failing_mid_write_exits_3_without_a_crash(bed, full, tmp_path):
    """Where room cannot be reserved (a filesystem without fallocate), HDF5 itself meets the
    limit: still one line and exit 3, never a segmentation fault."""
    copy_scene(full, tmp_path)
    cut = tmp_path / "cut.h5"
    pre = ("import os, errno; "
           "os.posix_fallocate = lambda *a: (_ for _ in ()).throw(OSError(errno.EOPNOTSUPP, 'unsupported')); ")
    p = run_limited(shot_args(bed, cut), limit_before_end(full, 12), tmp_path, pre=pre)
    assert p.returncode == cli.EXIT_RUN, (p.returncode, p.stderr)
    lines = [line for line in p.stderr.splitlines() if line.startswith("dfem:")]
    assert len(lines) == 1 and "file size limit" in lines[0], p.stderr
    # HDF5 left the file shorter than it expects: readers say so; --resume repairs and completes it.
    try:
        io.open_run(cut).close()
    except io.DamagedFileError as e:
        assert "truncated" in str(e) and "--resume" in str(e)
    assert cli.main(shot_args(bed, cut) + ["--resume"]) == 0
    got, whole = frames_of(cut), frames_of(full)
    assert len(got) == len(whole)
    same_frames(got, whole)


def test_a_full_disk_marks_the_file_failed_and_keeps_its_frames(bed, full, tmp_path, monkeypatch, capsys):
    copy_scene(full, tmp_path)
    cut = tmp_path / "cut.h5"
    real = os.posix_fallocate
    room = limit_before_end(full, 10)  # bytes "on the disk"

    def fallocate(fd, offset, length):
        if offset + length > room:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, offset, length)

    monkeypatch.setattr(os, "posix_fallocate", fallocate)
    assert cli.main(shot_args(bed, cut)) == cli.EXIT_RUN
    assert "no space left" in capsys.readouterr().err
    monkeypatch.undo()
    with io.open_run(cut) as run:
        assert run.status.startswith("failed: write: no space left")
        assert 0 < run.n_frames
    same_frames(frames_of(cut), frames_of(full))
    assert cli.main(shot_args(bed, cut) + ["--resume"]) == 0
    assert len(frames_of(cut)) == len(frames_of(full))


def test_a_partial_frame_is_never_counted(full, tmp_path):
    """Datasets one frame ahead of the commit count (a write cut between its two flushes)."""
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    with h5py.File(path, "a") as f:
        n = int(f["frames"].attrs["n_frames"])
        f["frames"].attrs["n_frames"] = n - 1
    with io.open_run(path) as run:
        assert run.n_frames == n - 1 and len(run.times) == n - 1
        with pytest.raises(IndexError):
            run.frame(n - 1)


# ----- damaged files -----------------------------------------------------------------


def damage(path, dataset, index):
    with h5py.File(path, "a") as f:
        ds = f[dataset]
        flat = ds[()].reshape(-1).view(np.uint8).copy()
        flat[index % len(flat)] ^= 0x10
        ds[...] = flat.view(ds.dtype).reshape(ds.shape)


@pytest.mark.parametrize("dataset, expect", [
    ("frames/positions", "frames/positions"),
    ("frames/velocities", "frames/velocities"),
    ("frames/stress", "frames/stress"),
    ("frames/strain", "frames/strain"),
    ("frames/time", "frames/clock"),
    ("frames/step", "frames/clock"),
    ("frames/contacts/normal_force", "frames/contacts"),
    ("frames/contacts/point", "frames/contacts"),
    ("checkpoint/state", "/checkpoint/state"),
    ("track/position", "/track rows"),
    ("track/in_contact", "/track rows"),
    ("energies/kinetic", "/energies rows"),
    ("energies/step", "/energies rows"),
])
def test_a_damaged_frame_or_checkpoint_is_refused_by_name(full, tmp_path, dataset, expect):
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    damage(path, dataset, 12345)
    with io.open_run(path) as run, pytest.raises(io.DamagedFileError, match=expect):
        run.verify()
    assert cli.main(["analyze", str(path), "-o", str(tmp_path / "a"), "--quiet"]) == cli.EXIT_INPUT


@pytest.mark.parametrize("group, name, value, expect", [
    ("checkpoint", "step", 12345, "/checkpoint attributes"),
    ("checkpoint", "next_frame", 0.5, "/checkpoint attributes"),
    ("track", "surface_y", 1.0, "/track attributes"),
    ("track", "aim_x", -1.0, "/track attributes"),
])
def test_a_damaged_attribute_the_resume_or_analysis_reads_is_refused(full, tmp_path, group, name, value, expect):
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    with h5py.File(path, "a") as f:
        f[group].attrs[name] = value
    with io.open_run(path) as run, pytest.raises(io.DamagedFileError, match=expect):
        run.verify()


@pytest.mark.parametrize("dataset", ["model/nodes0", "model/triangles", "model/materials"])
def test_a_damaged_model_is_refused_on_open(full, tmp_path, dataset):
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    damage(path, dataset, 7)
    with pytest.raises(io.DamagedFileError, match="/model"):
        io.open_run(path)


def test_every_flipped_byte_of_a_small_state_is_refused_by_the_engine():
    """Every byte of a saved state flipped (three patterns): refused with an error, none
    accepted, none crashes; the intact state restores to the same bytes."""
    from test_io import build_engine_run

    _, make_sim = build_engine_run()
    sim = make_sim()
    sim.step(300)
    state = sim.save_state()
    refused = 0
    target = make_sim()  # a refused state leaves it as it was
    for pattern in (0x01, 0x80, 0xFF):
        for i in range(len(state)):
            bad = bytearray(state)
            bad[i] ^= pattern
            with pytest.raises(ValueError):
                target.load_state(bytes(bad))
            refused += 1
    assert refused == 3 * len(state)
    ok = make_sim()
    ok.load_state(state)
    assert ok.save_state() == state


def test_flipped_bytes_of_a_stored_checkpoint_are_refused_by_name(full, tmp_path):
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    with io.open_run(path) as run:
        n = len(run.checkpoint[0])
    for i in np.linspace(0, n - 1, 25).astype(int):
        damage(path, "checkpoint/state", int(i))
        with io.open_run(path) as run, pytest.raises(io.DamagedFileError, match="/checkpoint/state does not match"):
            run.checkpoint
        damage(path, "checkpoint/state", int(i))  # flipped back: intact again
        with io.open_run(path) as run:
            assert run.checkpoint is not None


def test_a_bed_missing_its_parts_is_named(bed, tmp_path, capsys):
    for part in ("model/triangles", "frames/positions", "summary"):
        path = tmp_path / (part.replace("/", "_") + ".h5")
        path.write_bytes(bed.read_bytes())
        with h5py.File(path, "a") as f:
            del f[part]
        status = cli.main(["impact", str(path), "-o", str(tmp_path / "out.h5"), "--quiet"])
        err = capsys.readouterr().err
        assert status == cli.EXIT_INPUT, err
        assert err.count("\n") == 1 and part.split("/")[-1] in err and "Traceback" not in err


# ----- resume misuse, output = input, two writers ---------------------------------------


def test_resume_refuses_a_complete_run_the_other_kind_and_other_options(bed, full, tmp_path, capsys):
    copy_scene(full, tmp_path)
    before = full.read_bytes()
    assert cli.main(shot_args(bed, full) + ["--resume"]) == cli.EXIT_INPUT
    assert "complete" in capsys.readouterr().err
    assert full.read_bytes() == before
    bed_copy = tmp_path / "bed.h5"
    bed_copy.write_bytes(bed.read_bytes())
    assert cli.main(shot_args(bed, bed_copy) + ["--resume"]) == cli.EXIT_INPUT
    assert "is a bed file, not an impact file" in capsys.readouterr().err
    with io.open_run(bed_copy) as b:
        assert b.status == "complete"
    cut = tmp_path / "cut.h5"
    assert run_limited(shot_args(bed, cut), limit_before_end(full, 10), tmp_path).returncode == cli.EXIT_RUN
    args = shot_args(bed, cut) + ["--resume"]
    args[args.index("--angle") + 1] = "40"
    args[args.index("--speed") + 1] = "4"
    assert cli.main(args) == cli.EXIT_INPUT
    err = capsys.readouterr().err
    assert "projectile.angle_deg = 40.0 (the file has 70.0)" in err and "projectile.speed = 4.0" in err
    assert cli.main(["impact", str(tmp_path / "nowhere.h5"), "-o", str(cut), "--resume", "--quiet"]) == cli.EXIT_INPUT
    assert "nowhere.h5: no such file" in capsys.readouterr().err
    assert cli.main(["settle", "small", "-o", str(cut), "--resume", "--quiet"]) == cli.EXIT_INPUT
    assert "is an impact file, not a bed file" in capsys.readouterr().err
    with io.open_run(cut) as run:
        assert run.status.startswith("failed: write")


def test_settle_resume_refuses_other_options(tmp_path, capsys):
    scene_file = tmp_path / "tiny.toml"
    scene_file.write_text(TINY)
    path = tmp_path / "bed.h5"
    assert cli.main(["settle", str(scene_file), "-o", str(path), "--quiet"]) == 0
    assert cli.main(["settle", str(scene_file), "-o", str(path), "--resume", "--quiet"]) == cli.EXIT_INPUT
    assert "complete" in capsys.readouterr().err
    with h5py.File(path, "a") as f:
        f.attrs["status"] = "running"
    assert cli.main(["settle", str(scene_file), "-o", str(path), "--resume", "--seed", "7", "--quiet"]) == cli.EXIT_INPUT
    assert "bed.seed = 7 (the file has 1)" in capsys.readouterr().err


def test_output_equal_to_an_input_is_refused(bed, full, tmp_path, capsys):
    copy_scene(full, tmp_path)
    b = tmp_path / "bed.h5"
    b.write_bytes(bed.read_bytes())
    before = b.read_bytes()
    assert cli.main(["impact", str(b), "-o", str(b), "--quiet"]) == cli.EXIT_INPUT
    assert "is the input bed file" in capsys.readouterr().err
    assert cli.main(["impact", str(b), "-o", str(tmp_path / "shot.toml"), "--scene", str(tmp_path / "shot.toml")]) == cli.EXIT_INPUT
    assert "--scene file" in capsys.readouterr().err
    assert b.read_bytes() == before
    assert cli.main(["analyze", str(full), "-o", str(full)]) == cli.EXIT_INPUT
    assert cli.main(["export", str(full), "--movie", str(full)]) == cli.EXIT_INPUT
    assert "is the run file" in capsys.readouterr().err


def test_a_second_writer_is_refused_while_the_first_holds_the_file(bed, full, tmp_path, capsys):
    copy_scene(full, tmp_path)
    path = tmp_path / "run.h5"
    with io.open_run(full) as run:
        model = run.model
    first = io.RunWriter(path, "impact", "", model, 0)
    try:
        with pytest.raises(io.FileInUseError, match="in use by another process"):
            io.RunWriter(path, "impact", "", model, 0)
        with pytest.raises(io.FileInUseError):
            io.RunWriter.append(path)
        code = ("import sys; from dfem.cli import main; sys.exit(main(sys.argv[1:]))")
        p = subprocess.run([sys.executable, "-c", code] + shot_args(bed, path), cwd=tmp_path, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == cli.EXIT_INPUT and "in use by another process" in p.stderr, p.stderr
        assert first.file.attrs["status"] == "running"  # untouched by the refused writers
    finally:
        first.close()
    assert cli.main(shot_args(bed, path)) == 0  # free again once the first has closed


@pytest.mark.parametrize("signame, status, how", [("SIGINT", cli.EXIT_INTERRUPT, "interrupted"),
                                                   ("SIGTERM", cli.EXIT_TERMINATED, "terminated (SIGTERM)")])
def test_a_burst_of_stop_signals_exits_with_one_line_and_a_resumable_file(bed, full, tmp_path, signame, status, how):
    """Ctrl-C, or a batch scheduler's SIGTERM at a job's time limit: the run stops at a
    safe point with its checkpoint, and resuming it gives the uninterrupted run."""
    import signal
    import time

    copy_scene(full, tmp_path)
    path = tmp_path / "run.h5"
    args = shot_args(bed, path)
    code = "import sys; from dfem.cli import main; sys.exit(main(sys.argv[1:]))"
    p = subprocess.Popen([sys.executable, "-c", code] + args, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None:
        try:
            with io.open_run(path) as run:
                if run.n_frames >= 3:
                    break
        except (OSError, ValueError):
            pass
        time.sleep(0.05)
    if p.poll() is not None:
        pytest.skip("the run ended before it could be stopped")
    for _ in range(8):
        p.send_signal(getattr(signal, signame))
        time.sleep(0.01)
    _, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines == [f"dfem: {how}; the output file is left readable (resume with --resume)"], err
    with io.open_run(path) as run:
        assert run.status == "running" and run.checkpoint is not None
        assert run.attrs["stop_reason"].startswith(f"{how} at t = ")
        run.verify()
    assert cli.main(shot_args(bed, path) + ["--resume"]) == 0
    same_frames(frames_of(path), frames_of(full))


def test_info_shows_a_damaged_checkpoint_instead_of_failing(full, tmp_path, capsys):
    path = tmp_path / "run.h5"
    path.write_bytes(full.read_bytes())
    damage(path, "checkpoint/state", 99)
    assert cli.main(["info", str(path)]) == 0
    assert "checkpoint: DAMAGED" in capsys.readouterr().out


def test_an_impact_without_gravity_completes_with_no_froude_number(bed, tmp_path):
    from dfem.impact import impact

    with io.open_run(bed) as b:
        scene = from_dict({**SHOT, "gravity": {"g": 0.0}, "run": {"duration": 0.002}}, base=from_toml(b.scene_text))
    summary = impact(bed, tmp_path / "run.h5", scene, quiet=True)
    assert summary["froude"] is None and summary["stop_reason"].startswith("duration")


def test_the_python_resume_takes_the_runs_scene_or_refuses_another(bed, full, tmp_path):
    from dfem.impact import impact
    from dfem.scene import from_dict

    copy_scene(full, tmp_path)
    cut = tmp_path / "cut.h5"
    assert run_limited(shot_args(bed, cut), limit_before_end(full, 10), tmp_path).returncode == cli.EXIT_RUN
    with io.open_run(cut) as run:
        stored = from_toml(run.scene_text)
    other = from_dict({"projectile": {"angle_deg": 45.0}}, base=stored)
    with pytest.raises(io.RunFileError, match=r"projectile.angle_deg = 45.0 \(the file has 70.0\)"):
        impact(bed, cut, other, quiet=True, resume=True)
    fewer_threads = from_dict({"numerics": {"threads": 1}}, base=stored)  # threads may change
    impact(bed, cut, fewer_threads, quiet=True, resume=True)
    same_frames(frames_of(cut), frames_of(full))
    assert len(frames_of(cut)) == len(frames_of(full))


def test_a_flipped_byte_anywhere_in_a_run_file_is_refused_or_harmless(full, tmp_path, capsys):
    """Bytes spread over the whole file, each flipped in turn: the analysis either refuses
    the file with one line (exit 2) or reads it as it is (the byte was unused space, or
    HDF5 metadata it does not need); never another exit, never a crash."""
    data = full.read_bytes()
    path = tmp_path / "flipped.h5"
    seen = set()
    for i in np.linspace(0, len(data) - 1, 40).astype(int):
        bad = bytearray(data)
        bad[i] ^= 0xFF
        path.write_bytes(bytes(bad))
        status = cli.main(["analyze", str(path), "-o", str(tmp_path / "a"), "--quiet", "--only", "class"])
        err = capsys.readouterr().err
        assert status in (0, cli.EXIT_INPUT), (i, status, err)
        if status == cli.EXIT_INPUT:
            assert err.count("\n") == 1 and str(path) in err, (i, err)
        seen.add(status)
    assert cli.EXIT_INPUT in seen  # some flips land in checked data
