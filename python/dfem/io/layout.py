"""The run-file layout (``docs/file-format.md``): names, field tables, errors,
checksums, the ``/model`` group and the low-level dataset helpers that the
writer, the reader and ``describe`` share."""

from __future__ import annotations

import errno
import json
import os
import re
import zlib
from pathlib import Path

import h5py
import numpy as np

from ..model import ModelInfo

FORMAT = "dfem-run"
FORMAT_VERSION = 1
KINDS = ("bed", "impact")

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
        if not clean:
            kept = "HDF5 failed mid-write; the frames committed before it are kept (--resume repairs the file)"
        elif n_frames > 0:
            kept = (f"it keeps its {n_frames} complete frame{'s' if n_frames != 1 else ''}; "
                    "free space and resume with --resume")
        else:
            kept = "no frame was complete; free space and run it again"
        super().__init__(f"{path}: writing {what} failed: {reason}; {kept}")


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


ROW_CRC = "crc32"  # the per-row checksum dataset of /energies and /track


def _row_crcs(columns) -> np.ndarray:
    """CRC-32 of every row across ``columns`` (arrays with equal first dimension, in order), (k,) u4."""
    k = len(columns[0]) if columns else 0
    if k == 0:
        return np.zeros(0, dtype=np.uint32)
    rows = np.hstack([np.ascontiguousarray(c).view(np.uint8).reshape(k, -1) for c in columns])
    return np.fromiter((zlib.crc32(r) for r in rows), dtype=np.uint32, count=k)


ATTRS_CRC = "attrs_crc32"  # CRC-32 of the other attributes of /checkpoint and /track


def _attrs_crc(attrs, skip=("crc32", ATTRS_CRC)) -> int:
    """CRC-32 of a canonical text of the attributes ``attrs`` (names sorted; those in ``skip`` left out)."""
    def plain(v):
        v = _plain(v)
        return v.tolist() if isinstance(v, np.ndarray) else v

    items = [[k, plain(attrs[k])] for k in sorted(attrs) if k not in skip]
    return _crc(json.dumps(items, default=repr).encode())


def _clock_crc(step, time) -> int:
    return _crc(np.array([int(step)], dtype=np.int64), np.array([float(time)], dtype=np.float64))


# --------------------------------------------------------------------------- model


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
    try:
        if mode != "r":
            return h5py.File(path, mode, locking=False)
        try:
            return h5py.File(path, "r")
        except OSError:
            return h5py.File(path, "r", locking=False)
    except OSError as e:
        cut = truncation(e)
        if cut is None:
            raise
        raise DamagedFileError(f"{path}: truncated ({cut[0]} of {cut[1]} bytes: a write failed mid-way); "
                               "`--resume` repairs it and continues from its checkpoint") from None


def truncation(error: BaseException) -> tuple[int, int] | None:
    """(bytes on disk, bytes HDF5 expects) when ``error`` is HDF5's "truncated file"; else None."""
    m = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", str(error))
    return (int(m.group(1)), int(m.group(2))) if m else None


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


def _filter(compression, level=None):
    """(HDF5 filter name, its option) of a compression choice ("none"/None, "gzip" with a
    level 1-9 (default 4), "lzf"), None for no filter; ValueError naming an unknown choice."""
    if compression in (None, "none"):
        return None
    if compression == "lzf":
        return ("lzf", None)
    if compression == "gzip":
        level = 4 if level is None else level
        if isinstance(level, bool) or not isinstance(level, int) or not 1 <= level <= 9:
            raise ValueError(f"compression_level = {level!r}: must be an integer in [1, 9]")
        return ("gzip", level)
    raise ValueError(f"compression = {compression!r}: must be 'none', 'gzip' or 'lzf'")


def _resizable(group, name, trailing, dtype, chunk_rows, compression):
    """An empty dataset (0, *trailing) extensible along axis 0; `compression` is None, a
    (filter, option) pair from :func:`_filter` or a filter name."""
    chunk = (max(1, chunk_rows),) + tuple(max(1, d) for d in trailing)
    if isinstance(compression, str):
        compression = _filter(compression)
    filt, opts = compression if compression is not None else (None, None)
    return group.create_dataset(name, shape=(0,) + tuple(trailing), maxshape=(None,) + tuple(trailing),
                                dtype=dtype, chunks=chunk, compression=filt, compression_opts=opts,
                                shuffle=filt is not None)


def _room(ds, rows) -> int:
    """Bytes HDF5 allocates to append ``rows`` rows to ``ds``: the new chunks the rows reach
    (chunks are allocated whole). ``ds`` may be a (trailing shape, dtype, chunk rows) triple for
    a dataset not yet created."""
    if isinstance(ds, tuple):
        (trailing, dtype, chunk_rows), n = ds, 0
    else:
        trailing, dtype, chunk_rows, n = ds.shape[1:], ds.dtype, (ds.chunks or (1,))[0], ds.shape[0]
    row = int(np.prod(trailing, dtype=np.int64)) * np.dtype(dtype).itemsize
    c = max(1, int(chunk_rows))
    new_chunks = -(-(n + int(rows)) // c) - (-(-n // c))
    return new_chunks * c * row


def _first_after(values, limit) -> int:
    """Number of leading entries of the (non-decreasing) ``values`` that are <= ``limit``."""
    above = np.flatnonzero(np.asarray(values) > limit)
    return int(above[0]) if len(above) else len(values)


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
