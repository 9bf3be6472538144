"""Synthetic beds and tracks for the analysis tests (no engine involved)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from dfem.analysis import Track

LEG = 3.0e-3  # m, the paper's grain leg
RADIUS = 16.15e-3 / 2  # m, the paper's projectile radius
G = 9.81  # m/s^2


def right_triangle(leg=LEG):
    """Right isosceles triangle with its right angle at the origin, (3, 2) metres, counter-clockwise."""
    return np.array([[0.0, 0.0], [leg, 0.0], [0.0, leg]])


def lattice_bed(nx, ny, pitch, tri=None, origin=(0.0, 0.0)):
    """One copy of ``tri`` per node of a square lattice of side ``pitch``: (nx*ny, 3, 2), and lattice indices."""
    tri = right_triangle() if tri is None else np.asarray(tri, dtype=float)
    ij = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), -1).reshape(-1, 2)
    offsets = ij * pitch + np.asarray(origin)
    return tri[None] + offsets[:, None, :], ij


def rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def jittered_bed(nx, ny, seed=0, leg=LEG, cell=1.18, gap=0.03, tilt=0.12):
    """Dense synthetic bed: per lattice cell two right triangles forming a square split along
    its diagonal with a small gap, slightly rotated and shifted. Packing about 0.74.

    Returns (vertices (2*nx*ny, 3, 2) metres, bin_bounds (0, width, 0)).
    """
    rng = np.random.default_rng(seed)
    c = cell * leg
    ij = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"), -1).reshape(-1, 2)
    d = gap * leg / (2 * np.sqrt(2)) * np.array([1.0, 1.0])
    lower = np.array([[0, 0], [leg, 0], [0, leg]]) - d
    upper = np.array([[leg, leg], [0, leg], [leg, 0]]) + d
    pair = np.stack([lower, upper]) - leg / 2
    th = rng.uniform(-tilt, tilt, len(ij))
    rot = np.stack([np.cos(th), -np.sin(th), np.sin(th), np.cos(th)], -1).reshape(-1, 2, 2)
    centre = (ij + 0.5) * c + rng.uniform(-1, 1, (len(ij), 2)) * 0.02 * leg
    v = np.einsum("nij,pkj->npki", rot, pair) + centre[:, None, None, :]
    return v.reshape(-1, 3, 2), (0.0, nx * c, 0.0)


@pytest.fixture
def small_bed():
    """About 400 grains in a 0.085 m x 0.035 m bin."""
    return jittered_bed(24, 10, seed=3)


class TrackBuilder:
    """Piecewise-linear synthetic track: waypoints (t, x, y) with the contact state of each leg.

    Positions are linear between waypoints; velocity is the leg's constant
    velocity (the last sample takes the last leg's velocity unless ``final_velocity``
    is given). Surface: y = 0, so the disk bottom is y - r.
    """

    def __init__(self, radius=RADIUS, dt=2.0e-4):
        self.r = radius
        self.dt = dt
        self.points = []  # (t, x, y)
        self.legs = []  # contact flag of the leg ending at each point

    def start(self, x, y):
        self.points = [(0.0, x, y)]
        self.legs = []
        return self

    def to(self, x, y, duration, contact):
        t0 = self.points[-1][0]
        self.points.append((t0 + duration, x, y))
        self.legs.append(bool(contact))
        return self

    def stay(self, duration, contact=True):
        t, x, y = self.points[-1]
        return self.to(x, y, duration, contact)

    def build(self, final_velocity=None, final_spin=0.0):
        pts = np.array(self.points)
        time, pos, vel, contact = [], [], [], []
        for k in range(len(self.legs)):
            (ta, xa, ya), (tb, xb, yb) = pts[k], pts[k + 1]
            n = max(2, int(round((tb - ta) / self.dt)))
            s = np.arange(n) / n
            time.append(ta + s * (tb - ta))
            pos.append(np.column_stack([xa + s * (xb - xa), ya + s * (yb - ya)]))
            vel.append(np.tile([(xb - xa) / (tb - ta), (yb - ya) / (tb - ta)], (n, 1)))
            contact.append(np.full(n, self.legs[k]))
        # The final waypoint as the last sample.
        time.append([pts[-1, 0]])
        pos.append(pts[-1:, 1:])
        vel.append(vel[-1][-1:] if final_velocity is None else np.array([final_velocity], dtype=float))
        contact.append([self.legs[-1]])
        time, pos, vel = np.concatenate(time), np.concatenate(pos), np.concatenate(vel)
        contact = np.concatenate(contact).astype(bool)
        spin = np.zeros(time.size)
        spin[-1] = final_spin
        return Track(time, pos, vel, spin, contact, np.zeros((time.size, 2)), self.r)


@pytest.fixture
def track_builder():
    return TrackBuilder()


def flat_surface(x):
    """Pre-impact surface of the synthetic tracks: y = 0."""
    return np.zeros_like(np.asarray(x, dtype=float))


@pytest.fixture(scope="session")
def synth():
    """The helpers of this file, for tests (test modules do not import conftest)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        LEG=LEG, RADIUS=RADIUS, G=G,
        right_triangle=right_triangle, lattice_bed=lattice_bed, rotation=rotation, jittered_bed=jittered_bed,
        TrackBuilder=TrackBuilder, flat_surface=flat_surface,
    )


def crater_displacement(centroids, centre, amplitude, width):
    """Smooth displacement pushing grains away from ``centre`` and down, metres."""
    d = centroids - centre
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    fall = amplitude * np.exp(-((dist / width) ** 2))
    return fall * (d / np.maximum(dist, 1e-12) + np.array([0.0, -1.0])) * 0.5


def make_record(label="run", angle=60.0, speed=3.0, bed_label="AA", seed=3, with_fields=True):
    """A synthetic ImpactRecord: a ~480-grain bed, a crater-like displacement,
    a full-stop track into the impact point, stress and contacts at one frame."""
    from dfem.analysis import FieldFrame, ImpactRecord, free_surface_profile, set_voronoi

    v, bounds = jittered_bed(24, 10, seed=seed)
    c = v.mean(axis=1)
    surface = free_surface_profile(v, bounds[0], bounds[1])
    x_i = 0.04
    centre = np.array([x_i, surface(x_i)])
    u = crater_displacement(c, centre, 0.003, 0.008)
    post = v + u[:, None, :]
    r = RADIUS
    y0 = float(surface(x_i))
    b = TrackBuilder(radius=r)
    b.start(x_i - 6 * r, y0 + 4 * r).to(x_i, y0 + r, 0.01, False)
    b.to(x_i + 0.5 * r, y0 + 0.6 * r, 0.01, True).stay(0.04, True)
    track = b.build()
    mass = 2500 * np.pi * r * r
    ke = 0.5 * mass * (track.velocity**2).sum(axis=1)
    fields = ()
    if with_fields:
        rng = np.random.default_rng(seed)
        stress = np.column_stack([-rng.uniform(1e3, 1e6, len(v)), -rng.uniform(1e3, 1e6, len(v)),
                                  rng.uniform(-1e5, 1e5, len(v)), -rng.uniform(1e3, 1e5, len(v))])
        nb = set_voronoi(v, bounds).neighbours
        contacts = {
            "point": 0.5 * (c[nb[:, 0]] + c[nb[:, 1]]),
            "normal": np.tile([0.0, 1.0], (len(nb), 1)),
            "normal_force": rng.uniform(0.0, 10.0, len(nb)),
            "tangential_force": np.zeros(len(nb)),
            "element_a": nb[:, 0],
            "element_b": nb[:, 1],
        }
        fields = (FieldFrame(0.012, v, stress, contacts),)
    return ImpactRecord(
        vertices_pre=v, vertices_post=post, track=track, bin_bounds=bounds, angle_deg=angle, speed=speed,
        gravity=G, grain_modulus=7e9, aim_x=x_i, frames=((0.015, v + 0.5 * u[:, None, :]),),
        energy_time=track.time, kinetic=ke, fields=fields, label=label, bed_label=bed_label,
    )


@pytest.fixture(scope="session")
def record():
    return make_record()


@pytest.fixture(scope="session")
def record_factory():
    return make_record
