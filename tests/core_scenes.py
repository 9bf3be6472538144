"""Small scenes for the tests of :mod:`dfem._core`, built from plain numpy arrays.

Materials are the reference study's Table 1 (``paper/000_3743a84830ca5f75.txt``):
grains 2600 kg/m³, 7 GPa, ν = 0.2; disk projectile 2500 kg/m³, 4.5 GPa, ν = 0.2.
Grains are right triangles with legs of 3 mm; the disk has a diameter of
16.15 mm. SI units throughout, y up, thickness 1 m (forces per metre).

Importable from the test modules as ``core_scenes`` (pytest puts ``tests/`` on
``sys.path``); a ``conftest.py`` is deliberately not used.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import dfem._core as core

# Table 1 of the reference study: (density kg/m³, Young's modulus Pa, Poisson's ratio).
GRAIN_MATERIAL = (2600.0, 7.0e9, 0.2)
DISK_MATERIAL = (2500.0, 4.5e9, 0.2)
MATERIALS = np.array([GRAIN_MATERIAL, DISK_MATERIAL])
GRAIN = 0  # material index of the grains
DISK = 1  # material index of the disk

LEG = 3.0e-3  # grain leg, m
DISK_RADIUS = 16.15e-3 / 2.0  # projectile radius, m
G = 9.81  # m/s², the engine's default gravity is (0, -G)


def right_triangle(corner, leg=LEG, angle=0.0):
    """Counter-clockwise right triangle (3, 2) m: legs along the rotated x and y axes."""
    c, s = np.cos(angle), np.sin(angle)
    local = np.array([[0.0, 0.0], [leg, 0.0], [0.0, leg]])
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(corner, dtype=float) + local @ rot.T


def upper_triangle(corner, leg=LEG):
    """The other half of the square [x, x+leg] x [y, y+leg], counter-clockwise (3, 2) m."""
    x, y = corner
    return np.array([[x + leg, y], [x + leg, y + leg], [x, y + leg]])


@dataclass
class Scene:
    """Accumulates bodies (one triangle per grain, quads for the disk) as arrays."""

    nodes: list = field(default_factory=list)
    triangles: list = field(default_factory=list)
    triangle_body: list = field(default_factory=list)
    quads: list = field(default_factory=list)
    quad_body: list = field(default_factory=list)
    body_material: list = field(default_factory=list)
    body_rigid: list = field(default_factory=list)

    @property
    def n_bodies(self) -> int:
        return len(self.body_material)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    def grain(self, vertices, rigid=False) -> int:
        """Adds one triangle grain (material 0) with vertices (3, 2) m; returns its body."""
        base = len(self.nodes)
        self.nodes.extend(np.asarray(vertices, dtype=float).tolist())
        body = self.n_bodies
        self.triangles.append([base, base + 1, base + 2])
        self.triangle_body.append(body)
        self.body_material.append(GRAIN)
        self.body_rigid.append(rigid)
        return body

    def disk(self, centre, radius=DISK_RADIUS, rigid=False) -> int:
        """Adds the 32-quad disk (material 1) from ``disk_mesh``; returns its body."""
        nodes, quads = core.disk_mesh(tuple(centre), radius)
        base = len(self.nodes)
        self.nodes.extend(nodes.tolist())
        body = self.n_bodies
        self.quads.extend((quads + base).tolist())
        self.quad_body.extend([body] * len(quads))
        self.body_material.append(DISK)
        self.body_rigid.append(rigid)
        return body

    def arrays(self) -> dict:
        """Keyword arguments of ``Simulation`` (without config)."""
        kw = dict(
            nodes=np.array(self.nodes, dtype=float).reshape(-1, 2),
            materials=MATERIALS.copy(),
            body_material=np.array(self.body_material, dtype=np.int64),
            body_rigid=np.array(self.body_rigid, dtype=bool),
        )
        if self.triangles:
            kw["triangles"] = np.array(self.triangles, dtype=np.int64)
            kw["triangle_body"] = np.array(self.triangle_body, dtype=np.int64)
        if self.quads:
            kw["quads"] = np.array(self.quads, dtype=np.int64)
            kw["quad_body"] = np.array(self.quad_body, dtype=np.int64)
        return kw

    def build(self, config=None, **overrides) -> core.Simulation:
        kw = self.arrays()
        kw.update(overrides)
        return core.Simulation(**kw, config=config)


def one_grain(height=1.0e-3, angle=0.0) -> Scene:
    """A single grain with its right-angle corner at (0, height)."""
    s = Scene()
    s.grain(right_triangle((0.0, height), angle=angle))
    return s


def grain_on_floor(config=None, gap=0.0, friction=None, restitution=None) -> core.Simulation:
    """One grain, long side up, resting on a floor at y = 0 (its base ``gap`` m above)."""
    sim = one_grain(height=gap).build(config)
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0), friction=friction, restitution=restitution)
    return sim


def pile(columns=4, layers=3, gap=2.0e-5) -> Scene:
    """Square cells of two grains each (the lower-left and upper-right halves),
    ``columns`` wide and ``layers`` high, separated by ``gap`` m, above y = gap.

    Under gravity the diagonal contacts are inclined at 45°, so with friction the
    tangential springs carry load.
    """
    s = Scene()
    pitch = LEG + 2.0 * gap
    for j in range(layers):
        for i in range(columns):
            x, y = gap + i * pitch, gap + j * pitch
            s.grain(right_triangle((x, y)))
            # The upper half sits on the diagonal, shifted by the gap along its normal.
            s.grain(upper_triangle((x + gap, y + gap)))
    return s


def bin_width(columns, gap=2.0e-5) -> float:
    """Inner width of the bin around ``pile(columns, ...)``, m."""
    return columns * (LEG + 2.0 * gap) + gap


def add_bin(sim, width, friction=None):
    """Floor at y = 0 and side walls at x = 0 and x = width (half-planes)."""
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0), friction=friction)
    sim.add_half_plane("left_wall", (0.0, 0.0), (1.0, 0.0), friction=friction)
    sim.add_half_plane("right_wall", (width, 0.0), (-1.0, 0.0), friction=friction)


def pile_sim(columns=4, layers=3, config=None, with_disk=False) -> core.Simulation:
    """The pile in its bin; ``with_disk`` appends the projectile well above it."""
    s = pile(columns, layers)
    if with_disk:
        top = layers * (LEG + 4.0e-5)
        s.disk((bin_width(columns) / 2.0, top + 3.0 * DISK_RADIUS))
    sim = s.build(config)
    add_bin(sim, bin_width(columns))
    return sim


# ----- theory used by several tests ------------------------------------------


def dilatational_wave_speed(density, youngs_modulus, poisson_ratio):
    """Plane-strain P-wave speed c_d = sqrt(E (1-ν) / ((1+ν)(1-2ν) ρ)), m/s."""
    e, nu = youngs_modulus, poisson_ratio
    return np.sqrt(e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu) * density))


def grain_mass(leg=LEG, thickness=1.0):
    """Mass of one right-triangle grain, ρ t leg² / 2, kg."""
    return GRAIN_MATERIAL[0] * thickness * leg * leg / 2.0


def polygon_area(p):
    """Signed area of a polygon (k, 2) m (shoelace), m²; > 0 when counter-clockwise."""
    x, y = p[:, 0], p[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def polygon_polar_moment(p, about):
    """∫ |r - about|² dA over a counter-clockwise polygon (k, 2), m⁴ (Green's theorem)."""
    q = np.asarray(p, dtype=float) - np.asarray(about, dtype=float)
    a, b = q, np.roll(q, -1, axis=0)
    cross = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    return np.sum(cross * (np.sum(a * a, 1) + np.sum(a * b, 1) + np.sum(b * b, 1))) / 12.0
