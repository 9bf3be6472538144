"""Resource guard for scenes: the memory a scene's bed and projectile will take,
estimated from the grain count before anything is poured, against what the
machine has (``DFEM_MEMORY_LIMIT`` in bytes when set, else the kernel's
MemAvailable). A scene that cannot fit is refused with one line saying how much
it would need and how much is available, instead of allocating until the
machine runs out.
"""

from __future__ import annotations

from . import _core
from .scene import Scene

#: Bytes per grain held by the Python layer while pouring and settling (the poured
#: vertices and their temporaries, the model arrays, one frame), on the high side.
PYTHON_BYTES_PER_GRAIN = 1024
#: Nodes and quads of the level-0 projectile (32 quads).
PROJECTILE_NODES, PROJECTILE_QUADS = 41, 32
_COUNT_MAX = 2**62  # counts beyond this are reported as this (the estimate saturates anyway)


class ResourceError(ValueError):
    """A scene or model too large for the memory available (bad input: exit 2)."""


def human(n: float) -> str:
    """Bytes as GiB (MiB below one GiB)."""
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def scene_memory(scene: Scene) -> int:
    """Estimated bytes of the bed and projectile of `scene` (engine plus Python arrays)."""
    grains = min(scene.bed.grain_count(), _COUNT_MAX)
    engine = _core.estimate_memory(min(3 * grains + PROJECTILE_NODES, _COUNT_MAX), grains, PROJECTILE_QUADS, grains + 1)
    return min(engine + grains * PYTHON_BYTES_PER_GRAIN, 2**64 - 1)


def check_scene(scene: Scene) -> None:
    """Raises :class:`ResourceError` when `scene` would need more memory than is available."""
    need = scene_memory(scene)
    avail = _core.available_memory()
    if avail is not None and need > avail:
        b = scene.bed
        raise ResourceError(
            f"bed: {b.grain_count():.4g} grains (bed.width = {b.width!r} m x bed.depth = {b.depth!r} m of "
            f"{b.grain.area():.3g} m^2 grains) would need about {human(need)} of memory, but {human(avail)} is "
            "available: make the bed smaller or the grains larger")
