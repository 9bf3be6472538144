"""Sweeps: many impacts into settled beds, one Dask task per impact.

A sweep is the grid bed x angle x speed x replicate. Every point is one call of
:func:`dfem.impact.impact` in a Dask worker, writing ``DIR/runs/<run_id>.h5.tmp``
and renaming it to ``DIR/runs/<run_id>.h5`` only once the run is complete;
the worker then measures the row (class, Froude number, speed and angle at
first contact, transient crater depth, impact-site packing, energy balance,
wall time) and the client appends it to ``DIR/results.csv`` and
``DIR/results.jsonl`` (one line each, flushed as each run finishes; only the
client process writes them).

Replicates move the aim point along the surface: replicate ``k`` aims at
``aim_x + o_k * aim_spacing`` with ``o_k = 0, +1, -1, +2, -2, ...`` (replicate 0
is the scene's own aim; :func:`replicate_offset`), ``aim_spacing`` by default
one projectile radius. A scene that fires from a fixed start (``projectile.start_x``,
the reference study's set-up, where the aim moves with the angle) moves the start
instead, and each row's ``aim_x_m`` is where its run was aimed. The grid is therefore deterministic: the same command
gives the same runs.

Rerunning the same sweep into the same ``DIR`` skips every run whose file is
complete and whose row is ``ok``; it redoes failed and missing ones (a complete
file without its row is measured again, not simulated again). A failed run (any
exception in the worker, or a worker that died ``allowed-failures`` times
running it: ``KilledWorker``) is recorded with its message and does not stop
the others. ``DIR/sweep.json`` keeps the scene of every bed; a rerun with
another scene into the same ``DIR`` is refused, naming the fields that differ.

By default the sweep starts a ``dask.distributed.LocalCluster`` sized to the
machine: one single-threaded worker process per core, the engine on one thread
per worker (``numerics.threads = 1``) and OpenBLAS/OpenMP/MKL pinned to one
thread in the workers. ``scheduler="tcp://host:8786"`` connects to any running
cluster; ``client=`` uses a :class:`dask.distributed.Client` you made (for
example on a dask-jobqueue ``SLURMCluster``, see ``docs/sweep.md``). Workers
must see the bed files and ``DIR`` at the same paths (a shared file system).
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

#: Columns of results.csv, in order (SI units; empty when not available).
COLUMNS = (
    "run_id", "bed", "angle_deg", "speed_m_s", "replicate", "aim_x_m", "status", "class", "froude",
    "speed_at_contact_m_s", "angle_at_contact_deg", "crater_depth_m", "site_packing",
    "energy_balance_relative_max", "wall_time_s", "resumed_at_s", "error", "file",
)
#: Environment of the workers of the default LocalCluster: numerical libraries on one thread.
PINNED_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
RESULTS_CSV, RESULTS_JSONL, SWEEP_JSON, RUNS = "results.csv", "results.jsonl", "sweep.json", "runs"
_RANGE_HELP = "'start:stop:step' (stop included, step > 0), a comma list such as '20,45,70', or both ('3,20:70:10')"


class SweepError(ValueError):
    """A sweep that cannot start as asked (bad grid, beds, directory or missing Dask)."""


# ----- the grid ----------------------------------------------------------------

def parse_values(text: str, name: str = "values") -> list[float]:
    """The numbers of ``"start:stop:step"`` (stop included when the steps reach it within
    1e-9 of a step; float-safe), of a comma list ``"a,b,c"``, or of a comma list of both
    (``"3,20:70:10"``), in the order given. SweepError names `name` and what is allowed
    when `text` is none of these."""
    s = str(text).strip()
    bad = SweepError(f"{name} = {text!r}: must be {_RANGE_HELP}")
    values: list[float] = []
    for piece in (p.strip() for p in s.split(",")):
        if not piece:
            continue
        try:
            parts = [float(p) for p in piece.split(":")]
        except ValueError:
            raise bad from None
        if not all(math.isfinite(v) for v in parts) or len(parts) not in (1, 3):
            raise bad
        if len(parts) == 1:
            values.append(parts[0])
            continue
        a, b, step = parts
        if step <= 0 or b < a:
            raise SweepError(f"{name} = {text!r}: {piece!r} needs start <= stop and step > 0 ({_RANGE_HELP})")
        n = int(math.floor((b - a) / step + 1e-9)) + 1
        if len(values) + n > 100_000:
            raise SweepError(f"{name} = {text!r}: more than 100000 values")
        values.extend(round(a + i * step, 12) for i in range(n))
    if not values:
        raise bad
    return values


def replicate_offset(k: int) -> int:
    """Multiple of the aim spacing that replicate `k` (0-based) is aimed at: 0, +1, -1, +2, -2, ..."""
    return (k + 1) // 2 * (1 if k % 2 else -1)


@dataclass(frozen=True)
class RunSpec:
    """One impact of a sweep: which bed, launch angle (degrees from the horizontal), speed
    (m/s), replicate and aim point (m), with the full scene as TOML text."""

    run_id: str
    bed: str  #: absolute path of the settled bed file (workers elsewhere must see it there)
    bed_label: str  #: the bed file's stem, as in run_id and the results' ``bed`` column
    angle_deg: float
    speed_m_s: float
    replicate: int
    aim_x_m: float | None  #: None for shots from ``projectile.start_x``: the row takes its run's aim
    scene_toml: str = field(repr=False)

    @property
    def file(self) -> str:
        """The run file, relative to the sweep directory."""
        return f"{RUNS}/{self.run_id}.h5"


def run_id(bed_label: str, angle_deg: float, speed_m_s: float, replicate: int) -> str:
    """The name of one run: ``<bed>_a<angle>_v<speed>_r<replicate>`` (``%g`` numbers)."""
    return f"{bed_label}_a{angle_deg:g}_v{speed_m_s:g}_r{replicate}"


def _bed_scene(bed: Path):
    from .io import open_run
    from .scene import from_toml

    if not bed.exists():
        raise SweepError(f"bed {bed}: no such file")
    try:
        with open_run(bed) as run:
            if run.kind != "bed":
                raise SweepError(f"bed {bed}: is a {run.kind!r} file, expected a settled bed (dfem settle)")
            if not str(run.attrs.get("status", "")).startswith("complete"):
                raise SweepError(f"bed {bed}: is not settled (status {run.attrs.get('status')!r}); run `dfem settle` to the end")
            return from_toml(run.scene_text)
    except OSError as e:
        raise SweepError(f"bed {bed}: cannot be read ({e})") from None


def plan(beds, angles, speeds, replicates: int = 1, aim_spacing: float | None = None, scene=None,
         engine_threads: int = 1) -> list[RunSpec]:
    """Every run of the grid, in the order bed, angle, speed, replicate.

    beds : paths of settled bed files. angles : degrees; speeds : m/s (lists, or strings
    for :func:`parse_values`). replicates : runs per cell, aims moved by
    :func:`replicate_offset` x `aim_spacing` (m, default the projectile radius).
    scene : Scene, scene file or preset name whose projectile, run, outputs, effects and
    numerics are used (default: each bed's own scene). engine_threads : the engine's
    threads per run. Every scene is validated here: SweepError lists the problems.
    """
    from .scene import Scene, SceneError, from_dict, load, to_dict, to_toml

    angles = parse_values(angles, "angles") if isinstance(angles, str) else [float(a) for a in angles]
    speeds = parse_values(speeds, "speeds") if isinstance(speeds, str) else [float(v) for v in speeds]
    if isinstance(replicates, bool) or not isinstance(replicates, int) or replicates < 1:
        raise SweepError(f"replicates = {replicates!r}: must be an integer >= 1")
    if aim_spacing is not None and not (isinstance(aim_spacing, (int, float)) and math.isfinite(aim_spacing) and aim_spacing > 0):
        raise SweepError(f"aim_spacing = {aim_spacing!r}: must be a finite number > 0 (m)")
    if isinstance(engine_threads, bool) or not isinstance(engine_threads, int) or not 1 <= engine_threads <= 1024:
        raise SweepError(f"engine_threads = {engine_threads!r}: must be an integer in [1, 1024]")
    beds = [Path(b) for b in ([beds] if isinstance(beds, (str, Path)) else beds)]
    if not beds:
        raise SweepError("beds: give at least one settled bed file")
    labels = [b.stem for b in beds]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise SweepError(f"beds: two beds named {', '.join(twice)} (run ids use the file's stem); rename one")
    if isinstance(scene, (str, Path)):
        scene = load(str(scene))
    if scene is not None and not isinstance(scene, Scene):
        raise SweepError(f"scene = {scene!r}: must be a Scene, a scene file or a preset name")
    specs = []
    for bed, label in zip(beds, labels):
        bed_scene = _bed_scene(bed)
        base = (scene or bed_scene).copy()
        base.bed, base.materials.grain = bed_scene.bed, bed_scene.materials.grain
        base.numerics.threads = engine_threads
        r = 0.5 * base.projectile.diameter
        # Replicates move the aim point, or the start of a shot from a fixed start.
        key, verb = ("start_x", "starts") if base.projectile.start_x is not None else ("aim_x", "aims")
        x0 = getattr(base.projectile, key)
        x0 = x0 if x0 is not None else 0.5 * base.bed.width
        spacing = r if aim_spacing is None else float(aim_spacing)
        problems = []
        for k in range(replicates):
            x = round(x0 + replicate_offset(k) * spacing, 12)
            if not 0 < x < base.bed.width:
                problems.append(f"replicate {k} {verb} at x = {x:g} m, outside the bin (0, {base.bed.width:g}) m of bed "
                                f"{bed}: fewer replicates or a smaller aim spacing ({spacing:g} m)")
        if problems:
            raise SweepError("; ".join(problems))
        for a in angles:
            for v in speeds:
                for k in range(replicates):
                    x = round(x0 + replicate_offset(k) * spacing, 12)
                    aim = x if key == "aim_x" else None
                    over = {"projectile": {"angle_deg": a, "speed": v, key: x}}
                    try:
                        s = from_dict(over, base=base)
                    except SceneError as e:
                        raise SweepError(f"bed {bed}, angle {a:g} deg, speed {v:g} m/s: " + "; ".join(e.problems)) from None
                    specs.append(RunSpec(run_id(label, a, v, k), os.path.abspath(bed), label, a, v, k, aim, to_toml(s)))
    return specs


# ----- one task ------------------------------------------------------------------

_VORONOI_CACHE: dict = {}


def _bed_voronoi(bed: str, vertices, bin_bounds):
    """Set Voronoi of the pre-impact bed, computed once per bed file per worker process."""
    from .analysis import set_voronoi

    st = os.stat(bed)
    key = (os.path.abspath(bed), st.st_mtime_ns, st.st_size, vertices.shape)
    if key not in _VORONOI_CACHE:
        _VORONOI_CACHE.clear()
        _VORONOI_CACHE[key] = set_voronoi(vertices, bin_bounds)
    return _VORONOI_CACHE[key]


def _one_line(text) -> str:
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _float(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _row(spec: RunSpec | dict, **values) -> dict:
    s = spec if isinstance(spec, dict) else asdict(spec)
    row = {k: None for k in COLUMNS}
    row.update(run_id=s["run_id"], bed=s["bed_label"], angle_deg=s["angle_deg"], speed_m_s=s["speed_m_s"],
               replicate=s["replicate"], aim_x_m=s["aim_x_m"], file=f"{RUNS}/{s['run_id']}.h5")
    row.update(values)
    return row


def file_complete(path) -> bool:
    """Whether the run file `path` exists and its status is complete (it is not opened for writing)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("status", "")).startswith("complete") and "summary" in f
    except (OSError, ValueError):
        return False


def measure_run(path, bed: str, summary: dict | None = None, site_packing: bool = True) -> dict:
    """The result columns measured from the complete impact file `path` (its summary read
    when not given): class, froude, speed (m/s) and angle (degrees) at first contact,
    transient crater depth (m), impact-site mean packing (of the bed's Set Voronoi, once
    per bed and worker; None when ``site_packing`` is off) and the largest relative
    energy balance error."""
    from .analysis import impact_site_packing, measure
    from .io import open_run
    from .records import impact_record

    if summary is None:
        with open_run(path) as run:
            summary = run.summary
    rec = impact_record(path)
    m = measure(rec, only=["class", "crater"])
    cls = m.get("class") or {}
    speed, angle = summary.get("speed_at_contact_m_s"), summary.get("angle_at_contact_deg")
    v_in = summary.get("impact_velocity_m_s")
    if speed is None and summary.get("first_contact_s") is not None and v_in is not None:
        speed = math.hypot(*v_in)  # summaries before contact-defined impacts: the first-contact sample
    if angle is None and summary.get("first_contact_s") is not None:
        angle = summary.get("impact_angle_deg")
    site = None
    if site_packing:
        x = m["impact"]["impact_x_m"]
        if x is not None:
            pre = _bed_voronoi(bed, rec.vertices_pre, rec.bin_bounds)
            site = impact_site_packing(rec.vertices_pre, pre, x, rec.track.radius, bin_bounds=rec.bin_bounds).mean_phi
    return {
        "class": cls.get("label"),
        "froude": _float(summary.get("froude")),
        "speed_at_contact_m_s": _float(speed),
        "angle_at_contact_deg": _float(angle),
        "crater_depth_m": _float((m.get("crater") or {}).get("transient_depth_m")),
        "site_packing": _float(site),
        "aim_x_m": _float(m["impact"]["aim_x_m"]),
        "energy_balance_relative_max": _float(summary.get("energy_balance_relative_max")),
    }


def run_impact(spec: dict, out_dir: str, site_packing: bool = True) -> dict:
    """The task of one run (``spec`` is :class:`RunSpec` as a dict): the impact written to
    ``runs/<run_id>.h5.tmp`` and renamed when complete (a complete file already there is
    measured, not simulated again), then its row (:data:`COLUMNS`). A ``.tmp`` left by an
    earlier try cut short (a stopped sweep, a job's time limit, a killed worker) is resumed
    from its last checkpoint, and the row's ``resumed_at_s`` says from which simulated time
    (s); one that cannot be resumed is started again. Never raises for a failed run: the
    row has ``status = "failed"`` and the error message."""
    t0 = time.monotonic()
    final = Path(out_dir) / RUNS / f"{spec['run_id']}.h5"
    tmp = final.with_name(final.name + ".tmp")
    try:
        summary, resumed_at = None, None
        if not file_complete(final):
            final.parent.mkdir(parents=True, exist_ok=True)
            if not file_complete(tmp):  # a complete .tmp only missed its rename
                summary, resumed_at = _impact_into(tmp, spec)
            os.replace(tmp, final)
        values = measure_run(final, spec["bed"], summary, site_packing)
        return _row(spec, status="ok", wall_time_s=time.monotonic() - t0, resumed_at_s=resumed_at, **values)
    except Exception as e:  # noqa: BLE001 (a failed run is a row, not the sweep's end)
        return _row(spec, status="failed", wall_time_s=time.monotonic() - t0, error=f"{type(e).__name__}: {_one_line(e)}")


def _impact_into(tmp: Path, spec: dict) -> tuple[dict, float | None]:
    """The run of `spec` into `tmp`, resumed from its checkpoint when an earlier try left a
    resumable one: (summary, simulated time resumed from in s, or None when run from the
    start). A .tmp that cannot be resumed (damaged, without a checkpoint, of another scene)
    is started again; a failure of the resumed run itself is the run's failure."""
    from .impact import impact
    from .io import FileInUseError, RunFileError, check_resumable, open_run, repair_truncated
    from .scene import from_toml
    from .simulation import resumed_scene

    scene = from_toml(spec["scene_toml"])
    if tmp.exists():
        try:
            repair_truncated(tmp)  # a worker killed mid-write leaves its file short
            with open_run(tmp) as old:
                _, cp = check_resumable(old, "impact")
                resumed_scene(tmp, scene, from_toml(old.scene_text))
        except FileInUseError:
            raise  # another try of this task is still writing it
        except (RunFileError, OSError):
            pass  # not resumable: start again
        else:
            return impact(spec["bed"], tmp, scene, quiet=True, resume=True), float(cp["time"])
    return impact(spec["bed"], tmp, scene, quiet=True), None


# ----- the results table -----------------------------------------------------------

def read_results(path) -> list[dict]:
    """The rows of a results.csv (strings as written; empty cells are None)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [{k: (v if v != "" else None) for k, v in row.items()} for row in csv.DictReader(f)]


class Results:
    """The sweep's results.csv and results.jsonl: rewritten once with the rows in `keep`
    (results.jsonl keeps its own typed lines for them), then appended and flushed one row
    at a time."""

    def __init__(self, out_dir: Path, keep: list[dict]):
        self.csv_path, self.jsonl_path = out_dir / RESULTS_CSV, out_dir / RESULTS_JSONL
        old_json = {}
        if self.jsonl_path.exists():
            for line in self.jsonl_path.read_text().splitlines():
                try:
                    r = json.loads(line)
                    old_json[r["run_id"]] = r
                except (ValueError, KeyError, TypeError):
                    continue
        # Rewritten whole once (the kept rows only), then appended to.
        tmp = self.csv_path.with_name(RESULTS_CSV + ".tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
            w.writeheader()
            w.writerows(keep)
        os.replace(tmp, self.csv_path)
        tmp = self.jsonl_path.with_name(RESULTS_JSONL + ".tmp")
        with open(tmp, "w") as f:
            for r in keep:
                f.write(json.dumps(old_json.get(r["run_id"], r)) + "\n")
        os.replace(tmp, self.jsonl_path)
        self._csv = open(self.csv_path, "a", newline="")
        self._writer = csv.DictWriter(self._csv, fieldnames=COLUMNS, extrasaction="ignore")
        self._jsonl = open(self.jsonl_path, "a")

    def append(self, row: dict) -> None:
        """Appends one row to both files and flushes them."""
        self._writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in COLUMNS})
        self._csv.flush()
        self._jsonl.write(json.dumps({k: row.get(k) for k in COLUMNS}) + "\n")
        self._jsonl.flush()

    def close(self) -> None:
        """Closes both files."""
        self._csv.close()
        self._jsonl.close()


# ----- progress ----------------------------------------------------------------

class SweepProgress:
    """One line for the whole sweep: done / running / failed of total and an ETA (mean wall
    time of the runs finished ok (of the failed ones while none is) x the runs left / the
    workers); refreshed in place on a TTY, a plain line per finished run otherwise.
    "running" is the runs left, at most one per worker thread."""

    def __init__(self, total: int, skipped: int, quiet: bool = False, stream=None):
        self.total, self.skipped, self.quiet = total, skipped, quiet
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = self.failed = 0
        self.walls: list[float] = []  # of the runs that succeeded (a failed launch takes no time)
        self.failed_walls: list[float] = []
        self.start = time.monotonic()

    def line(self, running: int, workers: int) -> str:
        """The progress text."""
        left = self.total - self.skipped - self.done - self.failed
        walls = self.walls or self.failed_walls
        mean = sum(walls) / len(walls) if walls else None
        eta = "?" if mean is None else f"{mean * math.ceil(left / max(workers, 1)):.0f} s"
        skipped = f" ({self.skipped} skipped)" if self.skipped else ""
        return (f"sweep: {self.skipped + self.done}/{self.total} done{skipped}, {running} running, {self.failed} failed, "
                f"ETA {eta} ({workers} workers, {time.monotonic() - self.start:.0f} s)")

    def finished(self, row: dict, running: int, workers: int) -> None:
        """Counts one finished run (its ``status`` and ``wall_time_s``) and shows the line."""
        if row.get("status") == "ok":
            self.done += 1
        else:
            self.failed += 1
        if row.get("wall_time_s") is not None:
            (self.walls if row.get("status") == "ok" else self.failed_walls).append(float(row["wall_time_s"]))
        if self.quiet:
            return
        if self.tty:
            self.refresh(running, workers)
        else:
            note = "" if row.get("status") == "ok" else f" [{row['run_id']} failed: {row.get('error')}]"
            self.stream.write(self.line(running, workers) + note + "\n")
            self.stream.flush()

    def refresh(self, running: int, workers: int) -> None:
        """Rewrites the line in place (TTY only)."""
        if self.tty and not self.quiet:
            self.stream.write("\r" + self.line(running, workers) + "   ")
            self.stream.flush()

    def note(self, text: str) -> None:
        """A message on its own line."""
        if not self.quiet:
            self.stream.write(("\n" if self.tty and (self.done or self.failed) else "") + text + "\n")
            self.stream.flush()


# ----- the sweep -----------------------------------------------------------------

@dataclass
class SweepReport:
    """What a sweep did: runs in the grid, skipped (already complete), run now, ok and failed
    among those run now, wall time (s), the results table and the rows written now."""

    total: int
    skipped: int
    ran: int
    ok: int
    failed: int
    wall_time_s: float
    results: Path
    rows: list = field(default_factory=list)
    dashboard: str | None = None
    behaviour: Path | None = None


def _dask():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SweepError("sweeps need Dask: pip install 'dfem[sweep]' (dask[distributed], dask-jobqueue)") from None
    import distributed

    return distributed


def _check_directory(out_dir: Path, specs: list[RunSpec]) -> None:
    """Refuses a directory holding a sweep of another scene; records this sweep's scenes."""
    from .scene import differences, from_toml

    scenes = {}
    for s in specs:
        scenes.setdefault(s.bed_label, s.scene_toml)
    path = out_dir / SWEEP_JSON
    if path.exists():
        try:
            old = json.loads(path.read_text()).get("scenes", {})
        except ValueError:
            old = {}
        ignore = ("projectile.angle_deg", "projectile.speed", "projectile.aim_x", "projectile.start_x", "numerics.threads")
        for label, text in scenes.items():
            if label in old:
                diff = differences(from_toml(text), from_toml(old[label]), ignore=ignore)
                if diff:
                    raise SweepError(f"-o {out_dir}: holds a sweep of bed {label} with another scene ({'; '.join(diff)}, "
                                     "'the file' being its sweep.json); use another directory or the same scene")
        old.update(scenes)
        scenes = old
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"scenes": scenes}, indent=1))
    os.replace(tmp, path)


def default_workers() -> int:
    """Worker processes of the default cluster: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


def local_cluster(n_workers: int | None = None, **kwargs):
    """A ``dask.distributed.LocalCluster`` for sweeps: `n_workers` (default: the cores)
    single-threaded worker processes with OpenBLAS/OpenMP/MKL pinned to one thread."""
    distributed = _dask()
    opts = dict(n_workers=n_workers or default_workers(), threads_per_worker=1, processes=True, env=dict(PINNED_ENV),
                dashboard_address=":0")
    opts.update(kwargs)
    return distributed.LocalCluster(**opts)


def sweep(beds, angles, speeds, out_dir, *, replicates: int = 1, aim_spacing: float | None = None, scene=None,
          client=None, scheduler: str | None = None, n_workers: int | None = None, retries: int = 1,
          site_packing: bool = True, quiet: bool = False, stream=None) -> SweepReport:
    """Runs every impact of the grid (see :func:`plan`) on Dask into `out_dir`; returns a SweepReport.

    client : a ``dask.distributed.Client`` to use (your cluster); else scheduler : the address
    of a running scheduler; else a :func:`local_cluster` of `n_workers` processes (default:
    one per core) for the sweep's duration. retries : extra tries of a task whose worker
    died or whose task raised outside the run (a run's own failure is a row, not retried).
    site_packing : measure the impact-site packing (one Set Voronoi per bed and worker).
    Progress on `stream` (default stderr) unless `quiet`.
    """
    t0 = time.monotonic()
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise SweepError(f"retries = {retries!r}: must be an integer >= 0")
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1):
        raise SweepError(f"workers = {n_workers!r}: must be an integer >= 1")
    specs = plan(beds, angles, speeds, replicates, aim_spacing, scene)
    distributed = _dask()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / RUNS).mkdir(exist_ok=True)
    lock = _lock_directory(out_dir)
    try:
        return _sweep(specs, out_dir, distributed, client, scheduler, n_workers, retries, site_packing, quiet, stream, t0)
    finally:
        os.close(lock)


def _lock_directory(out_dir: Path) -> int:
    """An fd holding an exclusive flock on ``DIR/.sweep.lock``; SweepError if another sweep holds it."""
    fd = os.open(out_dir / ".sweep.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # pragma: no cover (no flock: no protection)
        pass
    except OSError:
        os.close(fd)
        raise SweepError(f"-o {out_dir}: another sweep is writing this directory; wait for it or choose another") from None
    return fd


def _sweep(specs, out_dir, distributed, client, scheduler, n_workers, retries, site_packing, quiet, stream, t0) -> SweepReport:
    """The body of :func:`sweep`, with the directory locked."""
    _check_directory(out_dir, specs)
    ids = {s.run_id for s in specs}
    old = {r["run_id"]: r for r in read_results(out_dir / RESULTS_CSV) if r.get("run_id")}
    todo, keep = [], [r for k, r in old.items() if k not in ids]  # rows of other grids are kept
    for s in specs:
        r = old.get(s.run_id)
        if r is not None and r.get("status") == "ok" and file_complete(out_dir / s.file):
            keep.append(r)
        else:
            todo.append(s)
    progress = SweepProgress(len(specs), len(specs) - len(todo), quiet, stream)
    results = Results(out_dir, keep)
    rows: list[dict] = []
    own_cluster = None
    dashboard = None
    try:
        if todo:
            if client is None:
                if scheduler is not None:
                    client = distributed.Client(scheduler)
                else:
                    own_cluster = local_cluster(n_workers)
                    client = distributed.Client(own_cluster)
                own_client = True
            else:
                own_client = False
            try:
                dashboard = getattr(client, "dashboard_link", None)
                if dashboard:
                    progress.note(f"dask dashboard: {dashboard}")
                rows = _run_all(client, distributed, todo, out_dir, site_packing, retries, progress, results)
            finally:
                if own_client:
                    client.close()
    finally:
        results.close()
        if own_cluster is not None:
            own_cluster.close()
    progress.note(progress.line(0, 0).split(", ETA")[0] + f"; results: {out_dir / RESULTS_CSV}")
    try:
        behaviour = write_behaviour_map(out_dir)
        progress.note(f"behaviour map: {behaviour} and {behaviour.with_suffix('.png')}")
    except (ValueError, OSError) as e:  # the table is complete; only the map could not be drawn
        behaviour = None
        progress.note(f"behaviour map not written: {_one_line(e)}")
    ok = sum(r["status"] == "ok" for r in rows)
    return SweepReport(len(specs), len(specs) - len(todo), len(rows), ok, len(rows) - ok, time.monotonic() - t0,
                       out_dir / RESULTS_CSV, rows, dashboard, behaviour)


def json_safe(x):
    """`x` with NaN as None and arrays as lists (for json.dumps)."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if hasattr(x, "tolist"):
        return json_safe(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_behaviour_map(out_dir) -> Path:
    """The behaviour map of the sweep in `out_dir` from its results.csv: per (angle, speed) cell
    the class counts, probabilities, majority and agreement, and per angle the full-stop /
    ricochet boundary with its spread (:func:`dfem.analysis.behaviour.behaviour_statistics`),
    written to ``behaviour.json``, and the figure with the paper's markers
    (``behaviour.png``, :func:`dfem.analysis.figures.behaviour_map_uncertain`). Returns the
    JSON's path. ValueError when the table has no row."""
    from dataclasses import asdict as _asdict

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .analysis import figures
    from .analysis.behaviour import behaviour_statistics
    from .scene import from_toml

    out_dir = Path(out_dir)
    rows = []
    for r in read_results(out_dir / RESULTS_CSV):
        depth = _float(r.get("crater_depth_m"))
        rows.append({"angle_deg": float(r["angle_deg"]), "speed_m_s": float(r["speed_m_s"]), "status": r["status"],
                     "class": r.get("class"), "bed": r.get("bed"), "replicate": r.get("replicate"), "crater_depth_m": depth})
    if not rows:
        raise ValueError(f"{out_dir / RESULTS_CSV}: no rows")
    bm = behaviour_statistics(rows)
    radius, gravity = None, None
    try:
        scenes = json.loads((out_dir / SWEEP_JSON).read_text()).get("scenes", {})
        sc = from_toml(next(iter(scenes.values())))
        radius, gravity = 0.5 * sc.projectile.diameter, sc.gravity.g
    except (OSError, ValueError, StopIteration):
        pass
    path = out_dir / "behaviour.json"
    doc = {"cells": [_asdict(c) for c in bm.cells], "boundaries": [_asdict(b) for b in bm.boundaries],
           "ricochet_classes": list(bm.ricochet_classes), "runs": len(rows),
           "projectile_radius_m": radius, "gravity_m_s2": gravity}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(json_safe(doc), indent=1))
    os.replace(tmp, path)
    kw = {} if radius is None else {"radius": radius, "gravity": gravity}
    fig = figures.behaviour_map_uncertain(bm, title=f"{len(rows)} runs ({out_dir.name})", **kw)
    fig.savefig(path.with_suffix(".png"), dpi=150)
    plt.close(fig)
    return path


def _workers(client) -> int:
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 (a scheduler between restarts)
        return 1


def _run_all(client, distributed, todo, out_dir, site_packing, retries, progress, results) -> list[dict]:
    """Submits one task per run and writes each row as it arrives."""
    futures = {}
    for s in todo:
        d = asdict(s)
        f = client.submit(run_impact, d, str(out_dir.resolve()), site_packing, key=f"dfem-impact-{s.run_id}-{time.time_ns()}",
                          retries=retries, pure=False)
        futures[f] = d
    pending = set(futures)
    rows = []
    workers, polled = _workers(client), time.monotonic()
    ac = distributed.as_completed(futures)
    try:
        while pending:
            batch = ac.next_batch(block=False) if ac.has_ready() else []
            if time.monotonic() - polled > 2.0:
                workers, polled = _workers(client), time.monotonic()
            for f in batch:
                pending.discard(f)
                spec = futures[f]
                try:
                    row = f.result()
                except distributed.KilledWorker as e:
                    row = _row(spec, status="failed", error=f"KilledWorker: the worker running it died too often ({_one_line(e)})")
                except Exception as e:  # noqa: BLE001 (recorded; the sweep goes on)
                    row = _row(spec, status="failed", error=f"{type(e).__name__}: {_one_line(e)}")
                results.append(row)
                rows.append(row)
                progress.finished(row, min(len(pending), workers), workers)
            if not batch:
                progress.refresh(min(len(pending), workers), workers)
                time.sleep(0.2)
    except BaseException:
        client.cancel(list(pending))
        raise
    return rows
