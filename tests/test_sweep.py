"""Sweeps on Dask: the grid, the results table, killed workers, reruns and failed runs.

One tiny bed (about 80 grains, settled for 20 ms) and impacts of 4 ms that start
2 mm above the surface keep every run short; one LocalCluster of two worker
processes serves the module.
"""

import json
import os
import signal
import threading
import time
from dataclasses import asdict
from pathlib import Path

import pytest

from dfem import cli
from dfem.analysis import CLASSES
from dfem.io import open_run
from dfem.scene import from_dict, from_toml, to_toml
from dfem.settle import settle
from dfem.sweep import COLUMNS, SweepError, parse_values, plan, read_results, replicate_offset, sweep
from tiny import TINY

distributed = pytest.importorskip("distributed")

# 2 mm above the surface at 70 degrees and 2-3 m/s: first contact after about 1 ms.
SHOT = {"projectile": {"start_height": 0.002}, "run": {"duration": 0.004}, "outputs": {"frame_interval": 0.002}}


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    path = tmp_path_factory.mktemp("bed") / "tiny.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


@pytest.fixture(scope="module")
def shot(tiny_bed):
    with open_run(tiny_bed) as b:
        return from_dict(SHOT, base=from_toml(b.scene_text))


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with distributed.Client(cluster) as c:
            yield c


def test_ranges_include_their_end_and_bad_ones_are_named():
    assert parse_values("20:70:5", "angles") == [20 + 5 * i for i in range(11)]
    assert parse_values("1:7:0.5", "speeds") == [1 + 0.5 * i for i in range(13)]
    # 0.1 + 2 * 0.1 is 0.30000000000000004: the end is still reached, and rounded.
    assert parse_values("0.1:0.3:0.1") == [0.1, 0.2, 0.3]
    assert parse_values("20, 45,70") == [20.0, 45.0, 70.0]
    assert parse_values("3,20:40:10") == [3.0, 20.0, 30.0, 40.0]
    for bad in ("20:70", "70:20:5", "20:70:0", "a,b", "", "1:2:nan", "1:2:3:4", "inf"):
        with pytest.raises(SweepError, match="angles"):
            parse_values(bad, "angles")


def test_replicates_move_the_aim_symmetrically(tiny_bed, shot):
    assert [replicate_offset(k) for k in range(5)] == [0, 1, -1, 2, -2]
    specs = plan([tiny_bed], "70", "2,3", replicates=3, aim_spacing=0.004, scene=shot)
    assert [(s.speed_m_s, s.replicate) for s in specs] == [(2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)]
    assert [s.aim_x_m for s in specs[:3]] == pytest.approx([0.03, 0.034, 0.026], abs=1e-12)
    assert len({s.run_id for s in specs}) == 6
    assert all(from_toml(s.scene_toml).numerics.threads == 1 for s in specs)
    with pytest.raises(SweepError, match="outside the bin"):
        plan([tiny_bed], "70", "2", replicates=5, aim_spacing=0.006, scene=shot)
    with pytest.raises(SweepError, match="no such file"):
        plan([tiny_bed.with_name("missing.h5")], "70", "2", scene=shot)


def test_replicates_of_a_fixed_start_move_the_start(tiny_bed, shot):
    fixed = from_dict({"projectile": {"aim_x": None, "start_x": 0.02}}, base=shot)
    specs = plan([tiny_bed], "70", "2", replicates=3, aim_spacing=0.004, scene=fixed)
    scenes = [from_toml(s.scene_toml).projectile for s in specs]
    assert [p.start_x for p in scenes] == pytest.approx([0.02, 0.024, 0.016], abs=1e-12)
    assert all(p.aim_x is None for p in scenes) and all(s.aim_x_m is None for s in specs)
    with pytest.raises(SweepError, match="replicate 3 starts at x = .* outside the bin"):
        plan([tiny_bed], "70", "2", replicates=5, aim_spacing=0.01, scene=fixed)


def _ok(rows):
    return [r for r in rows if r["status"] == "ok"]


def test_four_impacts_give_four_rows_and_a_rerun_recomputes_nothing(tiny_bed, shot, client, tmp_path):
    out = tmp_path / "sweep"
    report = sweep([tiny_bed], "60,70", "2,3", out, scene=shot, client=client, quiet=True)
    assert (report.total, report.ran, report.ok, report.failed) == (4, 4, 4, 0)
    rows = read_results(out / "results.csv")
    assert len(rows) == 4 and list(rows[0]) == list(COLUMNS)
    assert {(float(r["angle_deg"]), float(r["speed_m_s"])) for r in rows} == {(60, 2), (60, 3), (70, 2), (70, 3)}
    for r in rows:
        assert r["status"] == "ok" and r["error"] is None
        f = out / r["file"]
        assert f.exists() and not f.with_name(f.name + ".tmp").exists()
        with open_run(f) as run:
            assert run.attrs["status"].startswith("complete")
        # Froude number v / sqrt(g r) of the launch speed.
        assert float(r["froude"]) == pytest.approx(float(r["speed_m_s"]) / (9.81 * 0.5 * shot.projectile.diameter) ** 0.5, rel=1e-9)
        assert 0.0 < float(r["site_packing"]) <= 1.0  # a packing fraction (the tiny bed is loose)
        assert r["class"] in CLASSES and float(r["crater_depth_m"]) >= 0
        # Speed and angle at contact exactly when the disk touched a grain (the tiny bed is still falling).
        assert (r["speed_at_contact_m_s"] is None) == (r["class"] == "no-contact")
    assert len((out / "results.jsonl").read_text().splitlines()) == 4
    # The map of the table: one cell per (angle, speed), each run counted once, as its row says.
    assert report.behaviour == out / "behaviour.json" and (out / "behaviour.png").stat().st_size > 0
    cells = json.loads(report.behaviour.read_text())["cells"]
    assert {(c["angle_deg"], c["speed_m_s"]) for c in cells} == {(60, 2), (60, 3), (70, 2), (70, 3)}
    for c in cells:
        row = next(r for r in rows if (float(r["angle_deg"]), float(r["speed_m_s"])) == (c["angle_deg"], c["speed_m_s"]))
        resolved = row["class"] not in (None, "unresolved")
        assert c["n_runs"] == 1 and c["n"] == int(resolved) and c["majority"] == (row["class"] if resolved else None)
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()}

    # The same command again: every run complete with its row, nothing submitted.
    scene_file = tmp_path / "shot.toml"
    scene_file.write_text(to_toml(shot))
    status = cli.main(["sweep", str(tiny_bed), "--angles", "60:70:10", "--speeds", "2:3:1", "--scene", str(scene_file),
                       "--workers", "2", "-o", str(out), "--quiet"])
    assert status == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").iterdir()} == stamps
    assert len(read_results(out / "results.csv")) == 4
    again = sweep([tiny_bed], "60,70", "2,3", out, scene=shot, client=client, quiet=True)
    assert (again.skipped, again.ran) == (4, 0)

    # Another scene into the same directory is refused by name.
    with pytest.raises(SweepError, match="run.duration"):
        sweep([tiny_bed], "60", "2", out, scene=from_dict({"run": {"duration": 0.005}}, base=shot), client=client, quiet=True)


def test_a_worker_killed_mid_sweep_still_gives_every_row(tiny_bed, shot, client, tmp_path):
    out = tmp_path / "sweep"
    pids = client.run(os.getpid)
    killed = {}

    def kill_a_busy_worker():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            busy = [a for a, keys in client.processing().items() if keys and a in pids]
            if busy and any((out / "runs").glob("*.h5.tmp")):
                killed.update(pid=pids[busy[0]], rows=len(read_results(out / "results.csv")))
                os.kill(killed["pid"], signal.SIGKILL)
            time.sleep(0.005)

    thread = threading.Thread(target=kill_a_busy_worker)
    thread.start()
    try:
        report = sweep([tiny_bed], "60,70", "2,3", out, scene=shot, client=client, retries=2, quiet=True)
    finally:
        thread.join()
    assert killed and killed["rows"] < 4  # killed while runs were left
    assert killed["pid"] not in client.run(os.getpid).values()
    rows = read_results(out / "results.csv")
    assert len(rows) == 4 and len(_ok(rows)) == 4, rows
    assert report.ok == 4


def test_a_failing_run_is_recorded_and_the_others_finish(tiny_bed, shot, client, tmp_path):
    # At 3 degrees the path back from the aim leaves the bin: the launch is refused.
    out = tmp_path / "sweep"
    report = sweep([tiny_bed], "3,70", "2", out, scene=shot, client=client, quiet=True)
    rows = {float(r["angle_deg"]): r for r in read_results(out / "results.csv")}
    assert (report.ok, report.failed) == (1, 1) and set(rows) == {3.0, 70.0}
    assert rows[70.0]["status"] == "ok"
    assert rows[3.0]["status"] == "failed" and "outside the bin" in rows[3.0]["error"]
    assert not (out / rows[3.0]["file"]).exists()
    line = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines() if '"failed"' in x]
    assert line and line[0]["error"] == rows[3.0]["error"]
    # A rerun redoes the failed run only (and it fails again the same way).
    again = sweep([tiny_bed], "3,70", "2", out, scene=shot, client=client, quiet=True)
    assert (again.skipped, again.ran, again.failed) == (1, 1, 1)
    assert len(read_results(out / "results.csv")) == 2


def test_the_command_names_a_bad_range(tiny_bed, tmp_path, capsys):
    assert cli.main(["sweep", str(tiny_bed), "--angles", "20:70", "--speeds", "1", "-o", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "angles = '20:70'" in err and "start:stop:step" in err


def test_without_dask_the_sweep_says_what_to_install(tiny_bed, shot, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(SweepError, match=r"pip install 'dfem\[sweep\]'"):
        sweep([tiny_bed], "70", "2", tmp_path / "s", scene=shot, quiet=True)


class _Terminal:
    def __init__(self, tty):
        self.text, self.tty = "", tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return self.tty


def test_the_progress_line_is_rewritten_on_a_terminal_and_appended_otherwise():
    from dfem.sweep import SweepProgress

    for tty in (True, False):
        out = _Terminal(tty)
        p = SweepProgress(total=5, skipped=1, stream=out)
        p.finished({"status": "ok", "wall_time_s": 10.0, "run_id": "a"}, running=2, workers=2)
        p.finished({"status": "failed", "wall_time_s": 2.0, "run_id": "b", "error": "boom"}, running=2, workers=2)
        last = p.line(running=2, workers=2)
        # 2 runs left of 5 (1 skipped, 1 ok, 1 failed): the ok run's 10 s x ceil(2 / 2) = 10 s.
        assert "2/5 done (1 skipped), 2 running, 1 failed, ETA 10 s" in last
        assert (out.text.count("\r") >= 2 and "\n" not in out.text) if tty else (out.text.count("\n") == 2 and "b failed: boom" in out.text)


def test_a_second_sweep_into_a_busy_directory_is_refused(tiny_bed, shot, tmp_path):
    import fcntl

    out = tmp_path / "s"
    out.mkdir()
    fd = os.open(out / ".sweep.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a running sweep holds it
    try:
        with pytest.raises(SweepError, match="another sweep is writing"):
            sweep([tiny_bed], "70", "2", out, scene=shot, quiet=True)
    finally:
        os.close(fd)


def _frames(path):
    with open_run(path) as run:
        run.verify()
        return [(f.step, f.positions, f.velocities) for f in (run.frame(i) for i in range(run.n_frames))]


def test_a_task_cut_short_is_resumed_from_its_checkpoint_and_ends_as_if_never_stopped(tiny_bed, shot, tmp_path, monkeypatch):
    """A SIGTERM at a job's time limit (here raised from inside the run, as the
    command line's handler does) leaves the task's .tmp with a checkpoint; the next try
    of the task continues it and ends with the frames of a run never stopped."""
    import dfem.impact
    from dfem.progress import Progress, Terminated
    from dfem.sweep import run_impact

    spec = asdict(plan([tiny_bed], [70], [3], scene=shot)[0])
    whole = run_impact(spec, str(tmp_path / "whole"))
    assert whole["status"] == "ok" and whole["resumed_at_s"] is None

    class StoppedMidway(Progress):
        def update(self, step, t, dt, note=""):
            if t > 0.5 * shot.run.duration:
                raise Terminated

    out = tmp_path / "cut"
    monkeypatch.setattr(dfem.impact, "Progress", StoppedMidway)
    with pytest.raises(Terminated):
        run_impact(spec, str(out))
    monkeypatch.undo()
    tmp = out / "runs" / f"{spec['run_id']}.h5.tmp"
    with open_run(tmp) as run:
        assert run.status == "running" and run.attrs["stop_reason"].startswith("terminated (SIGTERM) at t = ")
        cut_at = float(run.checkpoint[1]["time"])
    assert 0 < cut_at < shot.run.duration

    # A failure of the resumed run itself (a full disk) is the row's failure, not a reason
    # to throw the checkpoint away and start again.
    real_impact = dfem.impact.impact

    def disk_full_on_resume(*args, resume=False, **kwargs):
        if resume:
            raise OSError(28, "No space left on device")
        return real_impact(*args, **kwargs)

    monkeypatch.setattr(dfem.impact, "impact", disk_full_on_resume)
    failed = run_impact(spec, str(out))
    monkeypatch.undo()
    assert failed["status"] == "failed" and "No space left on device" in failed["error"], failed
    with open_run(tmp) as run:
        assert float(run.checkpoint[1]["time"]) == cut_at  # kept for the next try

    row = run_impact(spec, str(out))
    assert row["status"] == "ok" and row["resumed_at_s"] == cut_at and not tmp.exists()
    a, b = _frames(out / row["file"]), _frames(tmp_path / "whole" / whole["file"])
    assert len(a) == len(b)
    for (sa, xa, va), (sb, xb, vb) in zip(a, b):
        assert sa == sb and (xa == xb).all() and (va == vb).all()
    assert {k: v for k, v in row.items() if k not in ("wall_time_s", "resumed_at_s")} == \
        {k: v for k, v in whole.items() if k not in ("wall_time_s", "resumed_at_s")}

    # A .tmp that cannot be resumed (damaged) is started again.
    (out / row["file"]).unlink()
    tmp.write_bytes(b"not an HDF5 file")
    again = run_impact(spec, str(out))
    assert again["status"] == "ok" and again["resumed_at_s"] is None and _frames(out / again["file"])[-1][0] == b[-1][0]
