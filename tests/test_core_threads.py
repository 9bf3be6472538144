"""Threads: results do not depend on the worker count; ``step`` releases the GIL;
a second Python thread touching the same simulation gets a clean exception; and
Ctrl-C stops a run between two steps with the simulation still usable.

No timing assertions: durations only size the runs so that there is something
to overlap with.
"""

import os
import signal
import threading
import time

import numpy as np
import pytest

import core_scenes as cs

GAP = 1.0e-5


def agitated_bed(threads, columns=24, layers=24):
    """1152 grains in a bin, every grain thrown with a random velocity and spin so
    that contacts form at once. Sizes exceed the engine's parallel chunks (1024
    elements, 2048 nodes, 256 pairs), so two workers really split the work."""
    sim = cs.pile(columns, layers, gap=GAP).build({"threads": threads})
    cs.add_bin(sim, cs.bin_width(columns, GAP))
    rng = np.random.default_rng(7)
    for b in range(sim.n_bodies):
        sim.set_body_velocity(b, tuple(rng.normal(0.0, 0.2, 2)), float(rng.normal(0.0, 50.0)))
    return sim


def test_one_and_two_threads_are_bitwise_identical():
    runs = []
    for threads in (1, 2):
        sim = agitated_bed(threads)
        sim.step(1500)
        runs.append(sim)
    a, b = runs
    assert a.n_elements > 1024 and a.n_nodes > 2048 and a.stats["pairs"] > 256
    assert a.stats["contact_points"] > 0
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)
    assert np.array_equal(a.reactions, b.reactions)
    assert a.energies == b.energies
    ca, cb = a.contacts(), b.contacts()
    for k in ca:
        assert np.array_equal(ca[k], cb[k]), k
    assert a.save_state() == b.save_state()


def steps_for(sim, seconds):
    """Number of steps of `sim` that take about `seconds` here (sizing only; timed after 50
    warm-up steps, whose list builds and thread start-up would make it far too few)."""
    sim.step(50)
    t0 = time.perf_counter()
    sim.step(100)
    per_step = (time.perf_counter() - t0) / 100
    return max(200, int(seconds / per_step))


def test_step_releases_the_gil():
    sim = agitated_bed(1, columns=12, layers=12)
    n = steps_for(sim, 0.5)
    window = {}

    def run():
        window["start"] = time.perf_counter()
        sim.step(n, every=n)  # one chunk: no callback or signal check in between
        window["end"] = time.perf_counter()

    worker = threading.Thread(target=run)
    stamps = []
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())  # Python code: needs the GIL back after each sleep
        time.sleep(1e-3)
    worker.join()
    start, end = window["start"], window["end"]
    # Had the step held the GIL, this thread could only have run before the worker
    # entered the engine or after it left: nothing in the middle half of its window.
    quarter = (end - start) / 4
    during = [t for t in stamps if start + quarter < t < end - quarter]
    assert during, "the main thread made no progress while the engine stepped"
    assert sim.step_count == 150 + n


def test_second_thread_gets_already_borrowed_not_a_crash():
    sim = agitated_bed(1, columns=6, layers=6)
    inside, release = threading.Event(), threading.Event()
    errors = []

    def progress(step, t, dt):
        inside.set()  # the run is in progress and holds the object
        release.wait(10)

    def run():
        try:
            sim.step(200, progress=progress, every=100)
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    worker = threading.Thread(target=run)
    worker.start()
    assert inside.wait(10)
    try:
        with pytest.raises(RuntimeError, match="(?i)already (mutably )?borrowed"):
            sim.positions
        with pytest.raises(RuntimeError, match="(?i)already (mutably )?borrowed"):
            sim.step(1)
        with pytest.raises(RuntimeError, match="(?i)already (mutably )?borrowed"):
            sim.save_state()
    finally:
        release.set()
        worker.join()
    assert not errors
    assert sim.step_count == 200  # the run finished; the object is fine
    assert np.all(np.isfinite(sim.positions))


def test_ctrl_c_stops_between_two_steps_and_the_run_can_go_on():
    every = 50
    sim = cs.pile_sim(4, 3)
    n = steps_for(sim, 5.0)  # far more than the interrupt leaves time for
    start = sim.step_count
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            sim.step(n, every=every)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, old)
    stopped = sim.step_count
    assert start < stopped < start + n
    # Ctrl-C is checked between steps (not only every `every` steps): it stops between two.
    assert np.all(np.isfinite(sim.positions))
    # The interrupted run continues exactly as one that was never interrupted.
    sim.step(500)
    ref = cs.pile_sim(4, 3)
    ref.step(stopped + 500)
    assert sim.step_count == ref.step_count
    assert np.array_equal(sim.positions, ref.positions)
    assert np.array_equal(sim.velocities, ref.velocities)
