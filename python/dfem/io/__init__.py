"""HDF5 run files: the writer a simulation appends to and the reader analysis opens.

The layout is the contract in ``docs/file-format.md``; this package is its only
implementation: ``layout`` (names, errors, checksums, the model group),
``writer`` (RunWriter and the resume rules), ``reader`` (open_run, Run) and
``describe``. ``ModelInfo`` lives in :mod:`dfem.model` (re-exported here). SI units throughout, y up. Element ids are triangles first,
then quads (element ``t + k`` is quad ``k``).

How writing commits frames and survives a full disk is the writer's to say
(:mod:`dfem.io.writer`).

Every frame's arrays, the checkpoint state, the model, the scene and the
summary carry a CRC-32; readers verify them and refuse a damaged part with
:class:`DamagedFileError`.

Writers hold an exclusive ``flock`` on the file (a second writer is refused with
:class:`FileInUseError`) and open it without HDF5 file locking, so that
``dfem info`` or an analysis can read a file while a run is still writing it.
"""


from ..model import ROLE_GRAIN, ROLE_PROJECTILE, ModelInfo
from .describe import describe
from .layout import (
    CHECKSUM_COLUMNS, CONTACT_FIELDS, FORMAT, FORMAT_VERSION, KINDS, TRACK_FIELDS, DamagedFileError, FileInUseError,
    RunFileError, RunWriteError,
)
from .reader import Frame, Run, TrackData, open_run
from .writer import RunWriter, broken_files, check_resumable, repair_truncated

__all__ = ["ModelInfo", "RunWriter", "Run", "Frame", "TrackData", "open_run", "describe", "FORMAT",
           "RunFileError", "DamagedFileError", "check_resumable", "FileInUseError", "RunWriteError", "broken_files", "repair_truncated", "CHECKSUM_COLUMNS",
           "FORMAT_VERSION", "CONTACT_FIELDS", "TRACK_FIELDS", "ROLE_GRAIN", "ROLE_PROJECTILE", "KINDS"]
