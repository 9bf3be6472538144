"""A progress line for long runs: simulated time, step, dt and ETA, on stderr."""

from __future__ import annotations

import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Iterator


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


class Terminated(KeyboardInterrupt):
    """A SIGTERM (a batch scheduler ending the job at its time limit, ``kill``): a run
    stops on it as on Ctrl-C, at the next safe point, with its checkpoint written."""


#: The signals that stop a run at a safe point: Ctrl-C and a scheduler's SIGTERM.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def stop_exception(signum: int) -> KeyboardInterrupt:
    """The exception a stop by signal `signum` raises: Terminated for SIGTERM, else KeyboardInterrupt."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _raise_stop(signum, frame):
    raise stop_exception(signum)


@contextmanager
def _handlers(handlers: dict) -> Iterator[None]:
    """The signal handlers `handlers` ({signal: handler}) inside, the old ones restored
    after (main thread only: elsewhere signals cannot be handled, and this is a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {sig: signal.signal(sig, handler) for sig, handler in handlers.items()}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def stops_raise():
    """Inside, a SIGTERM raises :class:`Terminated` as Ctrl-C raises KeyboardInterrupt
    (main thread only): the command-line's handler for both."""
    return _handlers({signal.SIGTERM: _raise_stop})


def stops_ignored():
    """Ctrl-C and SIGTERM ignored inside (main thread only): for writes that a burst of
    signals must not cut short."""
    return _handlers({sig: signal.SIG_IGN for sig in STOP_SIGNALS})


class Interruptible:
    """Turns Ctrl-C or a SIGTERM into a request honoured at the next safe point of a run loop.

    Inside ``with Interruptible() as stop:`` either signal only sets ``stop.requested``
    (main thread only); the loop finishes the step it is in, writes its checkpoint
    and then raises :meth:`exception` itself (KeyboardInterrupt, or
    :class:`Terminated` for a SIGTERM), so the file can be resumed exactly. A
    ``KeyboardInterrupt`` raised from inside the engine (by a progress callback) is
    folded into the same request with :meth:`absorb`.
    """

    def __init__(self):
        self.requested = False
        self.signum = None
        self._installed = None

    def __enter__(self):
        self._installed = _handlers({sig: self._handler for sig in STOP_SIGNALS})
        self._installed.__enter__()
        return self

    def _handler(self, signum, frame):
        self.requested = True
        self.signum = self.signum or signum

    def exception(self) -> KeyboardInterrupt:
        """What the loop raises once it has stopped: Terminated after a SIGTERM, else KeyboardInterrupt."""
        return stop_exception(self.signum or signal.SIGINT)

    def absorb(self, call, *args, **kwargs):
        """Runs `call`, turning a KeyboardInterrupt into a request."""
        try:
            return call(*args, **kwargs)
        except KeyboardInterrupt as e:
            self._handler(signal.SIGTERM if isinstance(e, Terminated) else signal.SIGINT, None)
            return None

    def __exit__(self, *exc):
        self._installed.__exit__(None, None, None)  # restore the handlers; exc goes on
        return False
