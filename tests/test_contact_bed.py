"""The contact law on the shipped small bed (1,517 grains at rest): it stays at rest
under any damping, and at the full reported critical step."""

import numpy as np
import pytest

from dfem.cli import packaged_small_bed
from dfem.io import open_run
from dfem.scene import from_toml
from dfem.simulation import make_simulation


def bed_simulation(restitution=None, config=None):
    """The shipped bed's simulation restored from its checkpoint, with the contact
    restitution (grains and walls) replaced when given, and engine `config` overrides."""
    with open_run(packaged_small_bed()) as bed:
        scene = from_toml(bed.scene_text)
        state, _ = bed.checkpoint
        model = bed.model
    if restitution is not None:
        scene.materials.restitution = restitution
        scene.materials.wall_restitution = restitution
    sim = make_simulation(model, scene, config=config)
    sim.set_gravity([0.0], [[0.0, -scene.gravity.g]])
    sim.load_state(state)
    return sim


@pytest.mark.parametrize("restitution", [0.1, 0.2, 0.5, 0.9])
def test_a_settled_bed_stays_still_under_any_damping(restitution):
    """Settled at e = 0.5, loaded at another restitution and no projectile: the dashpot
    may change how fast motion dies, never start any (median node displacement over
    20 ms below 1e-8 m; before the body-level dashpot, e = 0.2 moved it 0.3 mm)."""
    sim = bed_simulation(restitution)
    x0 = np.array(sim.positions)
    t_end = sim.time + 0.02
    while sim.time < t_end:
        sim.step(1000)
    moved = np.linalg.norm(np.array(sim.positions) - x0, axis=1)
    assert np.median(moved) < 1e-8, f"e = {restitution}: median displacement {np.median(moved):.3e} m"


def test_the_bed_stays_quiet_at_the_full_critical_step():
    """A fixed step equal to the reported critical one (1.0x), read once the engine has
    measured the bed's contacts (the step is re-estimated every 100 steps: a node in
    several contacts carries their stiffness together): 5,000 steps, no failure, and
    the grains stay at rest (rms node speed below 1e-4 m/s)."""
    probe = bed_simulation()
    probe.step(101)
    critical = probe.stable_step["critical"]
    sim = bed_simulation(config={"dt": critical})
    assert sim.dt == pytest.approx(critical, rel=1e-12)
    for _ in range(5):
        sim.step(1000)
    v = np.array(sim.velocities)
    rms = float(np.sqrt((v**2).sum(axis=1).mean()))
    assert rms < 1e-4, f"rms node speed {rms:.3e} m/s at 1.0x the critical step"
