"""An eccentric impact keeps the set restitution: a one-triangle grain dropped on a corner
onto the floor, tilted so the contact's line of action misses its centre (no gravity, no
friction). For an eccentric impact the restitution is the normal velocity of the body's
rigid motion at the contact point, after over before; the dashpot is sized on the effective
mass there, 1 / (1/m + r_t^2 / J), so it holds only if J is the moment the grain turns with.
It read 0.61 (deformable) and 0.65 (rigid) for e = 0.5 at a 15 deg tilt while a body built
rigid took the triangle's exact moment and a deformable body's dashpot was sized on it."""

import numpy as np
import pytest

from dfem import _core

L = 3e-3  # m, the grain's base


def corner_rebound(rigid: bool, tilt_deg: float, e: float) -> tuple[float, float]:
    """(restitution at the corner, |spin| after, rad/s) of the grain dropped at 1 m/s."""
    th = np.radians(tilt_deg)
    base = np.array([[0.0, 0.0], [L, 0.0], [0.3 * L, 0.9 * L]])  # counter-clockwise
    x = base @ np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])
    low = int(np.argmin(x[:, 1]))
    x = x - x[low] + np.array([0.0, 1e-6])
    sim = _core.Simulation(x, materials=[[2500.0, 4.5e9, 0.2]], body_material=[0], triangles=[[0, 1, 2]],
                           body_rigid=[rigid], friction=0.0, restitution=e)
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    sim.set_body_velocity(0, (0.0, -1.0), 0.0)
    sim.step(int(2e-4 / sim.dt))  # the contact lasts a few microseconds
    assert sim.contacts()["element_a"].size == 0  # left the floor
    (_, vy), w = sim.body_motion(0)
    r = sim.positions[low] - sim.positions.mean(axis=0)  # equal lumped masses: the mean is the centre
    return vy + w * r[0], abs(w)


@pytest.mark.parametrize("tilt", [15.0, 30.0])
@pytest.mark.parametrize("e", [0.5, 0.9])
def test_a_grain_landing_on_a_corner_rebounds_with_the_set_restitution_rigid_or_deformable(tilt, e):
    deformable, spin_d = corner_rebound(False, tilt, e)
    rigid, spin_r = corner_rebound(True, tilt, e)
    assert spin_d > 100.0 and spin_r > 100.0  # eccentric: the impact does turn the grain
    assert deformable == pytest.approx(e, rel=0.08)
    assert rigid == pytest.approx(e, rel=0.08)
    assert rigid == pytest.approx(deformable, rel=0.03)  # the rigid limit of the same grain
