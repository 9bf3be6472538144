"""Disk grains through ``dfem._core``: a disk is a rigid body of one triangle inscribed
in its circle and touches others through the circle (the Rust tests check its
collisions, rolling and angular momentum; these check the Python face and a small
heap against theory)."""

import math

import numpy as np
import pytest

import dfem._core as core

RHO, E, NU = 2600.0, 7.0e9, 0.2
R = 1.197e-3  # m, the study's Appendix I grain (2.394 mm)


def inscribed(centres, r):
    """Nodes (3 n, 2) and triangles (n, 3) of the triangles inscribed in disks of radius r at centres."""
    a = np.pi / 2 + np.arange(3) * 2 * np.pi / 3
    local = r * np.column_stack([np.cos(a), np.sin(a)])
    nodes = (np.asarray(centres, float)[:, None, :] + local[None]).reshape(-1, 2)
    return nodes, np.arange(len(nodes)).reshape(-1, 3)


def disks(centres, r=R, rigid=True, radius=None, **config):
    nodes, tris = inscribed(centres, r)
    n = len(tris)
    return core.Simulation(nodes, np.array([[RHO, E, NU]]), np.zeros(n, np.int64), triangles=tris,
                           triangle_body=np.arange(n), body_rigid=np.full(n, rigid),
                           disk_radius=np.full(n, r) if radius is None else radius, friction=0.5, restitution=0.5,
                           config=config or None)


def test_a_disk_has_the_mass_of_a_disk():
    sim = disks([(0.0, 0.0)])
    assert sim.node_masses.sum() == pytest.approx(RHO * math.pi * R * R, rel=1e-12)


@pytest.mark.parametrize("radius, rigid, words", [
    ([-1e-3], True, "disk_radius[0] = -0.001"),
    ([R], False, "rigid body of exactly one triangle"),
    ([R, R], True, "disk_radius: 2 entries"),
])
def test_bad_disks_are_refused_by_name(radius, rigid, words):
    with pytest.raises(ValueError) as e:
        disks([(0.0, 0.0)], rigid=rigid, radius=np.array(radius))
    assert words in str(e.value)


def test_a_heap_of_disks_rests_on_the_floor_with_its_weight():
    # 3 rows of 8 disks dropped into a bin: at rest the floor carries all of them.
    xs = 2.5 * R + 2.6 * R * np.arange(8)
    centres = [(x + (j % 2) * R, R * 1.05 + 2.4 * R * j) for j in range(3) for x in xs]
    sim = disks(centres)
    width = 2.6 * R * 8 + 4 * R
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    sim.add_half_plane("left", (0.0, 0.0), (1.0, 0.0))
    sim.add_half_plane("right", (width, 0.0), (-1.0, 0.0))
    sim.run_until(0.25)
    v = np.asarray(sim.velocities).reshape(-1, 3, 2).mean(axis=1)
    assert np.sqrt(np.mean(np.sum(v * v, axis=1))) < 1e-3
    # The floor and, through friction, the walls carry the weight (Janssen): all of it.
    weight = sim.node_masses.sum() * 9.81
    assert np.asarray(sim.reactions)[:, 1].sum() == pytest.approx(-weight, rel=0.01)
    # the contacts' reported points lie on the disks' surfaces (between centre and neighbour)
    c = sim.contacts()
    centres_now = np.asarray(sim.positions).reshape(-1, 3, 2).mean(axis=1)
    a = c["element_a"]
    gap = np.linalg.norm(c["point"] - centres_now[a], axis=1)
    assert np.all(np.abs(gap - (R - 0.5 * c["depth"])) < 1e-12)
