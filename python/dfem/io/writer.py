"""The writer of run files (:class:`RunWriter`) and the rules of resuming one.

Writing is incremental and flushed after every call, so an interrupted run
leaves a readable file (status ``"running"``) holding every frame written so
far and the last checkpoint. A frame is committed in two flushes: its datasets
(and their checksums) first, then the frame count ``/frames`` attribute
``n_frames``; a reader never counts a frame past it.

Nothing is lost when the disk fills or a file-size limit is hit: before each
write the writer reserves room for it in the file (``posix_fallocate``), so the
failure comes before HDF5 writes anything; the file is then marked
``"failed: write: <reason>"``, keeps every complete frame and can be resumed
(:class:`RunWriteError`).

Writers hold an exclusive ``flock`` on the file (a second writer is refused with
:class:`FileInUseError`) and open it without HDF5 file locking, so that
``dfem info`` or an analysis can read a file while a run is still writing it.
"""

from __future__ import annotations

import errno
import json
import logging
import os
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from ..model import ModelInfo, checked_array as _array
from .layout import (
    _FRAME_DATASETS, _ROOT_ATTRS, _ROWS_CHUNK, _STATE_CHUNK, CHECKSUM_COLUMNS, CONTACT_FIELDS, FORMAT,
    FORMAT_VERSION, KINDS, TRACK_FIELDS, FileInUseError, RunFileError, RunWriteError, _append_rows,
    _check_format, _clock_crc, _crc, _first_after, _MODEL_ARRAYS, _n_frames, _open_h5, _os_reason, _plain,
    _filter, _read_model, _resizable, _room, _row_crcs, _RunFile, _write_at, _write_model, ATTRS_CRC, ROW_CRC, _attrs_crc,
    truncation,
)

log = logging.getLogger("dfem.io")

_RESERVE_SLACK = 1 << 16  # bytes reserved beyond 1.25 times a write's payload (HDF5 metadata, status)
_BROKEN: list[Path] = []  # files whose HDF5 write failed mid-way: the process must not close them


def broken_files() -> list[Path]:
    """Run files whose HDF5 write failed mid-way in this process. Closing them (or
    letting the interpreter close them at exit) makes HDF5 write a damaged cache
    and can crash it: a process with any should end with ``os._exit``."""
    return list(_BROKEN)


def repair_truncated(path) -> bool:
    """Zero-fill the end of a run file that HDF5 left shorter than it expects (a write that
    failed mid-way), under the writer's lock; True if it was repaired. What the zeros stand
    for (the write that failed) is not counted: the frame count and the checksums tell."""
    path = Path(path)
    if not path.is_file():
        return False
    try:
        h5py.File(path, "r", locking=False).close()
        return False
    except OSError as e:
        cut = truncation(e)
        if cut is None or cut[1] <= cut[0]:
            return False
    fd = _lock(path, create=False)
    try:
        os.truncate(path, cut[1])
    finally:
        os.close(fd)
    log.warning("%s: repaired a truncated file (%d of %d bytes; a write had failed mid-way)", path, *cut)
    return True


def _check_resumable(f, path, kind=None, reopen_complete=False):
    """RunFileError unless ``f`` (an open run file) can be continued: of ``kind`` (if given)
    and not complete (unless ``reopen_complete``)."""
    file_kind = _plain(f.attrs["kind"])
    if kind is not None and file_kind != kind:
        command = "dfem settle" if file_kind == "bed" else "dfem impact"
        article = {"bed": "a bed", "impact": "an impact"}
        raise RunFileError(f"{path}: is {article.get(file_kind, repr(file_kind))} file, not {article.get(kind, kind)} "
                           f"file; --resume continues a file of its own kind (resume it with `{command} ... --resume`)")
    status = str(_plain(f.attrs["status"]))
    if status == "complete" and not reopen_complete:
        reason = _plain(f.attrs.get("stop_reason")) or "complete"
        raise RunFileError(f"{path}: the run is complete ({reason}); there is nothing to resume "
                           "(start a new run with another output path)")


def check_resumable(run, kind: str):
    """RunFileError unless ``run`` can be resumed as a ``kind`` run: the right kind, not
    complete, undamaged (:meth:`Run.verify`), with a valid checkpoint. Returns the checkpoint."""
    _check_resumable(run.file, run.path, kind)
    run.verify()  # every frame kept, the checkpoint, the scene: a damaged file is not continued
    ck = run.checkpoint
    if ck is None:
        raise RunFileError(f"{run.path}: has no valid checkpoint to resume from (status {run.status!r})")
    return ck


def _lock(path: Path, create: bool) -> int:
    """An fd of ``path`` holding an exclusive ``flock`` (non-blocking); FileInUseError if another
    process holds the file. With ``create`` the file is created if missing (never truncated)."""
    try:
        fd = os.open(path, os.O_RDWR | (os.O_CREAT if create else 0), 0o666)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # pragma: no cover (no flock on this platform: no protection)
        pass
    except OSError:
        os.close(fd)
        raise FileInUseError(f"{path}: is in use by another process (another run writing it, or a reader "
                             "holding it open); wait for it to finish or choose another output path") from None
    return fd


class RunWriter(_RunFile):
    """Writes a run file incrementally (context manager); every method flushes.

    path : file to create (overwritten). kind : "bed" or "impact".
    scene_text : the validated scene as TOML. model : ModelInfo. seed : int, the bed's seed.
    attrs : extra root attributes (str, numbers or arrays; not the reserved names).
    stress, strain, contacts : whether frames carry element stress, strain and contacts.
    gzip : compress the frame datasets (smaller, slower; off by default); the same as
    ``compression="gzip"``. compression : "none", "gzip" or "lzf" (HDF5 filters of the frame
    datasets, with byte shuffling); compression_level : gzip level 1-9 (default 4).

    The file is locked against a second writer (:class:`FileInUseError`). A write
    that fails for lack of room (or any OS error) raises :class:`RunWriteError`
    after marking the file ``"failed: write: <reason>"``; the writer is then closed.
    On an exception inside ``with``, the status becomes ``"failed: <message>"``;
    after KeyboardInterrupt it stays ``"running"`` (resumable) with stop_reason
    ``"interrupted"``. Leaving ``with`` normally does not mark the run complete:
    call ``set_status("complete", reason)``.
    """

    def __init__(self, path, kind, scene_text, model: ModelInfo, seed, attrs=None, *, stress=False,
                 strain=False, contacts=False, gzip=False, compression=None, compression_level=None):
        if kind not in KINDS:
            raise ValueError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
        if not isinstance(model, ModelInfo):
            raise TypeError(f"model must be a ModelInfo, got {type(model).__name__}")
        attrs = dict(attrs or {})
        reserved = sorted(set(attrs) & set(_ROOT_ATTRS))
        if reserved:
            raise ValueError(f"attrs: {', '.join(reserved)} are set by RunWriter and cannot be given")
        seed = int(seed)
        if not -(1 << 63) <= seed < (1 << 63):
            raise ValueError(f"seed = {seed}: must fit in a signed 64-bit integer")
        self.path = Path(path)
        self.model = model
        self._h = None
        self._f = None
        self._fd = None
        self._fallocate = True
        compression = _filter("gzip" if gzip and compression in (None, "none") else compression, compression_level)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = _lock(self.path, create=True)
        try:
            f = self._f = _open_h5(self.path, "w")
        except BaseException:
            self._release()
            raise
        text = str(scene_text)
        header = sum(getattr(model, name).nbytes for name in _MODEL_ARRAYS) + len(text.encode())
        with self._writing("the file header", header):
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["kind"] = kind
            f.attrs["dfem_version"] = __version__
            f.attrs["created"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            f.attrs["seed"] = seed
            f.attrs["status"] = "running"
            f.attrs["stop_reason"] = ""
            for key, value in attrs.items():
                f.attrs[key] = value
            scene = f.create_dataset("scene", data=text, dtype=h5py.string_dtype())
            scene.attrs["crc32"] = np.uint32(_crc(text.encode()))
            _write_model(f.create_group("model"), model)
            fr = f.create_group("frames", track_order=True)
            fr.attrs["n_frames"] = np.int64(0)
            n, e = model.n_nodes, model.n_elements
            _resizable(fr, "time", (), np.float64, 1024, None)
            _resizable(fr, "step", (), np.int64, 1024, None)
            _resizable(fr, "positions", (n, 2), np.float64, 1, compression)
            _resizable(fr, "velocities", (n, 2), np.float64, 1, compression)
            if stress:
                _resizable(fr, "stress", (e, 4), np.float64, 1, compression)
            if strain:
                _resizable(fr, "strain", (e, 4), np.float64, 1, compression)
            if contacts:
                c = fr.create_group("contacts", track_order=True)
                offsets = _resizable(c, "offsets", (), np.int64, 1024, None)
                _append_rows(offsets, np.zeros(1, dtype=np.int64))
                for name, (trailing, dtype) in CONTACT_FIELDS.items():
                    _resizable(c, name, trailing, dtype, _ROWS_CHUNK, compression)
            checksum = _resizable(fr, "checksum", (len(CHECKSUM_COLUMNS),), np.uint32, 1024, None)
            checksum.attrs["columns"] = ",".join(CHECKSUM_COLUMNS)
            f.flush()

    @classmethod
    def append(cls, path, kind=None, *, reopen_complete=False) -> "RunWriter":
        """Reopen an existing run file to continue it (mode "a"); its status becomes "running" again.

        kind : "bed" or "impact" to refuse a file of the other kind. Refuses (RunFileError,
        nothing written) a complete run (unless ``reopen_complete``) or a damaged one;
        FileInUseError if another process holds it. Typically followed by
        ``truncate_after_step(checkpoint_step)`` and more frames.
        """
        self = cls.__new__(cls)
        self.path = Path(path)
        self._h = None
        self._f = None
        self._fallocate = True
        self._fd = _lock(self.path, create=False)
        try:
            if not h5py.is_hdf5(self.path):
                raise RunFileError(f"{self.path}: not a dfem run file (not an HDF5 file)")
            f = self._f = _open_h5(self.path, "a")
            _check_format(f, self.path)
            _check_resumable(f, self.path, kind, reopen_complete)
            self.model = _read_model(f["model"], self.path)
        except BaseException:
            self.close()
            raise
        with self._writing("the status", 0):
            f.attrs["status"] = "running"
            f.attrs["stop_reason"] = ""
            if "n_frames" not in f["frames"].attrs:  # a file from before commit counts
                f["frames"].attrs["n_frames"] = np.int64(_n_frames(f["frames"]))
            f.flush()
        return self

    # -- context manager -------------------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if self._f and exc_type is not None and _plain(self._f.attrs.get("status")) == "running":
            try:
                if issubclass(exc_type, Exception):
                    self.set_status(f"failed: {exc_type.__name__}: {exc}", stop_reason=str(exc))
                elif issubclass(exc_type, KeyboardInterrupt):
                    self.set_status("running", stop_reason="interrupted")
            except Exception:  # the file is unusable; keep the original error
                log.exception("could not record the failure in %s", self.path)
        self.close()
        return False

    def close(self):
        """Flush and close the file and release the lock (idempotent). The room reserved for the
        next write (at most 1.25 payloads + 64 KiB) stays at the end of the file: HDF5 ignores it."""
        if self.path in _BROKEN:  # HDF5 cannot close it without writing a damaged cache
            self._f = None
            return
        if self._f:
            f, self._f = self._f, None
            try:
                f.flush()
            finally:
                f.close()
        self._release()

    def _release(self):
        if getattr(self, "_fd", None) is not None:
            os.close(self._fd)
            self._fd = None

    def __del__(self):  # an unreferenced writer still releases the HDF5 handle and the lock
        try:
            if getattr(self, "_f", None) and self.path not in _BROKEN:
                self._f.close()
            self._release()
        except Exception:
            pass

    # -- room and failures -----------------------------------------------------------

    def _reserve(self, nbytes: int):
        """Allocate room in the file for ``nbytes`` more (plus a quarter and slack for HDF5's
        metadata) beyond HDF5's end of allocation, so that a full disk or a file-size limit
        shows here, before HDF5 writes anything. OSError if the room cannot be had."""
        try:
            self._reserve_total(self._f.id.get_filesize() + int(1.25 * nbytes) + _RESERVE_SLACK)
        except OSError as e:
            if e.errno in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):  # this filesystem cannot reserve
                self._fallocate = False
                return
            raise

    @contextmanager
    def _writing(self, what: str, nbytes: int):
        """Runs the HDF5 writes of one call: room reserved first; an OS or HDF5 error becomes
        a RunWriteError after the file is marked failed (when HDF5 is still sound) and closed."""
        f = self.file
        try:
            self._reserve(nbytes)
        except OSError as e:
            self._fail(what, _os_reason(e), clean=True)
        try:
            yield f
        except (OSError, RuntimeError) as e:
            if isinstance(e, RunWriteError):
                raise
            self._fail(what, _os_reason(e), clean=False)

    def _fail(self, what, reason, clean):
        """Record a failed write and raise RunWriteError. ``clean``: HDF5 wrote nothing since
        its last flush, so the status can be set (when 16 KiB of room can still be had) and the
        file closed. Otherwise HDF5's state is unknown: the file is left open (see broken_files)."""
        f = self._f
        n = int(f["frames"].attrs.get("n_frames", 0)) if clean and "frames" in f else 0
        if clean:
            try:
                self._reserve_total(f.id.get_filesize() + (16 << 10))  # a status is a few hundred bytes
            except OSError:
                log.info("%s: no room left to mark the file failed", self.path)
            else:
                try:
                    f.attrs["status"] = f"failed: write: {reason} (writing {what})"
                    f.attrs["stop_reason"] = f"write failed after {n} complete frames: {reason}"
                    f.flush()
                except (OSError, RuntimeError):
                    clean = False
        if clean:
            self.close()
        else:
            _BROKEN.append(self.path)
            self._f = None
            self._release()
        raise RunWriteError(self.path, what, reason, clean, n) from None

    def _reserve_total(self, size: int):
        """Make the file at least ``size`` bytes of allocated room (OSError if it cannot be had)."""
        if self._fd is None or not self._fallocate:
            return
        have = os.fstat(self._fd).st_size
        if have < size:
            os.posix_fallocate(self._fd, have, size - have)

    # -- properties ------------------------------------------------------------------

    @property
    def n_frames(self) -> int:
        """Number of frames committed."""
        return _n_frames(self.file["frames"])

    def _handles(self) -> dict:
        """Cached handles of the appended datasets: frame datasets by name, contacts as
        "offsets" and "contacts/<field>", energies as "energies/<term>", track as "track/<column>"."""
        if self._h is None:
            f = self.file
            fr = f["frames"]
            h = {name: fr[name] for name in _FRAME_DATASETS + ("checksum",) if name in fr}
            if "contacts" in fr:
                h["offsets"] = fr["contacts/offsets"]
                h.update({"contacts/" + name: fr["contacts"][name] for name in CONTACT_FIELDS})
            for group in ("energies", "track"):
                if group in f:
                    h.update({f"{group}/{name}": ds for name, ds in f[group].items() if isinstance(ds, h5py.Dataset)})
            self._h = h
        return self._h

    def _columns(self, group) -> dict:
        """Handles of the datasets of ``group`` ("energies" or "track"), by column name."""
        prefix = group + "/"
        return {name[len(prefix):]: ds for name, ds in self._handles().items() if name.startswith(prefix)}

    # -- writing ---------------------------------------------------------------------

    def write_frame(self, time, step, positions, velocities, stress=None, strain=None, contacts=None) -> int:
        """Append one frame; returns its index.

        time : s. step : step number. positions : (n_nodes, 2) float64, m.
        velocities : (n_nodes, 2) float64, m/s.
        stress, strain : (n_elements, 4) float64 (Pa; Almansi), columns xx, yy, xy, zz;
            required exactly when the file was created with stress / strain.
        contacts : dict of arrays as from ``Simulation.contacts()`` (element_a, element_b,
            point, normal, normal_force, tangential_force; other keys ignored);
            required exactly when the file was created with contacts.

        The frame's datasets and checksums are written and flushed first; only then is the
        frame count (``/frames`` attribute ``n_frames``) advanced and flushed.
        """
        h = self._handles()
        n, e = self.model.n_nodes, self.model.n_elements
        pos = _array(positions, np.float64, (n, 2), "positions")
        vel = _array(velocities, np.float64, (n, 2), "velocities")
        per_frame = {"positions": pos, "velocities": vel}
        for name, value in (("stress", stress), ("strain", strain)):
            if (name in h) != (value is not None):
                why = "is required: the file records it" if name in h else "given, but the file was created without it"
                raise ValueError(f"{name} {why}")
            if value is not None:
                per_frame[name] = _array(value, np.float64, (e, 4), name)
        if ("offsets" in h) != (contacts is not None):
            raise ValueError("contacts " + ("are required: the file records them" if "offsets" in h
                                            else "given, but the file was created without them"))
        rows = None
        if contacts is not None:
            missing = [k for k in CONTACT_FIELDS if k not in contacts]
            if missing:
                raise ValueError(f"contacts: missing {', '.join(missing)}")
            m = len(np.reshape(contacts["element_a"], (-1,)))
            rows = {k: _array(np.reshape(contacts[k], (m,) + trailing), dtype, (m,) + trailing, f"contacts[{k!r}]")
                    for k, (trailing, dtype) in CONTACT_FIELDS.items()}
        step, time = int(step), float(time)
        sums = {name: _crc(value) for name, value in per_frame.items()}
        sums["clock"] = _clock_crc(step, time)
        if rows is not None:
            sums["contacts"] = _crc(*rows.values())
        payload = sum(_room(h[name], 1) for name in per_frame) + sum(_room(h[name], 1) for name in ("step", "time"))
        payload += _room(h["checksum"], 1) if "checksum" in h else 0
        if rows is not None:
            payload += sum(_room(h["contacts/" + name], len(v)) for name, v in rows.items()) + _room(h["offsets"], 1)
        k = self.n_frames
        with self._writing(f"frame {k}", payload) as f:
            for name, value in per_frame.items():  # overwrites what an interrupted write left beyond frame k
                _write_at(h[name], k, value[None])
            if rows is not None:
                start = int(h["offsets"][k])
                for name, value in rows.items():
                    _write_at(h["contacts/" + name], start, value)
                _write_at(h["offsets"], k + 1, np.array([start + len(rows["element_a"])], dtype=np.int64))
            _write_at(h["step"], k, np.array([step], dtype=np.int64))
            _write_at(h["time"], k, np.array([time]))
            if "checksum" in h:
                _write_at(h["checksum"], k, np.array([[sums.get(c, 0) for c in CHECKSUM_COLUMNS]], dtype=np.uint32))
            f.flush()
            f["frames"].attrs["n_frames"] = np.int64(k + 1)  # the commit: the frame now counts
            f.flush()
        return k

    def append_energies(self, history: dict):
        """Append energy ledger records.

        history : dict of (k,) arrays, as from ``Simulation.energy_history()``: ``step``,
            ``time`` (s) and the ledger terms (J; ``balance_relative`` a fraction). The
            first call fixes the set of terms; later calls must give the same keys.
        """
        f = self.file
        if "step" not in history or "time" not in history:
            raise ValueError("energies: history must contain 'step' and 'time'")
        k = len(np.reshape(history["step"], (-1,)))
        cols = {name: _array(np.reshape(v, (-1,)), np.int64 if name == "step" else np.float64, (k,),
                             f"energies[{name!r}]") for name, v in history.items()}
        if ROW_CRC in cols:
            raise ValueError(f"energies: {ROW_CRC!r} is the file's row checksum, not a ledger term")
        have = self._columns("energies")
        if "energies" in f:
            terms = {name for name in have if name != ROW_CRC}
            if set(cols) != terms:
                raise ValueError(f"energies: keys {sorted(cols)} differ from the file's {sorted(terms)}")
        new = "energies" not in f
        room = sum(_room(have[name] if name in have else ((), np.float64, _ROWS_CHUNK), k) for name in cols)
        room += _room(have[ROW_CRC] if ROW_CRC in have else ((), np.uint32, _ROWS_CHUNK), k)
        with self._writing("the energy records", room):
            if new:
                g = f.create_group("energies", track_order=True)
                for name, v in cols.items():
                    _resizable(g, name, (), v.dtype, _ROWS_CHUNK, None)
                _resizable(g, ROW_CRC, (), np.uint32, _ROWS_CHUNK, None)
                self._h = None
            table = self._columns("energies")
            n = min(ds.shape[0] for ds in table.values())
            order = [name for name in table if name != ROW_CRC]  # the group's (creation) order
            for name in order:
                _write_at(table[name], n, cols[name])
            if ROW_CRC in table:  # last: a row counts once its checksum is there
                _write_at(table[ROW_CRC], n, _row_crcs([cols[name] for name in order]))
            f.flush()

    def append_track(self, rows: dict):
        """Append projectile track samples (``/track``).

        rows : dict of arrays with exactly the keys time (k,) s, position (k, 2) m,
            velocity (k, 2) m/s, spin (k,) rad/s, in_contact (k,) bool, contact_force (k, 2) N.
        Each call costs about 1 ms (six small HDF5 writes and a flush): append many
        samples per call (e.g. those gathered between two frames) when sampling densely.
        """
        f = self.file
        if set(rows) != set(TRACK_FIELDS):
            raise ValueError(f"track: keys must be {', '.join(TRACK_FIELDS)}; got {', '.join(rows)}")
        k = len(np.reshape(rows["time"], (-1,)))
        cols = {name: _array(np.reshape(rows[name], (k,) + trailing), dtype, (k,) + trailing, f"track[{name!r}]")
                for name, (trailing, dtype) in TRACK_FIELDS.items()}
        have = self._columns("track")
        room = sum(_room(have[name] if name in have else (trailing, dtype, _ROWS_CHUNK), k)
                   for name, (trailing, dtype) in {**TRACK_FIELDS, ROW_CRC: ((), np.uint32)}.items())
        with self._writing("the track", room):
            table = self._track_table()
            n = min(ds.shape[0] for ds in table.values())
            for name in TRACK_FIELDS:
                _write_at(table[name], n, cols[name])
            if ROW_CRC in table:  # last: a sample counts once its checksum is there
                _write_at(table[ROW_CRC], n, _row_crcs([cols[name] for name in TRACK_FIELDS]))
            f.flush()

    def _track_table(self) -> dict:
        """The /track column datasets, created on first use."""
        f = self.file
        if "track" not in f:
            g = f.create_group("track", track_order=True)
            for name, (trailing, dtype) in TRACK_FIELDS.items():
                _resizable(g, name, trailing, dtype, _ROWS_CHUNK, None)
            _resizable(g, ROW_CRC, (), np.uint32, _ROWS_CHUNK, None)
            self._h = None
        return self._columns("track")

    def set_track_attrs(self, **attrs):
        """Set attributes of ``/track``: radius (m), angle_deg, speed (m/s), aim_x (m), surface_y (m), touch_y (m,
        disk centre height at the touch above aim_x), launch, launch_at."""
        room = sum(_room((trailing, dtype, _ROWS_CHUNK), 0) for trailing, dtype in TRACK_FIELDS.values())
        with self._writing("the track attributes", room) as f:
            self._track_table()
            g = f["track"]
            for key, value in attrs.items():
                g.attrs[key] = value
            g.attrs[ATTRS_CRC] = np.uint32(_attrs_crc(g.attrs))
            f.flush()

    def write_checkpoint(self, state: bytes, time, step, frame, **extra):
        """Replace ``/checkpoint``: the engine state (``Simulation.save_state()``) at ``frame``.

        time : s. step : step number. frame : index of the frame the state belongs to.
        extra : numbers or strings the run driver needs to resume (its own clocks), stored
        as attributes. While the state is being rewritten step = frame = -1 (not valid);
        the attribute ``crc32`` is the CRC-32 of the state bytes, ``attrs_crc32`` that of
        the other attributes (time, step, frame and the driver's clocks).
        """
        data = np.frombuffer(bytes(state), dtype=np.uint8)
        with self._writing("the checkpoint", len(data) + _STATE_CHUNK) as f:
            g = f.require_group("checkpoint")
            if "state" not in g:
                g.create_dataset("state", shape=(0,), maxshape=(None,), dtype=np.uint8,
                                 chunks=(_STATE_CHUNK,))
            g.attrs["time"] = float("nan")
            g.attrs["step"] = -1
            g.attrs["frame"] = -1
            f.flush()
            ds = g["state"]
            ds.resize(len(data), axis=0)  # overwrite in place: the file does not grow per checkpoint
            if len(data):
                ds[:] = data
            for k, v in extra.items():
                g.attrs[k] = v
            g.attrs["crc32"] = np.uint32(_crc(data))
            g.attrs["time"] = float(time)
            g.attrs["step"] = int(step)
            g.attrs["frame"] = int(frame)
            g.attrs[ATTRS_CRC] = np.uint32(_attrs_crc(g.attrs))  # of the values as stored
            f.flush()

    def write_summary(self, summary: dict):
        """Replace ``/summary`` with ``summary`` as JSON (numpy scalars and arrays converted)."""
        text = json.dumps(summary, default=_json_default, indent=1)
        with self._writing("the summary", len(text)) as f:
            if "summary" in f:
                del f["summary"]
            ds = f.create_dataset("summary", data=text, dtype=h5py.string_dtype())
            ds.attrs["crc32"] = np.uint32(_crc(text.encode()))
            f.flush()

    def set_status(self, status, stop_reason=None):
        """Set the root ``status`` ("running", "complete" or "failed: <message>") and optionally ``stop_reason``."""
        status = str(status)
        if status not in ("running", "complete") and not status.startswith("failed"):
            raise ValueError(f"status = {status!r}: must be 'running', 'complete' or 'failed: <message>'")
        with self._writing("the status", len(status)) as f:
            f.attrs["status"] = status
            if stop_reason is not None:
                f.attrs["stop_reason"] = str(stop_reason)
            f.flush()

    def truncate_after_step(self, step, time=None):
        """Drop everything recorded after ``step``, to resume from a checkpoint taken at ``step``.

        Kept: frames (and their contact rows) with step <= ``step``; track samples with
        time <= ``time``; energy records with step < ``step``, because the engine writes
        the record of state k during the step k -> k+1, so a simulation restored at
        ``step`` emits that record again. Track samples have no step column: they are cut
        at ``time`` (s), by default the time of the frame (or energy record, or
        checkpoint) at ``step``. A checkpoint later than ``step`` is removed.
        """
        f = self.file
        step = int(step)
        fr = f["frames"]
        k_all = _n_frames(fr)
        steps = fr["step"][:k_all]
        k = _first_after(steps, step)
        if time is None:
            time = self._time_of_step(step)
        if time is None and "track" in f and f["track/time"].shape[0]:
            raise ValueError(f"truncate_after_step({step}): no frame, energy record or checkpoint at this "
                             "step gives the time to cut /track at; pass time=")
        with self._writing("the truncation", 0):
            self._truncate(f, fr, k, step, time)

    def _truncate(self, f, fr, k, step, time):
        fr.attrs["n_frames"] = np.int64(k)  # uncommit first: a reader never sees a frame being dropped
        f.flush()
        for name in ("time", "step", "positions", "velocities", "stress", "strain", "checksum"):
            if name in fr:
                fr[name].resize(k, axis=0)
        if "contacts" in fr:
            c = fr["contacts"]
            c["offsets"].resize(k + 1, axis=0)
            rows = int(c["offsets"][k])
            for name in CONTACT_FIELDS:
                c[name].resize(rows, axis=0)
        if "energies" in f:
            g = f["energies"]
            n = min(g[name].shape[0] for name in g)
            keep = _first_after(g["step"][:n], step - 1)  # the restored engine re-emits record `step`
            for name in g:
                g[name].resize(keep, axis=0)
        if "track" in f and f["track/time"].shape[0]:
            g = f["track"]
            names = [name for name in (*TRACK_FIELDS, ROW_CRC) if name in g]
            n = min(g[name].shape[0] for name in names)
            keep = _first_after(g["time"][:n], float(time))
            for name in names:
                g[name].resize(keep, axis=0)
        if "checkpoint" in f and int(f["checkpoint"].attrs.get("step", -1)) > step:
            del f["checkpoint"]
        f.flush()

    def _time_of_step(self, step):
        """Time (s) recorded at ``step`` by a frame, an energy record or the checkpoint; None if unknown."""
        f = self.file
        fr = f["frames"]
        k = _n_frames(fr)
        hit = np.flatnonzero(fr["step"][:k] == step)
        if len(hit):
            return float(fr["time"][hit[0]])
        if "energies" in f:
            g = f["energies"]
            n = min(g["step"].shape[0], g["time"].shape[0])
            hit = np.flatnonzero(g["step"][:n] == step)
            if len(hit):
                return float(g["time"][hit[0]])
        if "checkpoint" in f and int(f["checkpoint"].attrs.get("step", -1)) == step:
            return float(f["checkpoint"].attrs["time"])
        return None


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"summary: {type(value).__name__} is not JSON serialisable")
