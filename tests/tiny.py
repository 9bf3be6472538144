"""The tiny bed of the Python tests: a 4 x 1.2 cm bin of the ``small`` preset's grains
(about 80), settled under constant gravity, with the disk aimed at x = 3 cm.

Importable from the test modules as ``tiny`` (pytest puts ``tests/`` on sys.path).
"""

from __future__ import annotations


def tiny_text(max_time: float = 0.02, frame_interval: float = 0.005, threads: int = 1) -> str:
    """The tiny scene as TOML: settled for at most `max_time` (s), a frame every
    `frame_interval` (s), on `threads` engine threads."""
    return f"""
preset = "small"
[bed]
width = 0.04
depth = 0.012
[gravity]
schedule = "constant"
[settle]
max_time = {max_time}
frame_interval = {frame_interval}
[numerics]
threads = {threads}
[projectile]
aim_x = 0.03
"""


#: The default tiny scene: 20 ms of settling (grains still falling at the end), one thread.
TINY = tiny_text()



def interrupt_after(monkeypatch, calls: int, phase: str | None = None) -> None:
    """Ctrl-C at the `calls`-th progress update (of settling phase `phase` only, if given):
    the engine stops at a sample boundary, as a real Ctrl-C would. ``monkeypatch.undo()``
    ends it."""
    from dfem import progress

    count = {"n": 0}
    original = progress.Progress.update

    def update(self, step, t, dt, now=None):
        count["n"] += phase is None or now == phase
        if count["n"] == calls:
            raise KeyboardInterrupt
        return original(self, step, t, dt, now)

    monkeypatch.setattr(progress.Progress, "update", update)
