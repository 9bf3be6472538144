"""HDF5 run files: the writer a simulation appends to and the reader analysis opens.

The layout is the contract in ``docs/file-format.md``; this module is its only
implementation. SI units throughout, y up. Element ids are triangles first,
then quads (element ``t + k`` is quad ``k``).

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

Every frame's arrays, the checkpoint state, the model, the scene and the
summary carry a CRC-32; readers verify them and refuse a damaged part with
:class:`DamagedFileError`.

Writers hold an exclusive ``flock`` on the file (a second writer is refused with
:class:`FileInUseError`) and open it without HDF5 file locking, so that
``dfem info`` or an analysis can read a file while a run is still writing it.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import zlib
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from . import __version__

log = logging.getLogger(__name__)

FORMAT = "dfem-run"
FORMAT_VERSION = 1
KINDS = ("bed", "impact")
ROLE_GRAIN = 0
ROLE_PROJECTILE = 1

CONTACT_FIELDS = {  # name: (trailing shape, dtype); what /frames/contacts stores per row
    "element_a": ((), np.int64),
    "element_b": ((), np.int64),
    "point": ((2,), np.float64),
    "normal": ((2,), np.float64),
    "normal_force": ((), np.float64),
    "tangential_force": ((), np.float64),
}
TRACK_FIELDS = {  # name: (trailing shape, dtype); the columns of /track
    "time": ((), np.float64),
    "position": ((2,), np.float64),
    "velocity": ((2,), np.float64),
    "spin": ((), np.float64),
    "in_contact": ((), np.bool_),
    "contact_force": ((2,), np.float64),
}
_ROOT_ATTRS = ("format", "format_version", "kind", "dfem_version", "created", "seed", "status", "stop_reason")
_FRAME_DATASETS = ("positions", "velocities", "stress", "strain", "step", "time")  # the order frames are written
_ROWS_CHUNK = 4096  # rows per chunk of the 1D-appended datasets (contacts, energies, track)
_STATE_CHUNK = 1 << 16  # bytes per chunk of /checkpoint/state
#: per-frame checksum columns of /frames/checksum ("clock" covers step and time)
CHECKSUM_COLUMNS = ("positions", "velocities", "stress", "strain", "contacts", "clock")
_RESERVE_SLACK = 1 << 16  # bytes reserved beyond 1.25 times a write's payload (HDF5 metadata, status)
_BROKEN: list[Path] = []  # files whose HDF5 write failed mid-way: the process must not close them


# --------------------------------------------------------------------------- errors


class RunFileError(ValueError):
    """A run file that cannot be used as asked (not a run file, wrong kind, complete, …)."""


class DamagedFileError(RunFileError):
    """A part of a run file fails its checksum or its own consistency checks."""


class FileInUseError(RunFileError):
    """Another process holds the file (writing it, or reading it with HDF5 locking)."""


class RunWriteError(RuntimeError):
    """Writing a run file failed (disk full, file-size limit, I/O error).

    path : the file. reason : the OS's words. clean : True when the failure came
    before HDF5 wrote anything (the file is marked failed and closed, every
    complete frame intact); False when HDF5 itself failed mid-write (the
    process should exit without closing the file: see :func:`broken_files`).
    """

    def __init__(self, path, what, reason, clean, n_frames):
        self.path, self.reason, self.clean, self.n_frames = Path(path), reason, clean, n_frames
        kept = (f"it keeps its {n_frames} complete frames; free space and resume with --resume" if clean
                else "HDF5 failed mid-write; the frames committed before it are kept")
        super().__init__(f"{path}: writing {what} failed: {reason}; {kept}")


def broken_files() -> list[Path]:
    """Run files whose HDF5 write failed mid-way in this process. Closing them (or
    letting the interpreter close them at exit) makes HDF5 write a damaged cache
    and can crash it: a process with any should end with ``os._exit``."""
    return list(_BROKEN)


def _os_reason(e: BaseException) -> str:
    """A short, named description of an OS-level write failure."""
    n = getattr(e, "errno", None)
    if n is None:  # h5py folds errno into its message
        text = str(e)
        for code in (errno.EFBIG, errno.ENOSPC, errno.EDQUOT, errno.EIO):
            if f"errno = {code}," in text or f"[Errno {code}]" in text:
                n = code
                break
    if n == errno.EFBIG:
        return f"file size limit reached (errno {n}, EFBIG)"
    if n in (errno.ENOSPC, errno.EDQUOT):
        return f"no space left on the device (errno {n}, {errno.errorcode[n]})"
    if n is not None:
        return f"{os.strerror(n)} (errno {n}, {errno.errorcode.get(n, '?')})"
    return f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"


def _crc(*arrays) -> int:
    """CRC-32 of the bytes of ``arrays`` (C order, in the order given)."""
    c = 0
    for a in arrays:
        c = zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1), c) if not isinstance(a, bytes) \
            else zlib.crc32(a, c)
    return c & 0xFFFFFFFF


def _clock_crc(step, time) -> int:
    return _crc(np.array([int(step)], dtype=np.int64), np.array([float(time)], dtype=np.float64))


# --------------------------------------------------------------------------- model


def _array(value, dtype, shape, name):
    """``value`` as a C-contiguous array of ``dtype``, checked against ``shape`` (None = any)."""
    a = np.ascontiguousarray(value, dtype=dtype)
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class ModelInfo:
    """Topology and reference configuration of a run (``/model``), SI units.

    nodes0 : (n, 2) float64, m, reference node coordinates.
    triangles : (t, 3) int64, node indices (counter-clockwise); element ids 0..t.
    quads : (q, 4) int64, node indices; element ids t..t+q.
    triangle_body : (t,) int64, quad_body : (q,) int64, body of each element.
    body_material : (b,) int64, material of each body.
    body_role : (b,) int8, 0 grain, 1 projectile.
    materials : (m, 3) float64, rows (density kg/m^3, Young's modulus Pa, Poisson's ratio).
    obstacle_names : list of str, (o,).
    obstacle_vertices : (o, 4, 2) float64, m, polygon obstacles at t = 0 (NaN-padded; all NaN for half-planes).
    obstacle_normal : (o, 2) float64, half-plane normal, towards the free side (NaN for polygons).
    obstacle_point : (o, 2) float64, m, half-plane point / polygon position at t = 0.
    thickness : m. bin_width, bin_depth : m (bin x in [0, bin_width], floor at y = 0).
    projectile_body : int, the projectile's body (-1: none). projectile_radius : m (NaN: none).
    """

    nodes0: np.ndarray
    triangles: np.ndarray
    quads: np.ndarray
    triangle_body: np.ndarray
    quad_body: np.ndarray
    body_material: np.ndarray
    body_role: np.ndarray
    materials: np.ndarray
    obstacle_names: list
    obstacle_vertices: np.ndarray
    obstacle_normal: np.ndarray
    obstacle_point: np.ndarray
    thickness: float
    bin_width: float
    bin_depth: float
    projectile_body: int = -1
    projectile_radius: float = float("nan")

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        put("nodes0", _array(self.nodes0, np.float64, (None, 2), "nodes0"))
        put("triangles", _array(np.reshape(self.triangles, (-1, 3)), np.int64, (None, 3), "triangles"))
        put("quads", _array(np.reshape(self.quads, (-1, 4)), np.int64, (None, 4), "quads"))
        t, q = len(self.triangles), len(self.quads)
        put("triangle_body", _array(np.reshape(self.triangle_body, (-1,)), np.int64, (t,), "triangle_body"))
        put("quad_body", _array(np.reshape(self.quad_body, (-1,)), np.int64, (q,), "quad_body"))
        put("body_material", _array(self.body_material, np.int64, (None,), "body_material"))
        b = len(self.body_material)
        put("body_role", _array(self.body_role, np.int8, (b,), "body_role"))
        put("materials", _array(np.reshape(self.materials, (-1, 3)), np.float64, (None, 3), "materials"))
        names = [str(s) for s in self.obstacle_names]
        put("obstacle_names", names)
        o = len(names)
        put("obstacle_vertices", _array(np.reshape(self.obstacle_vertices, (-1, 4, 2)), np.float64, (o, 4, 2),
                                        "obstacle_vertices"))
        put("obstacle_normal", _array(np.reshape(self.obstacle_normal, (-1, 2)), np.float64, (o, 2), "obstacle_normal"))
        put("obstacle_point", _array(np.reshape(self.obstacle_point, (-1, 2)), np.float64, (o, 2), "obstacle_point"))
        for name in ("thickness", "bin_width", "bin_depth", "projectile_radius"):
            put(name, float(getattr(self, name)))
        put("projectile_body", int(self.projectile_body))
        n = len(self.nodes0)
        for name in ("triangles", "quads"):
            a = getattr(self, name)
            if a.size and (a.min() < 0 or a.max() >= n):
                raise ValueError(f"{name}: node indices must be in [0, {n}), got [{a.min()}, {a.max()}]")
        for name in ("triangle_body", "quad_body"):
            a = getattr(self, name)
            if a.size and (a.min() < 0 or a.max() >= b):
                raise ValueError(f"{name}: body indices must be in [0, {b}), got [{a.min()}, {a.max()}]")
        m = len(self.materials)
        if b and (self.body_material.min() < 0 or self.body_material.max() >= m):
            raise ValueError(f"body_material: material indices must be in [0, {m})")
        if not np.isin(self.body_role, (ROLE_GRAIN, ROLE_PROJECTILE)).all():
            raise ValueError("body_role: every role must be 0 (grain) or 1 (projectile)")
        if not -1 <= self.projectile_body < b:
            raise ValueError(f"projectile_body = {self.projectile_body}: must be -1 (none) or a body in [0, {b})")

    def __repr__(self):
        return (f"ModelInfo({self.n_nodes} nodes, {len(self.triangles)} triangles, {len(self.quads)} quads, "
                f"{self.n_bodies} bodies, {self.n_grains} grains, projectile_body={self.projectile_body}, "
                f"obstacles={self.obstacle_names})")

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.nodes0)

    @property
    def n_elements(self) -> int:
        """Number of elements, triangles plus quads."""
        return len(self.triangles) + len(self.quads)

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return len(self.body_material)

    @property
    def element_body(self) -> np.ndarray:
        """Body of every element, (e,) int64, triangles then quads."""
        return np.concatenate([self.triangle_body, self.quad_body])

    @property
    def element_material(self) -> np.ndarray:
        """Material of every element, (e,) int64."""
        return self.body_material[self.element_body]

    @property
    def element_role(self) -> np.ndarray:
        """Role of every element's body, (e,) int8: 0 grain, 1 projectile."""
        return self.body_role[self.element_body]

    @property
    def grain_elements(self) -> np.ndarray:
        """Indices of the triangles whose body is a grain, (n_grains,) int64 (grain i is row i of the analysis)."""
        return np.flatnonzero(self.body_role[self.triangle_body] == ROLE_GRAIN)

    @property
    def n_grains(self) -> int:
        """Number of grain triangles."""
        return len(self.grain_elements)

    @property
    def projectile_elements(self) -> np.ndarray:
        """Element ids (triangles then quads) of the projectile body, (k,) int64; empty if none."""
        if self.projectile_body < 0:
            return np.zeros(0, dtype=np.int64)
        return np.flatnonzero(self.element_body == self.projectile_body)

    @property
    def projectile_nodes(self) -> np.ndarray:
        """Node indices of the projectile, ascending, (k,) int64; empty if none."""
        e = self.projectile_elements
        t = len(self.triangles)
        nodes = [self.triangles[e[e < t]].ravel(), self.quads[e[e >= t] - t].ravel()]
        return np.unique(np.concatenate(nodes)).astype(np.int64)


_MODEL_ARRAYS = ("nodes0", "triangles", "quads", "triangle_body", "quad_body", "body_material", "body_role",
                 "materials", "obstacle_vertices", "obstacle_normal", "obstacle_point")


def _model_crc(model: ModelInfo) -> int:
    """CRC-32 over every array, the obstacle names and the scalars of ``model``."""
    scalars = np.array([model.thickness, model.bin_width, model.bin_depth, model.projectile_body,
                        model.projectile_radius], dtype=np.float64)
    names = "\0".join(model.obstacle_names).encode()
    return _crc(*(getattr(model, name) for name in _MODEL_ARRAYS), scalars, names)


def _write_model(group, model: ModelInfo):
    str_dt = h5py.string_dtype()
    for name in _MODEL_ARRAYS:
        group.create_dataset(name, data=getattr(model, name))
    group.attrs["crc32"] = np.uint32(_model_crc(model))
    group.create_dataset("obstacle_names", data=np.array(model.obstacle_names, dtype=object).reshape(-1),
                         dtype=str_dt)
    group.attrs["thickness"] = model.thickness
    group.attrs["bin_width"] = model.bin_width
    group.attrs["bin_depth"] = model.bin_depth
    group.attrs["n_grains"] = model.n_grains
    group.attrs["projectile_body"] = model.projectile_body
    group.attrs["projectile_radius"] = model.projectile_radius


def _read_model(group, path="") -> ModelInfo:
    """The ``/model`` group as a ModelInfo; DamagedFileError if a part is missing, invalid or
    fails the group's checksum."""
    a = group.attrs
    missing = [name for name in _MODEL_ARRAYS + ("obstacle_names",) if name not in group]
    missing += [name for name in ("thickness", "bin_width", "bin_depth", "projectile_body", "projectile_radius")
                if name not in a]
    if missing:
        raise DamagedFileError(f"{path}: /model is missing {', '.join(missing)}")
    try:
        model = ModelInfo(
            **{name: group[name][()] for name in _MODEL_ARRAYS},
            obstacle_names=list(group["obstacle_names"].asstr()[()]),
            thickness=a["thickness"], bin_width=a["bin_width"], bin_depth=a["bin_depth"],
            projectile_body=a["projectile_body"], projectile_radius=a["projectile_radius"],
        )
    except (ValueError, TypeError, UnicodeDecodeError) as e:
        raise DamagedFileError(f"{path}: /model is invalid: {e}") from None
    if "crc32" in a and int(a["crc32"]) != _model_crc(model):
        raise DamagedFileError(f"{path}: /model does not match its checksum (stored {int(a['crc32']):08x}, "
                               f"computed {_model_crc(model):08x}): the file is damaged")
    return model


# --------------------------------------------------------------------------- helpers


def _plain(value):
    """An HDF5 attribute value as a plain Python value."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _open_h5(path, mode):
    """Open ``path`` with h5py. Writers ("w", "a") never lock the file, so that readers elsewhere
    are not blocked; readers lock (shared) when they can, and read unlocked when a writer holds
    the file (HDF5 refuses mixed locking flags within one process)."""
    path = Path(path)
    if mode == "w":
        return h5py.File(path, mode, locking=False)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if not h5py.is_hdf5(path):
        raise RunFileError(f"{path}: not a dfem run file (not an HDF5 file)")
    if mode != "r":
        return h5py.File(path, mode, locking=False)
    try:
        return h5py.File(path, "r")
    except OSError:
        return h5py.File(path, "r", locking=False)


def _check_format(f, path):
    """Raise ValueError unless ``f`` is a dfem run file this version can read."""
    fmt = _plain(f.attrs.get("format"))
    if fmt != FORMAT:
        what = "no 'format' attribute" if fmt is None else f"format = {fmt!r}"
        raise RunFileError(f"{path}: not a dfem run file ({what}; expected format = {FORMAT!r})")
    version = _plain(f.attrs.get("format_version"))
    if version is None:
        raise RunFileError(f"{path}: dfem run file without a 'format_version' attribute")
    if int(version) > FORMAT_VERSION:
        raise RunFileError(f"{path}: format_version {version} is newer than this dfem reads ({FORMAT_VERSION}); "
                         "upgrade dfem")
    missing = [name for name in ("kind", "status") if name not in f.attrs]
    missing += [name for name in ("scene", "model", "frames") if name not in f]
    if "frames" in f:
        missing += [f"frames/{name}" for name in ("time", "step", "positions", "velocities") if name not in f["frames"]]
    if missing:
        raise DamagedFileError(f"{path}: dfem run file is missing {', '.join(missing)}")
    kind = _plain(f.attrs["kind"])
    if kind not in KINDS:
        raise DamagedFileError(f"{path}: kind = {kind!r}: must be one of {', '.join(KINDS)}")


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


def _n_frames(frames) -> int:
    """Number of complete frames: the committed count (attribute ``n_frames``; files
    without it: the shortest of the per-frame datasets), never more than any dataset holds."""
    lengths = [frames[name].shape[0] for name in ("time", "step", "positions", "velocities", "stress", "strain",
                                                  "checksum") if name in frames]
    if "contacts" in frames:
        lengths.append(frames["contacts/offsets"].shape[0] - 1)
    if "n_frames" in frames.attrs:
        lengths.append(int(frames.attrs["n_frames"]))
    return max(0, int(min(lengths, default=0)))


def _write_at(ds, n, rows):
    """Set the length of ``ds`` to ``n + len(rows)`` and write ``rows`` at ``n`` (h5py low-level
    calls: about 3x faster than slicing for the small appends of a running simulation)."""
    rows = np.ascontiguousarray(rows, dtype=ds.dtype)
    trailing = ds.shape[1:]
    ds.id.set_extent((n + len(rows),) + trailing)
    if rows.size:
        space = ds.id.get_space()
        space.select_hyperslab((n,) + (0,) * len(trailing), rows.shape)
        ds.id.write(h5py.h5s.create_simple(rows.shape), space, rows)


def _append_rows(ds, rows):
    """Extend ``ds`` along axis 0 by ``rows``."""
    _write_at(ds, ds.shape[0], rows)


def _set_length(ds, n):
    ds.id.set_extent((int(n),) + ds.shape[1:])


def _resizable(group, name, trailing, dtype, chunk_rows, compression):
    """An empty dataset (0, *trailing) extensible along axis 0."""
    chunk = (max(1, chunk_rows),) + tuple(max(1, d) for d in trailing)
    return group.create_dataset(name, shape=(0,) + tuple(trailing), maxshape=(None,) + tuple(trailing),
                                dtype=dtype, chunks=chunk, compression=compression,
                                shuffle=compression is not None)


def _room(ds, rows) -> int:
    """Bytes HDF5 may allocate to append ``rows`` rows to ``ds``: the rows plus one whole new
    chunk (chunks are allocated whole). ``ds`` may be a (trailing shape, dtype, chunk rows) triple
    for a dataset not yet created."""
    if isinstance(ds, tuple):
        trailing, dtype, chunk_rows = ds
    else:
        trailing, dtype, chunk_rows = ds.shape[1:], ds.dtype, (ds.chunks or (1,))[0]
    row = int(np.prod(trailing, dtype=np.int64)) * np.dtype(dtype).itemsize
    return (int(rows) + int(chunk_rows)) * row


def _first_after(values, limit) -> int:
    """Number of leading entries of the (non-decreasing) ``values`` that are <= ``limit``."""
    above = np.flatnonzero(np.asarray(values) > limit)
    return int(above[0]) if len(above) else len(values)


# --------------------------------------------------------------------------- writer


class _RunFile:
    """The open h5py file of a run (``self._f``, at ``self.path``) and which optional
    fields its frames carry."""

    @property
    def file(self) -> h5py.File:
        """The open h5py file (raises if closed)."""
        if not self._f:
            raise ValueError(f"{self.path}: the run file is closed")
        return self._f

    @property
    def has_stress(self) -> bool:
        """Frames carry element stress."""
        return "stress" in self.file["frames"]

    @property
    def has_strain(self) -> bool:
        """Frames carry element strain."""
        return "strain" in self.file["frames"]

    @property
    def has_contacts(self) -> bool:
        """Frames carry contacts."""
        return "contacts" in self.file["frames"]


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
    gzip : compress the frame datasets (smaller, slower; off by default).

    The file is locked against a second writer (:class:`FileInUseError`). A write
    that fails for lack of room (or any OS error) raises :class:`RunWriteError`
    after marking the file ``"failed: write: <reason>"``; the writer is then closed.
    On an exception inside ``with``, the status becomes ``"failed: <message>"``;
    after KeyboardInterrupt it stays ``"running"`` (resumable) with stop_reason
    ``"interrupted"``. Leaving ``with`` normally does not mark the run complete:
    call ``set_status("complete", reason)``.
    """

    def __init__(self, path, kind, scene_text, model: ModelInfo, seed, attrs=None, *, stress=False,
                 strain=False, contacts=False, gzip=False):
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
        compression = "gzip" if gzip else None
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
        if self._fd is None or not self._fallocate:
            return
        need = self._f.id.get_filesize() + int(1.25 * nbytes) + _RESERVE_SLACK
        size = os.fstat(self._fd).st_size
        if size >= need:
            return
        try:
            os.posix_fallocate(self._fd, size, need - size)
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
        n = int(self._f["frames"].attrs.get("n_frames", 0)) if clean else -1
        if clean:
            try:
                self._reserve(0)
            except OSError:
                try:  # a status is a few hundred bytes of HDF5 heap: try with less slack
                    need = self._f.id.get_filesize() + (64 << 10)
                    size = os.fstat(self._fd).st_size
                    if size < need:
                        os.posix_fallocate(self._fd, size, need - size)
                except OSError:
                    log.error("%s: no room left to mark the file failed; its status stays %r", self.path,
                              _plain(self._f.attrs.get("status")))
                    self.close()
                    raise RunWriteError(self.path, what, reason, clean, n) from None
            try:
                self._f.attrs["status"] = f"failed: write: {reason} (writing {what})"
                self._f.attrs["stop_reason"] = f"write failed after {n} complete frames: {reason}"
                self._f.flush()
            except (OSError, RuntimeError):
                clean = False
        if not clean:
            _BROKEN.append(self.path)
            self._f = None
            self._release()
            raise RunWriteError(self.path, what, reason, False, n) from None
        self.close()
        raise RunWriteError(self.path, what, reason, True, n) from None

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
        if "energies" in f:
            table = self._columns("energies")
            if set(cols) != set(table):
                raise ValueError(f"energies: keys {sorted(cols)} differ from the file's {sorted(table)}")
        room = sum(_room(((), np.float64, _ROWS_CHUNK), k) for _ in cols)
        with self._writing("the energy records", room):
            if "energies" not in f:
                g = f.create_group("energies", track_order=True)
                for name, v in cols.items():
                    _resizable(g, name, (), v.dtype, _ROWS_CHUNK, None)
                self._h = None
            table = self._columns("energies")
            n = min(ds.shape[0] for ds in table.values())
            for name, v in cols.items():
                _write_at(table[name], n, v)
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
        room = sum(_room((trailing, dtype, _ROWS_CHUNK), k) for trailing, dtype in TRACK_FIELDS.values())
        with self._writing("the track", room):
            table = self._track_table()
            n = min(ds.shape[0] for ds in table.values())
            for name, v in cols.items():
                _write_at(table[name], n, v)
            f.flush()

    def _track_table(self) -> dict:
        """The /track column datasets, created on first use."""
        f = self.file
        if "track" not in f:
            g = f.create_group("track", track_order=True)
            for name, (trailing, dtype) in TRACK_FIELDS.items():
                _resizable(g, name, trailing, dtype, _ROWS_CHUNK, None)
            self._h = None
        return self._columns("track")

    def set_track_attrs(self, **attrs):
        """Set attributes of ``/track``: radius (m), angle_deg, speed (m/s), aim_x (m), surface_y (m), launch."""
        room = sum(_room((trailing, dtype, _ROWS_CHUNK), 0) for trailing, dtype in TRACK_FIELDS.values())
        with self._writing("the track attributes", room) as f:
            self._track_table()
            g = f["track"]
            for key, value in attrs.items():
                g.attrs[key] = value
            f.flush()

    def write_checkpoint(self, state: bytes, time, step, frame, **extra):
        """Replace ``/checkpoint``: the engine state (``Simulation.save_state()``) at ``frame``.

        time : s. step : step number. frame : index of the frame the state belongs to.
        extra : numbers or strings the run driver needs to resume (its own clocks), stored
        as attributes. While the state is being rewritten step = frame = -1 (not valid);
        the attribute ``crc32`` is the CRC-32 of the state bytes.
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
            n = min(g[name].shape[0] for name in TRACK_FIELDS)
            keep = _first_after(g["time"][:n], float(time))
            for name in TRACK_FIELDS:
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


# --------------------------------------------------------------------------- reader


@dataclass(frozen=True, eq=False)
class Frame:
    """One output frame of a run, SI units.

    index : frame number. time : s. step : step number.
    positions : (n_nodes, 2) float64, m. velocities : (n_nodes, 2) float64, m/s.
    stress : (n_elements, 4) float64, Pa, Cauchy xx, yy, xy, zz, or None.
    strain : (n_elements, 4) float64, Almansi xx, yy, xy, zz, or None.
    contacts : dict of (c,)/(c, 2) arrays (element_a, element_b, point m, normal,
        normal_force N, tangential_force N), or None.
    """

    index: int
    time: float
    step: int
    positions: np.ndarray
    velocities: np.ndarray
    stress: np.ndarray | None = None
    strain: np.ndarray | None = None
    contacts: dict | None = None


class TrackData(dict):
    """The projectile track: a dict of arrays (``/track`` columns) with its attributes in ``.attrs``."""

    def __init__(self, columns, attrs):
        super().__init__(columns)
        self.attrs = dict(attrs)


class Run(_RunFile):
    """A run file opened for reading (see ``open_run``); a context manager.

    The file stays open until ``close()``; frames are read on demand.
    """

    def __init__(self, path):
        self.path = Path(path)
        self._f = _open_h5(self.path, "r")
        try:
            _check_format(self._f, self.path)
            self.model = _read_model(self._f["model"], self.path)
            self._n = _n_frames(self._f["frames"])
            fr = self._f["frames"]
            self._sums = fr["checksum"][: self._n] if "checksum" in fr else None
        except BaseException:
            self._f.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        """Close the file (idempotent)."""
        if self._f:
            self._f.close()
            self._f = None

    @property
    def kind(self) -> str:
        """"bed" or "impact"."""
        return _plain(self.file.attrs["kind"])

    @property
    def attrs(self) -> dict:
        """Root attributes (format, kind, seed, status, stop_reason, …) as plain Python values."""
        return {k: _plain(v) for k, v in self.file.attrs.items()}

    @property
    def status(self) -> str:
        """"running", "complete" or "failed: <message>"."""
        return _plain(self.file.attrs["status"])

    @property
    def scene_text(self) -> str:
        """The scene, TOML (checked against its CRC-32)."""
        ds = self.file["scene"]
        try:
            text = ds.asstr()[()]
        except UnicodeDecodeError as e:
            raise DamagedFileError(f"{self.path}: /scene is not valid UTF-8 ({e.reason} at byte {e.start})") from None
        _verify(self.path, "/scene", ds.attrs.get("crc32"), _crc(text.encode()))
        return text

    @property
    def n_frames(self) -> int:
        """Number of complete frames (when the file was opened)."""
        return self._n

    def __len__(self):
        return self._n

    @property
    def times(self) -> np.ndarray:
        """Frame times, (n_frames,) float64, s."""
        return self.file["frames/time"][: self._n]

    @property
    def steps(self) -> np.ndarray:
        """Frame step numbers, (n_frames,) int64."""
        return self.file["frames/step"][: self._n]

    def _index(self, i) -> int:
        i = int(i)
        j = i + self._n if i < 0 else i
        if not 0 <= j < self._n:
            raise IndexError(f"frame {i} out of range: {self.path} has {self._n} frames")
        return j

    def _check(self, j, column, computed):
        """DamagedFileError unless ``computed`` matches the stored CRC-32 of ``column`` of frame ``j``."""
        if self._sums is not None:
            _verify(self.path, f"frame {j}: /frames/{column}", self._sums[j, CHECKSUM_COLUMNS.index(column)], computed)

    def positions(self, i) -> np.ndarray:
        """Node positions of frame ``i``, (n_nodes, 2) float64, m (negative indices allowed)."""
        j = self._index(i)
        p = self.file["frames/positions"][j]
        self._check(j, "positions", _crc(p))
        return p

    def frame(self, i) -> Frame:
        """Frame ``i`` (negative indices count from the end)."""
        j = self._index(i)
        fr = self.file["frames"]
        contacts = None
        if "contacts" in fr:
            c = fr["contacts"]
            a, b = (int(x) for x in c["offsets"][j: j + 2])
            if not 0 <= a <= b <= c["element_a"].shape[0]:
                raise DamagedFileError(f"{self.path}: frame {j}: /frames/contacts/offsets [{a}, {b}) is outside "
                                       f"the {c['element_a'].shape[0]} contact rows")
            contacts = {name: c[name][a:b] for name in CONTACT_FIELDS}
            self._check(j, "contacts", _crc(*contacts.values()))
        frame = Frame(
            index=j, time=float(fr["time"][j]), step=int(fr["step"][j]),
            positions=fr["positions"][j], velocities=fr["velocities"][j],
            stress=fr["stress"][j] if "stress" in fr else None,
            strain=fr["strain"][j] if "strain" in fr else None,
            contacts=contacts,
        )
        self._check(j, "clock", _clock_crc(frame.step, frame.time))
        for name in ("positions", "velocities", "stress", "strain"):
            value = getattr(frame, name)
            if value is not None:
                self._check(j, name, _crc(value))
        return frame

    def verify(self):
        """Read and check every frame, the checkpoint, the scene and the summary (their
        CRC-32s and consistency); DamagedFileError naming the first damaged part."""
        for i in range(self._n):
            self.frame(i)
        self.checkpoint
        self.scene_text
        self.summary
        steps = self.steps
        if len(steps) and np.any(np.diff(steps) < 0):
            raise DamagedFileError(f"{self.path}: /frames/step is not non-decreasing")

    def __iter__(self):
        for i in range(self._n):
            yield self.frame(i)

    def grain_vertices(self, i) -> np.ndarray:
        """Vertices of every grain at frame ``i``, (n_grains, 3, 2) float64, m.

        Grain order is ``model.grain_elements``; negative ``i`` counts from the end.
        """
        return self.positions(i)[self.model.triangles[self.model.grain_elements]]

    @property
    def energies(self) -> dict:
        """Energy ledger records: step (k,) int64, time (k,) s and each term (k,) J; {} if none."""
        if "energies" not in self.file:
            return {}
        g = self.file["energies"]
        n = min((g[name].shape[0] for name in g), default=0)
        return {name: g[name][:n] for name in g}

    @property
    def track(self) -> TrackData | None:
        """Projectile track (``/track`` columns as arrays, attributes in ``.attrs``), or None."""
        if "track" not in self.file:
            return None
        g = self.file["track"]
        names = [name for name in g if isinstance(g[name], h5py.Dataset)]
        n = min((g[name].shape[0] for name in names), default=0)
        return TrackData({name: g[name][:n] for name in names}, {k: _plain(v) for k, v in g.attrs.items()})

    @property
    def checkpoint(self):
        """(state bytes, {"time": s, "step": int, "frame": int}) of the last checkpoint, or None."""
        if "checkpoint" not in self.file:
            return None
        g = self.file["checkpoint"]
        meta = {k: _plain(v) for k, v in g.attrs.items()}
        if "state" not in g or meta.get("step", -1) < 0:
            return None
        state = g["state"][()].tobytes()
        _verify(self.path, "/checkpoint/state", meta.pop("crc32", None), _crc(state))
        return state, meta

    @property
    def summary(self) -> dict | None:
        """The JSON summary as a dict, or None."""
        if "summary" not in self.file:
            return None
        ds = self.file["summary"]
        try:
            text = ds.asstr()[()]
            _verify(self.path, "/summary", ds.attrs.get("crc32"), _crc(text.encode()))
            return json.loads(text)
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise DamagedFileError(f"{self.path}: /summary is not valid JSON text ({e})") from None

    def __repr__(self):
        state = "closed" if not self._f else f"{self.kind}, {self._n} frames, status {self.status!r}"
        return f"<dfem Run {self.path} ({state})>"


def check_resumable(run: Run, kind: str):
    """RunFileError unless ``run`` can be resumed as a ``kind`` run: the right kind, not
    complete, with a valid checkpoint (checked against its CRC-32). Returns the checkpoint."""
    _check_resumable(run.file, run.path, kind)
    ck = run.checkpoint
    if ck is None:
        raise RunFileError(f"{run.path}: has no valid checkpoint to resume from (status {run.status!r})")
    return ck


def open_run(path) -> Run:
    """Open a run file for reading; raises RunFileError (a ValueError) if it is not a dfem
    run file, DamagedFileError if its model fails its checks."""
    return Run(path)


def _verify(path, what, stored, computed):
    """DamagedFileError if a stored CRC-32 (None: none stored, an older file) differs from ``computed``."""
    if stored is not None and int(stored) != int(computed):
        raise DamagedFileError(f"{path}: {what} does not match its checksum (stored {int(stored):08x}, "
                               f"computed {int(computed):08x}): the file is damaged")


# --------------------------------------------------------------------------- describe


def _size(nbytes) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if nbytes < 1000 or unit == "GB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.1f} {unit}"
        nbytes /= 1000.0


def describe(path) -> str:
    """A human-readable summary of a run file (what ``dfem info FILE`` prints).

    Kind, status and stop reason, model counts, frames and their time span, every
    dataset with its shape, energies, track, checkpoint, summary keys, size on disk.
    Works on files still being written or left by an interrupted run.
    """
    path = Path(path)
    with Run(path) as run:
        f = run.file
        a = run.attrs
        m = run.model
        lines = [f"{path}: dfem {a['kind']} file (format {a['format_version']}, written by dfem "
                 f"{a.get('dfem_version', '?')}, created {a.get('created', '?')})"]
        lines.append(f"status: {a['status']}")
        lines.append(f"stop reason: {a.get('stop_reason') or '-'}")
        lines.append(f"seed: {a.get('seed', '?')}")
        extra = {k: v for k, v in a.items() if k not in _ROOT_ATTRS}
        for k, v in extra.items():
            lines.append(f"{k}: {v}")
        n_proj = len(m.projectile_elements)
        proj = "no projectile" if m.projectile_body < 0 else (
            f"projectile body {m.projectile_body} ({n_proj} elements, radius {m.projectile_radius * 1e3:.4g} mm)")
        lines.append(f"model: {m.n_nodes} nodes, {m.n_elements} elements ({len(m.triangles)} triangles, "
                     f"{len(m.quads)} quads), {m.n_bodies} bodies, {m.n_grains} grains, {proj}")
        lines.append(f"bin: {m.bin_width:g} m x {m.bin_depth:g} m, thickness {m.thickness:g} m; obstacles: "
                     f"{', '.join(m.obstacle_names) or 'none'}")
        if run.n_frames:
            t, s = run.times, run.steps
            lines.append(f"frames: {run.n_frames}, t = {t[0]:.6g} .. {t[-1]:.6g} s, steps {s[0]} .. {s[-1]}")
        else:
            lines.append("frames: 0")
        e = run.energies
        if e and len(e["time"]):
            tail = ""
            if "balance_relative" in e:
                tail = f", final balance_relative {e['balance_relative'][-1]:.3g}"
            lines.append(f"energies: {len(e['time'])} records, t = {e['time'][0]:.6g} .. {e['time'][-1]:.6g} s{tail}")
        tr = run.track
        if tr is not None:
            span = f", t = {tr['time'][0]:.6g} .. {tr['time'][-1]:.6g} s" if len(tr.get("time", ())) else ""
            attrs = ", ".join(f"{k} = {v}" for k, v in tr.attrs.items())
            lines.append(f"track: {len(tr.get('time', ()))} samples{span}" + (f"; {attrs}" if attrs else ""))
        ck = run.checkpoint
        if ck is not None:
            state, meta = ck
            lines.append(f"checkpoint: frame {meta['frame']}, step {meta['step']}, t = {meta['time']:.6g} s, "
                         f"{_size(len(state))}")
        elif "checkpoint" in f:
            lines.append("checkpoint: invalid (interrupted while being written)")
        summary = run.summary
        if summary is not None:
            lines.append(f"summary keys: {', '.join(summary) if isinstance(summary, dict) else type(summary).__name__}")
        lines.append("datasets:")
        items = []
        f.visititems(lambda name, obj: items.append((name, obj)) if isinstance(obj, h5py.Dataset) else None)
        width = max((len(name) for name, _ in items), default=0) + 1
        for name, ds in items:
            dtype = "str" if h5py.check_string_dtype(ds.dtype) else str(ds.dtype)
            lines.append(f"  /{name:<{width}} {str(ds.shape):<18} {dtype}")
    lines.append(f"size on disk: {_size(os.path.getsize(path))}")
    return "\n".join(lines)


__all__ = ["ModelInfo", "RunWriter", "Run", "Frame", "TrackData", "open_run", "describe", "FORMAT",
           "RunFileError", "DamagedFileError", "check_resumable", "FileInUseError", "RunWriteError", "broken_files", "CHECKSUM_COLUMNS",
           "FORMAT_VERSION", "CONTACT_FIELDS", "TRACK_FIELDS", "ROLE_GRAIN", "ROLE_PROJECTILE"]
