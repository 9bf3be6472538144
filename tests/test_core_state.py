"""Checkpoints: ``save_state``/``load_state`` continue a run bit for bit, including
the friction history of every contact; a settled bed restores into a bed +
projectile model; and a failed run raises ``SimulationError`` with the state of
the last good step still readable.
"""

import numpy as np
import pytest

import core_scenes as cs
import dfem._core as core

COLUMNS, LAYERS = 4, 3  # 24 grains in a bin
N1 = 40000  # settling under gravity (≈ 28 ms: fallen, landed, still)
N2 = 3000


def pile():
    return cs.pile_sim(COLUMNS, LAYERS)


def snapshot(sim):
    return dict(
        positions=sim.positions,
        velocities=sim.velocities,
        energies=sim.energies,
        step=sim.step_count,
        time=sim.time,
        dt=sim.dt,
        contacts=sim.contacts(),
        reactions=sim.reactions,
    )


def assert_identical(a, b):
    """Bitwise equality of two snapshots."""
    assert (a["step"], a["time"], a["dt"]) == (b["step"], b["time"], b["dt"])
    assert np.array_equal(a["positions"], b["positions"])
    assert np.array_equal(a["velocities"], b["velocities"])
    assert np.array_equal(a["reactions"], b["reactions"])
    assert a["energies"].keys() == b["energies"].keys()
    for k in a["energies"]:
        assert np.array_equal(a["energies"][k], b["energies"][k], equal_nan=True), k
    for k in a["contacts"]:
        assert np.array_equal(a["contacts"][k], b["contacts"][k]), k


@pytest.fixture(scope="module")
def run_a():
    """Run A: N1 steps, checkpoint, N2 more."""
    a = pile()
    a.step(N1)
    state = a.save_state()
    at_checkpoint = snapshot(a)
    a.energy_history(clear=True)
    a.step(N2)
    return dict(state=state, at_checkpoint=at_checkpoint, end=snapshot(a), history=a.energy_history())


def test_state_is_bytes_and_saving_changes_nothing(run_a):
    assert isinstance(run_a["state"], bytes)
    a = pile()
    a.step(100)
    s1 = a.save_state()
    assert a.save_state() == s1  # saving is pure
    a.step(1)
    assert a.save_state() != s1


def test_restored_run_continues_bit_for_bit(run_a):
    # The friction history matters here: the pile is full of loaded tangential springs.
    c = run_a["at_checkpoint"]["contacts"]
    assert len(c["normal_force"]) > 10 and np.any(c["tangential_force"] != 0.0)
    b = pile()
    b.load_state(run_a["state"])
    assert (b.step_count, b.time, b.dt) == (N1, run_a["at_checkpoint"]["time"], run_a["at_checkpoint"]["dt"])
    assert np.array_equal(b.positions, run_a["at_checkpoint"]["positions"])
    assert np.array_equal(b.velocities, run_a["at_checkpoint"]["velocities"])
    b.step(N2)
    assert_identical(snapshot(b), run_a["end"])
    hb, ha = b.energy_history(), run_a["history"]
    assert len(hb["step"]) == N2
    for k in ha:
        assert np.array_equal(hb[k], ha[k]), k


def test_rewinding_the_same_object_replays_the_run(run_a):
    a = pile()
    a.step(N1 + N2 + 500)  # past the checkpoint
    a.load_state(run_a["state"])
    assert a.step_count == N1
    a.step(N2)
    assert_identical(snapshot(a), run_a["end"])


def test_dropping_the_friction_history_changes_the_run(run_a):
    """Restore only positions and velocities: every tangential spring starts empty.
    After one step its elongation is at most |v_rel| dt, with |v_rel| <= 2 max|v|
    (each side's point velocity interpolates its nodes), so a fresh spring carries
    |f_t| <= k_t · 2 max|v| · dt, k_t = 0.889 · 0.1 E t (the default penalty and
    Mindlin's ratio 2(1-ν)/(2-ν)). The restored run's springs carry more than that,
    and the two trajectories part."""
    ck = run_a["at_checkpoint"]
    c = pile()
    c.set_positions(ck["positions"])
    c.set_velocities(ck["velocities"])
    c.step(1)
    nu, e_grain = cs.GRAIN_MATERIAL[2], cs.GRAIN_MATERIAL[1]
    kt = 2 * (1 - nu) / (2 - nu) * 0.1 * e_grain
    vmax = np.abs(ck["velocities"]).max() * np.sqrt(2)  # the velocities the first step moves the springs with
    fresh_bound = kt * 2 * vmax * c.dt
    assert np.abs(c.contacts()["tangential_force"]).max() <= fresh_bound * (1 + 1e-9)
    assert np.abs(ck["contacts"]["tangential_force"]).max() > 10 * fresh_bound
    c.step(N2 - 1)
    assert not np.array_equal(c.positions, run_a["end"]["positions"])


def test_bed_state_restores_into_bed_plus_projectile():
    columns = 8  # the bin is wider than the disk (16.15 mm)
    bed = cs.pile_sim(columns, LAYERS)
    bed.step(20000)
    state = bed.save_state()
    saved = snapshot(bed)
    n = bed.n_nodes

    ext = cs.pile_sim(columns, LAYERS, with_disk=True)
    assert ext.n_nodes > n and ext.n_bodies == bed.n_bodies + 1
    with pytest.raises(ValueError, match="allow extension"):
        ext.load_state(state)
    disk_x0 = ext.positions[n:]
    ext.load_state(state, allow_extension=True)
    # An extended model starts a new run from the restored positions: clock and step at 0.
    assert (ext.step_count, ext.time) == (0, 0.0)
    assert np.array_equal(ext.positions[:n], saved["positions"])
    assert np.array_equal(ext.velocities[:n], saved["velocities"])
    assert np.array_equal(ext.positions[n:], disk_x0)  # the projectile keeps its own state
    assert np.array_equal(ext.velocities[n:], np.zeros_like(disk_x0))

    # The disk starts 2 radii above the bed: it falls for sqrt(2·2r/g) ≈ 57 ms before
    # touching, so over the next 2000 steps (1.4 ms) the bed evolves exactly as alone.
    # (20000 is a multiple of dt_update_interval = 100: both re-estimate dt at once
    # from the same positions, and the grains, not the disk, set the critical step.)
    bed.step(2000)
    ext.step(2000)
    assert np.array_equal(ext.positions[:n], bed.positions)
    assert np.array_equal(ext.velocities[:n], bed.velocities)
    g, t = cs.G, ext.time
    np.testing.assert_allclose(ext.velocities[n:, 1], -g * t, rtol=0, atol=g * ext.dt)


def test_a_run_can_start_its_clock_later_but_only_before_its_first_step():
    # An impact whose free flight was computed in closed form starts at the flight's end: the
    # clock starts there, time-dependent loads are read at that clock (a gravity schedule that
    # switches on at 10 ms acts from the first step of a run started at 20 ms), and the clock
    # cannot be moved once the run has stepped. A bad time is named.
    sim = pile()
    with pytest.raises(ValueError, match="must be finite and >= 0"):
        sim.set_start_time(-1e-3)
    with pytest.raises(ValueError, match="must be finite and >= 0"):
        sim.set_start_time(float("nan"))
    sim.set_gravity([0.0, 0.01], [[0.0, 0.0], [0.0, -cs.G]])
    v0 = sim.velocities.copy()
    sim.set_start_time(0.02)
    assert sim.time == 0.02
    sim.step(1)
    assert sim.time == pytest.approx(0.02 + sim.dt, rel=1e-12)
    free = np.abs(sim.velocities[:, 1] - v0[:, 1]) > 0.5 * cs.G * sim.dt  # gravity acted on every node
    assert free.all()
    with pytest.raises(ValueError, match="only be set before the first"):
        sim.set_start_time(0.0)


# ----- failure -------------------------------------------------------------------

KINDS = {"non_finite", "inverted_element", "degenerate_element", "deep_penetration", "unstable", "time_step_collapse", "energy_balance"}


def test_forced_unstable_step_raises_simulation_error():
    """dt = 3 × critical: central difference amplifies the highest mode by
    |λ| ≈ (ω dt)² ≈ 36 per step, so rounding noise blows up within tens of steps."""
    critical = cs.one_grain().build().stable_step["critical"]
    sim = cs.one_grain().build({"dt": 3 * critical, "dt_force": True})
    sim.set_body_velocity(0, (0.0, 0.0), omega=1.0)
    with pytest.raises(core.SimulationError) as info:
        sim.step(10000)
    err = info.value
    assert isinstance(err, RuntimeError)
    assert err.kind in KINDS
    assert err.step == sim.step_count and 0 < err.step < 10000
    assert err.time == sim.time
    assert isinstance(err.quantity, str) and err.quantity
    assert np.isfinite(err.value) and np.isfinite(err.limit)
    assert err.element is None or 0 <= err.element < sim.n_elements
    assert err.node is None or 0 <= err.node < sim.n_nodes
    assert err.element is not None or err.node is not None
    if err.element is not None:
        assert err.body == sim.element_body[err.element]
    if err.node is not None:
        assert err.body == sim.node_body[err.node]
    msg = str(err)
    assert err.kind in msg and f"step {err.step}" in msg and err.quantity in msg
    if err.kind == "unstable":
        # The speed limit is max_speed_fraction (0.5) × the slowest c_d among the
        # materials the bodies use (here the grain's).
        c_min = cs.dilatational_wave_speed(*cs.MATERIALS[0])
        assert err.limit == pytest.approx(0.5 * c_min, rel=1e-12)
        assert err.value > err.limit
    # The state of the last good step stays readable.
    assert np.all(np.isfinite(sim.positions)) and np.all(np.isfinite(sim.velocities))
    assert sim.positions.shape == (3, 2)
    sim.energies, sim.contacts(), sim.element_stress_strain(), sim.save_state()


@pytest.mark.parametrize("reconfigured", [False, True])
def test_a_node_past_the_speed_limit_stops_the_first_step(reconfigured):
    """The runaway limit, max_speed_fraction (0.5) of the slowest body material's c_d, holds
    from the first step and after a change of configuration (it is set when the scene is
    prepared): 0.4 c_d steps on, 0.6 c_d stops with kind "unstable" at that limit."""
    c_min = cs.dilatational_wave_speed(*cs.MATERIALS[0])
    for fraction, fails in ((0.4, False), (0.6, True)):
        sim = cs.one_grain(height=0.1).build()
        if reconfigured:
            sim.set_penalty_scale(0.5)
        sim.set_body_velocity(0, (fraction * c_min, 0.0))
        if not fails:
            sim.step(1)
            continue
        with pytest.raises(core.SimulationError) as info:
            sim.step(1)
        assert info.value.kind == "unstable" and info.value.step == 0
        assert info.value.limit == pytest.approx(0.5 * c_min, rel=1e-12) and info.value.value > info.value.limit


def test_simulation_error_pickles_with_its_attributes():
    import pickle

    assert core.SimulationError.__module__ == "dfem._core"
    critical = cs.one_grain().build().stable_step["critical"]
    sim = cs.one_grain().build({"dt": 3 * critical, "dt_force": True})
    with pytest.raises(core.SimulationError) as info:
        sim.step(10000)
    back = pickle.loads(pickle.dumps(info.value))
    assert (back.kind, back.step) == (info.value.kind, info.value.step)
