"""A progress line for long runs: simulated time, step, dt and ETA, on stderr."""

from __future__ import annotations

import sys
import time


class Progress:
    """Prints ``label  t = … / … s  step …  dt …  ETA …`` at most every `interval` seconds.

    Silent when ``quiet``. Call :meth:`update` from the engine's progress callback
    and :meth:`done` at the end. With ``upper_bound``, `t_end` (s) is only the most a
    run may last (it may stop earlier, at rest or once its class is decided): the ETA
    is then shown as a bound, ``ETA <= …``.
    """

    def __init__(self, label: str, t_end: float, quiet: bool = False, interval: float = 0.5, stream=None,
                 upper_bound: bool = False):
        self.label = label
        self.t_end = t_end
        self.upper_bound = upper_bound
        self.quiet = quiet
        self.interval = interval
        self.stream = stream or sys.stderr
        self.start = time.monotonic()
        self.last = 0.0
        self.t0: float | None = None

    def update(self, step: int, t: float, dt: float, note: str = "") -> None:
        """Report the engine at `step`, time `t` (s), increment `dt` (s)."""
        if self.quiet:
            return
        now = time.monotonic()
        if self.t0 is None:
            self.t0 = t
        if now - self.last < self.interval:
            return
        self.last = now
        elapsed = now - self.start
        frac = (t - self.t0) / max(self.t_end - self.t0, 1e-300)
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        width = 24
        filled = int(width * min(max(frac, 0.0), 1.0))
        bar = "#" * filled + "-" * (width - filled)
        eta_s = f"{eta:6.0f} s" if eta == eta else "     ? s"
        bound = "<= " if self.upper_bound else ""
        self.stream.write(
            f"\r{self.label} [{bar}] t = {t:.4f}/{bound}{self.t_end:.4f} s  step {step}  dt {dt:.2e} s  ETA {bound}{eta_s} {note}   "
        )
        self.stream.flush()

    def done(self, message: str = "") -> None:
        """Ends the line (and prints `message`)."""
        if self.quiet:
            return
        self.stream.write(f"\r{self.label}: {message} ({time.monotonic() - self.start:.1f} s wall){' ' * 30}\n")
        self.stream.flush()


class Interruptible:
    """Turns Ctrl-C into a request honoured at the next safe point of a run loop.

    Inside ``with Interruptible() as stop:`` a SIGINT only sets ``stop.requested``
    (main thread only); the loop finishes the step it is in, writes its checkpoint
    and then raises :class:`KeyboardInterrupt` itself, so the file can be resumed
    exactly. A ``KeyboardInterrupt`` raised from inside the engine (by a progress
    callback) is folded into the same request with :meth:`absorb`.
    """

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def _handler(self, signum, frame):
        self.requested = True

    def absorb(self, call, *args, **kwargs):
        """Runs `call`, turning a KeyboardInterrupt into a request."""
        try:
            return call(*args, **kwargs)
        except KeyboardInterrupt:
            self.requested = True
            return None

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False
