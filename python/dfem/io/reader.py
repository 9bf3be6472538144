"""The reader of run files: :func:`open_run` gives a :class:`Run` whose frames,
energies, track, checkpoint and summary are read on demand and checked against
their CRC-32s (:class:`DamagedFileError` names a damaged part)."""

from __future__ import annotations

import json
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .layout import (
    ATTRS_CRC, CHECKSUM_COLUMNS, CONTACT_FIELDS, ROW_CRC, TRACK_FIELDS, DamagedFileError, _attrs_crc, _check_format,
    _clock_crc, _crc, _n_frames, _open_h5, _plain, _read_model, _row_crcs, _RunFile,
)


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
            with _hdf5_errors(self.path, "its layout"):
                self._open_parts()
        except BaseException:
            self._f.close()
            raise

    def _open_parts(self):
        """Check the format, read the model, the frame count and the frame checksums."""
        _check_format(self._f, self.path)
        self.model = _read_model(self._f["model"], self.path)
        self._n = _n_frames(self._f["frames"])
        fr = self._f["frames"]
        self._sums = fr["checksum"][: self._n] if "checksum" in fr else None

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
        """Read and check every frame, the checkpoint, the scene, the summary, the energy
        records and the track (their CRC-32s and consistency); DamagedFileError naming the
        first damaged part."""
        with _hdf5_errors(self.path, "a part of it"):
            for i in range(self._n):
                self.frame(i)
            self.checkpoint
            self.scene_text
            self.summary
            self.energies
            self.track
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
        cols = {name: g[name][:n] for name in g if name != ROW_CRC}
        if ROW_CRC in g:
            self._check_rows("/energies", g[ROW_CRC][:n], list(cols.values()))
        return cols

    @property
    def track(self) -> TrackData | None:
        """Projectile track (``/track`` columns as arrays, attributes in ``.attrs``), or None."""
        if "track" not in self.file:
            return None
        g = self.file["track"]
        names = [name for name in g if isinstance(g[name], h5py.Dataset)]
        n = min((g[name].shape[0] for name in names), default=0)
        cols = {name: g[name][:n] for name in names if name != ROW_CRC}
        if ROW_CRC in g:
            self._check_rows("/track", g[ROW_CRC][:n], [cols[name] for name in TRACK_FIELDS if name in cols])
        attrs = {k: _plain(v) for k, v in g.attrs.items()}
        _verify(self.path, "/track attributes", attrs.pop(ATTRS_CRC, None), _attrs_crc(g.attrs))
        return TrackData(cols, attrs)

    def _check_rows(self, group, stored, columns):
        """DamagedFileError naming the rows of ``group`` whose CRC-32 differs from ``stored``."""
        bad = np.flatnonzero(_row_crcs(columns) != stored) if len(stored) else []
        if len(bad):
            shown = ", ".join(str(i) for i in bad[:10]) + (f" and {len(bad) - 10} more" if len(bad) > 10 else "")
            raise DamagedFileError(f"{self.path}: {group} rows {shown} do not match their checksums: "
                                   "the file is damaged")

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
        _verify(self.path, "/checkpoint attributes", meta.pop(ATTRS_CRC, None), _attrs_crc(g.attrs))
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


def open_run(path) -> Run:
    """Open a run file for reading; raises RunFileError (a ValueError) if it is not a dfem
    run file, DamagedFileError if its model fails its checks."""
    return Run(path)


@contextmanager
def _hdf5_errors(path, what):
    """HDF5's own read errors (damaged metadata) as a DamagedFileError naming ``path``."""
    try:
        yield
    except (OSError, KeyError, RuntimeError) as e:
        text = str(e).strip("'\"").splitlines()[0] if str(e) else type(e).__name__
        raise DamagedFileError(f"{path}: HDF5 cannot read {what} ({text}): the file is damaged") from None


def _verify(path, what, stored, computed):
    """DamagedFileError if a stored CRC-32 (None: none stored, an older file) differs from ``computed``."""
    if stored is not None and int(stored) != int(computed):
        raise DamagedFileError(f"{path}: {what} does not match its checksum (stored {int(stored):08x}, "
                               f"computed {int(computed):08x}): the file is damaged")
