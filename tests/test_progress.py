"""The progress line: a run that may stop before its maximum shows its ETA as a bound."""

import io

from dfem.progress import Progress


def _line(upper_bound):
    s = io.StringIO()
    p = Progress("impact", 0.5, stream=s, interval=0.0, upper_bound=upper_bound)
    p.update(1, 0.0, 1e-6)
    p.update(10, 0.1, 1e-6)
    return s.getvalue().split("\r")[-1]


def test_a_maximum_duration_is_shown_as_a_bound():
    bounded, exact = _line(True), _line(False)
    assert "t = 0.1000/<= 0.5000 s" in bounded and "ETA <= " in bounded
    assert "<=" not in exact and "t = 0.1000/0.5000 s" in exact and "ETA " in exact


def test_an_interruptible_turns_a_stop_signal_into_a_request_and_restores_the_handlers_each_time():
    import os
    import signal

    from dfem.progress import Interruptible

    before = signal.getsignal(signal.SIGTERM)
    stop = Interruptible()
    for _ in range(2):  # one instance, entered twice
        with stop:
            assert signal.getsignal(signal.SIGTERM) is not before
            os.kill(os.getpid(), signal.SIGTERM)
            assert stop.requested and stop.signum == signal.SIGTERM
        assert signal.getsignal(signal.SIGTERM) is before
        stop.requested = False
