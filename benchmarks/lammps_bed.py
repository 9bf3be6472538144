"""A 2D LAMMPS GRANULAR bed of disks in a bin, the set-up shared by
benchmarks/vs_lammps.py and benchmarks/appendix_i_lammps.py (and tested by
tests/test_vs_lammps.py).

The model (SI units, LAMMPS ``units si``):

- ``dimension 2``, ``atom_style sphere``, ``fix enforce2d``: spheres whose centres
  stay in the plane z = 0. Masses and moments of inertia are those of spheres
  (LAMMPS' ``set density``: m = 4/3 pi r^3 rho, I = 2/5 m r^2), the consistent
  partner of the 3D Hertz force below: a monolayer of spheres, not cylinders.
- ``pair_style granular`` with ``hertz/material E e nu tangential mindlin NULL 1.0 mu
  damping coeff_restitution``: Hertz normal force F = 4/3 E* sqrt(R* d) d, a damping
  set so that a binary collision restitutes ``e``, Mindlin tangential spring
  (k_t = 8 G* a) with history, capped by Coulomb friction ``mu``. Grain (type 1) and
  projectile (type 2) pairs mix by LAMMPS' own rules (1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2).
- the box: fixed in x, shrink-wrapped above (``boundary f fm p``: ejected grains are kept),
  periodic in the unused z.
- the bin: a floor (``fix wall/gran ... yplane 0 NULL``) and two side walls
  (``xplane 0 width``), same contact law with the walls' friction and restitution.
- gravity ``fix gravity g vector 0 -1 0``, velocity Verlet ``fix nve/sphere``
  (``inertia="disc"``: ``fix nve/sphere disc``, rotational inertia m r^2 / 2 as dfem's
  disks have, instead of the sphere's 2/5; the masses stay the spheres'),
  neighbour lists with a skin of 0.3 grain diameters, rebuilt when needed.
- the step: ``rayleigh_fraction`` (default 0.2) of the Rayleigh time of a grain,
  T_R = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), the usual DEM choice for Hertz
  contacts; :func:`hertz_contact_time` gives the number of steps in a collision.

A bed is poured from a jittered square lattice (spacing 1.15 d, random speeds of
0.05 m/s) and settled under gravity with no other damping than the contacts'
until the rms grain speed is below ``rest_speed`` (default 1e-3 m/s, about
0.7 % of sqrt(g d)) after the fall time (:meth:`LammpsBed.settle`).
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

INSTALL_HINT = "pip install '.[lammps]'   (LAMMPS with its GRANULAR package: the lammps[mpi] wheel, with MPICH)"
PACKING_2D = 0.82  # packing fraction of a poured bed of equal disks (random close packing in 2D is ~0.82-0.84)
SKIN_FRACTION = 0.3  # neighbour skin in grain diameters
GRAIN, PROJECTILE = 1, 2  # LAMMPS atom types


@dataclass(frozen=True)
class Material:
    density: float  # kg/m^3
    youngs_modulus: float  # Pa
    poisson_ratio: float


# ---------------------------------------------------------------- geometry (no LAMMPS needed)

def triangle_area(leg: float) -> float:
    """Area (m^2) of the right isosceles triangle with legs `leg` (m): dfem's grain."""
    return 0.5 * leg * leg


def equal_area_diameter(area: float) -> float:
    """Diameter (m) of the disk of area `area` (m^2)."""
    return 2.0 * math.sqrt(area / math.pi)


def grain_count(width: float, depth: float, diameter: float, packing: float = PACKING_2D) -> int:
    """The number of disks of `diameter` that fill a `width` x `depth` bin (m) at area fraction `packing`."""
    return int(round(packing * width * depth / (0.25 * math.pi * diameter * diameter)))


def surface_profile(x: np.ndarray, y: np.ndarray, radius: np.ndarray, width: float, column: float = 2e-3) -> tuple[np.ndarray, np.ndarray]:
    """(centres (k,), tops (k,)) in m: the highest point of any disk over each column of
    width `column` across [0, width] (0 where no disk reaches the column: the floor).

    A disk of centre (x, y) and radius r reaches over [a, b] to y + sqrt(r^2 - dx^2), dx the
    distance from x to the nearest point of [a, b] (0 when x is inside)."""
    x, y, r = (np.asarray(v, dtype=float).ravel() for v in (x, y, radius))
    r = np.broadcast_to(r, x.shape)
    k = max(1, int(round(width / column)))
    edges = np.linspace(0.0, width, k + 1)
    a, b = edges[:-1, None], edges[1:, None]
    dx = np.maximum(np.maximum(a - x[None, :], x[None, :] - b), 0.0)
    h = np.where(dx < r[None, :], y[None, :] + np.sqrt(np.maximum(r[None, :] ** 2 - dx * dx, 0.0)), -np.inf)
    top = h.max(axis=1) if x.size else np.full(k, -np.inf)
    return 0.5 * (edges[:-1] + edges[1:]), np.where(np.isfinite(top), top, 0.0)


def lattice_pour(n: int, width: float, d: float, rng: np.random.Generator, *, spacing: float = 1.15,
                 speed: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The pour of both Appendix I halves: the centres (n, 2) m of grains `d` (m) across on a square
    lattice of `spacing` d from the floor up, jittered within the room it leaves, and random
    velocities (n, 2) of `speed` m/s (two draws of `rng`, in that order)."""
    s = spacing * d
    nx = int((width - d) // s) + 1
    ny = -(-n // nx)
    x0 = 0.5 * (width - (nx - 1) * s)
    gx, gy = np.meshgrid(x0 + s * np.arange(nx), 0.5 * s + s * np.arange(ny))
    xy = np.column_stack([gx.ravel(), gy.ravel()])[:n]
    xy += rng.uniform(-0.5, 0.5, xy.shape) * (s - d) * 0.9
    ang = rng.uniform(0.0, 2 * math.pi, n)
    return xy, speed * np.column_stack([np.cos(ang), np.sin(ang)])


def settle_loop(advance, rms_speed, clock, *, top: float, gravity: float, rest_speed: float,
                min_time: float | None = None, max_time: float = 2.0, log=None) -> dict:
    """The settle rule of both Appendix I halves: `advance()` (one chunk; returns its wall time,
    s) until `rms_speed()` (m/s) is below `rest_speed` after `min_time` (default: the time to fall
    from `top`, sqrt(2 top / g), plus 0.05 s) or `clock()` has run `max_time` s.
    Returns {time_s, wall_s, rms_speed_m_s, at_rest, rest_speed_m_s, history [(t, rms)]}."""
    if min_time is None:
        min_time = math.sqrt(2.0 * max(top, 1e-3) / max(gravity, 1e-9)) + 0.05
    t_start, wall, history = clock(), 0.0, []
    while True:
        wall += advance()
        rms = rms_speed()
        t = clock() - t_start
        history.append((t, rms))
        if log and len(history) % 25 == 0:
            log(f"  settle t = {t:.3f} s  rms speed {rms:.2e} m/s  ({wall:.0f} s wall)")
        if (t >= min_time and rms < rest_speed) or t >= max_time:
            break
    return {"time_s": t, "wall_s": wall, "rms_speed_m_s": rms, "at_rest": rms < rest_speed,
            "rest_speed_m_s": rest_speed, "history": history}


def disk_touch_height(centres: np.ndarray, radii: np.ndarray, x: float, radius: float) -> float:
    """The lowest centre height (m) of a disk of `radius` above x that clears disks at `centres`
    (n, 2) of `radii` (n,), m (`radius` if none is within reach)."""
    c, r = np.asarray(centres, float).reshape(-1, 2), np.broadcast_to(np.asarray(radii, float), len(centres))
    reach = radius + r
    dx = np.abs(c[:, 0] - x)
    near = dx < reach
    return float(np.max(c[near, 1] + np.sqrt(reach[near] ** 2 - dx[near] ** 2))) if near.any() else radius


def rayleigh_time(radius: float, m: Material) -> float:
    """Rayleigh-wave crossing time (s) of a sphere: pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    shear = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio))
    return math.pi * radius * math.sqrt(m.density / shear) / (0.1631 * m.poisson_ratio + 0.8766)


def effective_modulus(a: Material, b: Material) -> float:
    """E* (Pa) of a Hertz contact between materials a and b."""
    return 1.0 / ((1.0 - a.poisson_ratio ** 2) / a.youngs_modulus + (1.0 - b.poisson_ratio ** 2) / b.youngs_modulus)


def sphere_mass(diameter: float, density: float) -> float:
    return math.pi / 6.0 * diameter ** 3 * density


def hertz_contact_time(d1: float, m1: Material, d2: float, m2: Material, speed: float) -> float:
    """Duration (s) of an elastic Hertz collision of two spheres (diameters d1, d2) approaching at `speed`:
    2.87 (m*^2 / (R* E*^2 v))^(1/5)."""
    ms = 1.0 / (1.0 / sphere_mass(d1, m1.density) + 1.0 / sphere_mass(d2, m2.density))
    rs = 1.0 / (2.0 / d1 + 2.0 / d2)
    es = effective_modulus(m1, m2)
    return 2.87 * (ms * ms / (rs * es * es * speed)) ** 0.2


# ---------------------------------------------------------------- LAMMPS

def lammps_class():
    """``lammps.lammps``, its shared library made loadable; ImportError with :data:`INSTALL_HINT` without it.

    The wheel's liblammps.so links libmpi.so.12 from the ``mpich`` wheel, which installs it in
    ``<prefix>/lib``, off the loader's path: it is loaded here first (RTLD_GLOBAL)."""
    try:
        import lammps
    except ImportError as e:
        raise ImportError(f"the python module 'lammps' is not installed: {INSTALL_HINT}") from e
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix, sys.exec_prefix)):
        lib = os.path.join(prefix, "lib", "libmpi.so.12")
        if os.path.exists(lib):
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            break
    return lammps.lammps


def lammps_version() -> str:
    import importlib.metadata as md

    try:
        return md.version("lammps")
    except md.PackageNotFoundError:
        return "unknown"


def contact_law(m: Material, restitution: float, friction: float) -> str:
    """The pair_coeff / wall/gran model string of material `m`."""
    return (f"hertz/material {m.youngs_modulus:.9g} {restitution:.9g} {m.poisson_ratio:.9g} "
            f"tangential mindlin NULL 1.0 {friction:.9g} damping coeff_restitution")


class LammpsBed:
    """One LAMMPS instance: a bin of width `width` (m), a floor at y = 0 and walls at x = 0 and x = width,
    holding grains (type 1) and at most one projectile (type 2); see the module doc for the model."""

    def __init__(self, width: float, grain_diameter: float, grain: Material, *, friction: float, restitution: float,
                 wall_friction: float | None = None, wall_restitution: float | None = None,
                 projectile: Material | None = None, gravity: float = 9.81, height: float | None = None,
                 dt: float | None = None, rayleigh_fraction: float = 0.2, walls: bool = True, inertia: str = "sphere"):
        if inertia not in ("sphere", "disc"):
            raise ValueError(f"inertia is {inertia!r}: allowed are 'sphere' (I = 2/5 m r^2) and 'disc' (I = 1/2 m r^2)")
        self.width, self.d, self.grain = width, grain_diameter, grain
        self.inertia_factor = 0.5 if inertia == "disc" else 0.4  # I / (m r^2)
        self.friction, self.restitution = friction, restitution
        self.wall_friction = friction if wall_friction is None else wall_friction
        self.wall_restitution = restitution if wall_restitution is None else wall_restitution
        self.projectile_material = projectile or grain
        self.gravity = gravity
        self.height = height if height is not None else max(width, 0.3)
        self.dt = dt if dt is not None else rayleigh_fraction * rayleigh_time(0.5 * grain_diameter, grain)
        self.lmp = lammps_class()(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        m = 2.0 * grain_diameter  # room outside the walls
        c = self.lmp.command
        for line in [
            "units si", "dimension 2", "atom_style sphere", "atom_modify map array", "boundary f fm p",
            "comm_modify vel yes",
            f"region box block {-m:.9g} {width + m:.9g} {-m:.9g} {self.height:.9g} {-0.5 * grain_diameter:.9g} {0.5 * grain_diameter:.9g} units box",
            "create_box 2 box",
            f"neighbor {SKIN_FRACTION * grain_diameter:.9g} bin", "neigh_modify delay 0 every 1 check yes",
            "pair_style granular",
            f"pair_coeff {GRAIN} {GRAIN} {contact_law(grain, restitution, friction)}",
            f"pair_coeff {PROJECTILE} {PROJECTILE} {contact_law(self.projectile_material, restitution, friction)}",
            f"fix grav all gravity {gravity:.9g} vector 0 -1 0",
            "fix integrate all nve/sphere" + (" disc" if inertia == "disc" else ""),
        ]:
            c(line)
        if walls:
            wl = contact_law(grain, self.wall_restitution, self.wall_friction)
            c(f"fix floor all wall/gran granular {wl} yplane 0.0 NULL")
            c(f"fix sides all wall/gran granular {wl} xplane 0.0 {width:.9g}")
        c("fix twod all enforce2d")  # last: it zeroes the z components the other fixes leave
        c(f"timestep {self.dt:.9g}")
        c("thermo 0")
        self.steps = 0  # steps run in this instance
        self.projectile_id: int | None = None

    # -- atoms
    def add_atoms(self, xy: np.ndarray, diameter: float, density: float, atom_type: int = GRAIN,
                  velocity: np.ndarray | None = None) -> np.ndarray:
        """Creates disks at `xy` (n, 2) m; returns their ids."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        start = int(self.ids().max()) if self.natoms else 0
        ids = np.arange(start + 1, start + 1 + len(xy))
        v = np.zeros((len(xy), 3)) if velocity is None else np.column_stack([np.atleast_2d(velocity), np.zeros(len(xy))])
        x3 = np.column_stack([xy, np.zeros(len(xy))])
        self.lmp.create_atoms(len(xy), ids.tolist(), [atom_type] * len(xy), x3.ravel().tolist(), v.ravel().tolist())
        lo, hi = int(ids[0]), int(ids[-1])
        self.lmp.command(f"group new id {lo}:{hi}")
        self.lmp.command(f"set group new diameter {diameter:.9g}")
        self.lmp.command(f"set group new density {density:.9g}")
        self.lmp.command("group new delete")
        return ids

    @property
    def natoms(self) -> int:
        return int(self.lmp.get_natoms())

    def ids(self) -> np.ndarray:
        return np.array(self.lmp.numpy.extract_atom("id")[: self.natoms], dtype=np.int64)

    def arrays(self) -> dict:
        """Copies of the per-atom arrays, ordered by atom id: id, type, x (n, 2), v (n, 2), omega_z, radius, mass."""
        n = self.natoms
        ex = self.lmp.numpy.extract_atom
        ids = np.array(ex("id")[:n], dtype=np.int64)
        o = np.argsort(ids)
        return {"id": ids[o], "type": np.array(ex("type")[:n])[o], "x": np.array(ex("x")[:n, :2])[o],
                "v": np.array(ex("v")[:n, :2])[o], "omega": np.array(ex("omega")[:n, 2])[o],
                "radius": np.array(ex("radius")[:n])[o], "mass": np.array(ex("rmass")[:n])[o]}

    def run(self, steps: int) -> float:
        """Runs `steps` steps; returns the wall time (s) of the LAMMPS run command."""
        t0 = time.perf_counter()
        self.lmp.command(f"run {int(steps)}")
        self.steps += int(steps)
        return time.perf_counter() - t0

    @property
    def time(self) -> float:
        return self.steps * self.dt

    # -- a bed
    def pour(self, n: int, density: float, *, seed: int = 1, spacing: float = 1.15, speed: float = 0.05) -> None:
        """`n` grains poured by :func:`lattice_pour`."""
        xy, v = lattice_pour(n, self.width, self.d, np.random.default_rng(seed), spacing=spacing, speed=speed)
        if xy[:, 1].max() + self.d > self.height:
            raise ValueError(f"{n} grains do not fit under the box top {self.height} m")
        self.add_atoms(xy, self.d, density, GRAIN, v)

    def grain_rms_speed(self) -> float:
        a = self.arrays()
        v = a["v"][a["type"] == GRAIN]
        return float(math.sqrt(np.mean(np.sum(v * v, axis=1)))) if len(v) else 0.0

    def settle(self, *, rest_speed: float = 1e-3, chunk_time: float = 2e-3, min_time: float | None = None,
               max_time: float = 2.0, log=None) -> dict:
        """Runs until the grains' rms speed is below `rest_speed` (m/s), checked every `chunk_time` s
        after `min_time` (default: the time to fall the bed's height, sqrt(2 h / g), plus 0.05 s), or
        `max_time`. Returns {time_s, steps, wall_s, rms_speed_m_s, at_rest, history [(t, rms)]}."""
        a = self.arrays()
        top = float(np.max(a["x"][:, 1])) if len(a["x"]) else 0.0
        chunk = max(1, int(round(chunk_time / self.dt)))
        steps0 = self.steps
        out = settle_loop(lambda: self.run(chunk), self.grain_rms_speed, lambda: self.time, top=top, gravity=self.gravity,
                          rest_speed=rest_speed, min_time=min_time, max_time=max_time, log=log)
        return out | {"steps": self.steps - steps0}

    def profile(self, column: float = 2e-3, grains_only: bool = True, max_speed: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
        """The surface: max grain top per `column` across the bin (see :func:`surface_profile`), of the
        grains slower than `max_speed` (m/s; a grain in flight is no part of the surface)."""
        a = self.arrays()
        k = a["type"] == GRAIN if grains_only else np.ones(len(a["id"]), bool)
        k &= np.hypot(*a["v"].T) < max_speed
        return surface_profile(a["x"][k, 0], a["x"][k, 1], a["radius"][k], self.width, column)

    def touch_height(self, x: float, radius: float) -> float:
        """The lowest centre height (m) of a disk of `radius` above x that clears every grain."""
        a = self.arrays()
        g = a["type"] == GRAIN
        return disk_touch_height(a["x"][g], a["radius"][g], x, radius)

    def add_projectile(self, xy: tuple[float, float], velocity: tuple[float, float], diameter: float, density: float) -> int:
        pid = int(self.add_atoms(np.array([xy]), diameter, density, PROJECTILE, np.array([velocity]))[0])
        self.projectile_id = pid
        return pid

    def projectile_state(self) -> dict:
        """Centre (2,), velocity (2,), spin, mass, radius of the projectile, and whether it touches a grain."""
        a = self.arrays()
        i = int(np.flatnonzero(a["id"] == self.projectile_id)[0])
        g = a["type"] == GRAIN
        gap = np.hypot(*(a["x"][g] - a["x"][i]).T) - (a["radius"][g] + a["radius"][i])
        return {"x": a["x"][i], "v": a["v"][i], "omega": float(a["omega"][i]), "mass": float(a["mass"][i]),
                "radius": float(a["radius"][i]), "touching": bool(gap.size and gap.min() < 0.0)}

    def close(self) -> None:
        self.lmp.close()
