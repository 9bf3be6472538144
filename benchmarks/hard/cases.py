"""The hard cases: scenes at and beyond the edge of what the engine is built for.

Every case returns a :class:`Result` holding the same witnesses (no non-finite
value, no inverted element, the worst energy-balance error, the deepest
overlap as a share of the grain size, no grain through a wall) and its own
physical outcome, derived from theory (momentum, energy, statics, a ballistic
flight, a bit-for-bit restart), or the named error where that is the right
outcome. Nothing here is a number copied from a run.

Two kinds of scene:

- engine scenes of a few grains built from arrays (``tests/core_scenes.py``):
  corners meeting at high speed, a tower on corners, slivers, a pile at 0.99
  of the critical step;
- impacts into the settled ``small`` bed that ships with the package (about
  1,500 grains), at speeds, angles, densities, frictions, moduli, steps and
  gravities beyond the study's.

``benchmarks/hard/run_hard.py`` runs them all and writes the table;
``tests/test_hard_cases.py`` runs the fast ones. SI units throughout.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

import core_scenes as cs  # noqa: E402

from dfem import _core  # noqa: E402
from dfem.bed import surface_height, surface_profile  # noqa: E402
from dfem.impact import impact_model  # noqa: E402
from dfem.io import open_run  # noqa: E402
from dfem.projectile import launch  # noqa: E402
from dfem.scene import from_dict, from_toml  # noqa: E402
from dfem.simulation import make_simulation  # noqa: E402

SHIPPED = ROOT / "python" / "dfem" / "data" / "small_bed.h5"
GRAIN_SIZE = cs.LEG  #: m, the grain's leg: the length overlaps are measured against
BALANCE_LIMIT = 0.01  #: largest energy-balance error allowed, share of the run's energy scale
OVERLAP_LIMIT = 0.05  #: deepest overlap allowed, share of the grain size
G = 9.81  #: m/s²


@dataclass
class Result:
    """What a case did, and whether that is right."""

    name: str
    kind: str  #: "engine" (a few grains) or "bed" (the shipped small bed)
    outcome: str = "completed"  #: "completed", or the engine's error kind
    expected_error: str | None = None  #: the named error that is the right outcome, if any
    balance: float = 0.0  #: worst |balance error| / energy scale over the run
    overlap: float = 0.0  #: deepest overlap of the run / grain size
    finite: bool = True  #: every position and velocity finite at the end
    inverted: bool = False  #: an element with non-positive area at the end
    inside: bool | None = True  #: no grain through a wall or the floor; over an open wall is ejecta (None: no bin)
    sensible: bool = True  #: the case's own physical check
    checks: list[str] = field(default_factory=list)  #: what the physical check found
    steps: int = 0
    simulated_s: float = 0.0
    wall_s: float = 0.0

    @property
    def failures(self) -> list[str]:
        """Every witness that failed (empty: the case passes)."""
        if self.outcome != "completed":
            if self.expected_error and self.outcome == self.expected_error:
                return []
            return [f"stopped with {self.outcome}" + (f" (expected {self.expected_error})" if self.expected_error else "")]
        out = []
        if self.expected_error:
            out.append(f"completed, expected {self.expected_error}")
        if not self.finite:
            out.append("non-finite values")
        if self.inverted:
            out.append("inverted element")
        if not self.balance < BALANCE_LIMIT:
            out.append(f"balance {self.balance:.2%} >= {BALANCE_LIMIT:.0%}")
        if not self.overlap < OVERLAP_LIMIT:
            out.append(f"overlap {self.overlap:.2%} of a grain >= {OVERLAP_LIMIT:.0%}")
        if self.inside is False:
            out.append("a grain left the bin")
        if not self.sensible:
            out.append("outcome: " + "; ".join(c for c in self.checks if c.startswith("FAIL")))
        return out

    @property
    def verdict(self) -> str:
        """"pass" or "FAIL"."""
        return "pass" if not self.failures else "FAIL"

    def as_dict(self) -> dict:
        """The result as plain data, with its verdict and failures."""
        d = asdict(self)
        d.update(verdict=self.verdict, failures=self.failures)
        return d


class Check:
    """Collects named physical checks into a result."""

    def __init__(self, result: Result):
        self.r = result

    def __call__(self, ok: bool, text: str) -> None:
        self.r.checks.append(("ok: " if ok else "FAIL: ") + text)
        self.r.sensible &= bool(ok)


# ----- witnesses -----------------------------------------------------------

def element_areas(x: np.ndarray, triangles: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Signed areas (m²) of every triangle and quad at positions `x` (n, 2)."""
    out = []
    for conn in (triangles, quads):
        if len(conn):
            p = x[np.asarray(conn)]
            xs, ys = p[..., 0], p[..., 1]
            out.append(0.5 * np.sum(xs * np.roll(ys, -1, axis=1) - np.roll(xs, -1, axis=1) * ys, axis=1))
    return np.concatenate(out) if out else np.zeros(0)


class Runner:
    """Steps a simulation in chunks and keeps the witnesses."""

    def __init__(self, sim, result: Result, triangles, quads, box=None, wall_top: float = math.inf):
        self.sim, self.r = sim, result
        self.tris, self.quads = np.asarray(triangles, dtype=np.int64).reshape(-1, 3), np.asarray(quads, dtype=np.int64).reshape(-1, 4)
        self.box = box  # (x_min, x_max, y_floor) of the bin, m, or None
        self.wall_top = wall_top  # m: a grain may leave the bin over its walls, never through them
        self.through_wall = 0  # grains that crossed a wall's line below its top
        self.over_wall = 0  # grains that left over a wall
        self.centroids = self._centroids()
        self.failed = False
        self.clock = time.perf_counter()

    def _centroids(self) -> np.ndarray | None:
        if self.box is None or not len(self.tris):
            return None
        return self.sim.positions[self.tris].mean(axis=1)

    def _crossings(self) -> None:
        """Counts the grains that left the bin's width since the last chunk, and whether
        their centroid's straight path crossed the wall's line below the wall top."""
        before, now = self.centroids, self._centroids()
        if before is None or not np.isfinite(now).all():
            return
        x0, x1, _ = self.box
        for wall, outside in ((x0, lambda x: x < x0), (x1, lambda x: x > x1)):
            left = outside(now[:, 0]) & ~outside(before[:, 0])
            for i in np.flatnonzero(left):
                (xa, ya), (xb, yb) = before[i], now[i]
                y = ya + (yb - ya) * (wall - xa) / (xb - xa)
                if y < self.wall_top:
                    self.through_wall += 1
                else:
                    self.over_wall += 1
        self.centroids = now

    def run(self, until: float, chunk_time: float = 1e-4, each: Callable | None = None) -> bool:
        """Runs to time `until` (s); calls `each(sim)` after every chunk; False on a failure."""
        sim = self.sim
        while not self.failed and sim.time < until:
            n = max(1, min(round(chunk_time / sim.dt), math.ceil((until - sim.time) / sim.dt)))
            try:
                sim.step(n, every=n)
            except _core.SimulationError as e:
                self.r.outcome = e.kind
                self.r.checks.append(f"error: {e}")
                self.failed = True
            self._read()
            if each is not None and not self.failed:
                each(sim)
        return not self.failed

    def _read(self) -> None:
        sim = self.sim
        self._crossings()
        h = sim.energy_history(clear=True)["balance_relative"]
        if len(h):
            self.r.balance = max(self.r.balance, float(np.nanmax(h)) if np.isfinite(h).all() else math.inf)
        self.r.balance = max(self.r.balance, float(sim.energies["balance_relative"]))
        self.r.overlap = max(self.r.overlap, float(sim.stats["max_depth_run"]) / GRAIN_SIZE)

    def finish(self) -> Result:
        sim, r = self.sim, self.r
        x, v = sim.positions, sim.velocities
        r.finite = bool(np.isfinite(x).all() and np.isfinite(v).all())
        if r.finite:
            r.inverted = bool((element_areas(x, self.tris, self.quads) <= 0).any())
        if self.box is None:
            r.inside = None
        elif r.finite and len(self.tris):
            tol = OVERLAP_LIMIT * GRAIN_SIZE
            x0, x1, y0 = self.box
            g = x[self.tris]  # (grains, 3, 2)
            within = ((g[..., 0] >= x0 - tol) & (g[..., 0] <= x1 + tol)).all(axis=1)
            # Inside: no grain through a wall, none below the floor; a grain that flew
            # over a wall (an open bin) has left, as ejecta do.
            r.inside = self.through_wall == 0 and bool((g[within][..., 1] >= y0 - tol).all())
            if not math.isinf(self.wall_top):
                r.checks.append(f"info: {self.over_wall} grains left over the walls, {self.through_wall} through them")
        else:
            r.inside = False
        r.steps, r.simulated_s = int(sim.step_count), float(sim.time)
        r.wall_s = time.perf_counter() - self.clock
        return r


# ----- engine scenes -------------------------------------------------------

ELASTIC = {"gravity": False, "friction": False, "contact_damping": False, "bulk_viscosity": False}


def wedge(apex, direction, half_base, length=GRAIN_SIZE) -> np.ndarray:
    """Isosceles grain (3, 2) m, counter-clockwise, apex at `apex` pointing along unit `direction`."""
    a, d = np.asarray(apex, dtype=float), np.asarray(direction, dtype=float)
    n = np.array([-d[1], d[0]])
    back = a - length * d
    return np.array([back - half_base * n, a, back + half_base * n])


def momentum(sim) -> np.ndarray:
    """Total linear momentum (2,) of every node, kg m/s (per metre of thickness)."""
    return (sim.node_masses[:, None] * sim.velocities).sum(axis=0)


def _collision(name: str, closing: float, target: str, offset: float) -> Result:
    """Two free grains meeting at `closing` m/s, frictionless and undamped: corner on
    corner (`target` "corner") or corner on the middle of a flat face ("edge")."""
    r = Result(name, "engine")
    s = cs.Scene()
    a = s.grain(wedge((0.0, 0.0), (1.0, 0.0), 1.0e-3))
    if target == "corner":
        b = s.grain(wedge((5e-5, offset), (-1.0, 0.0), 1.2e-3))
    else:  # the vertical leg of a right triangle, its middle level with the apex
        b = s.grain(cs.right_triangle((5e-5, offset - 0.5 * GRAIN_SIZE)))
    sim = s.build(ELASTIC, friction=0.0, restitution=1.0)
    sim.set_body_velocity(a, (0.5 * closing, 0.0))
    sim.set_body_velocity(b, (-0.5 * closing, 0.0))
    p0 = momentum(sim)
    k0 = 0.5 * float((sim.node_masses * (sim.velocities**2).sum(axis=1)).sum())
    run = Runner(sim, r, s.triangles, s.quads)
    touched = []
    run.run(2e-4, chunk_time=2e-6, each=lambda sm: touched.append(sm.stats["max_depth_run"] > 0))
    check = Check(r)
    if run.failed:
        return run.finish()
    check(any(touched), "the grains met")
    # Equal and opposite contact forces: momentum to round-off (scale: one grain's momentum).
    scale = sim.body_properties(a)[0] * closing
    dp = float(np.linalg.norm(momentum(sim) - p0))
    check(dp < 1e-9 * scale, f"momentum kept to {dp / scale:.1e} of m v")
    # Frictionless and undamped: they part with the kinetic energy they met with, up to
    # the ledger's own error (the balance, tested apart) and what still rings inside them.
    e = sim.energies
    check(sim.stats["contact_points"] == 0, "they parted")
    k1 = e["kinetic"] + e["strain"]
    check(abs(k1 - k0) < BALANCE_LIMIT * k0, f"kinetic + strain {k1 / k0:.4f} of the kinetic energy at the start")
    return run.finish()


def corner_on_corner_20() -> Result:
    return _collision("corner on corner, 20 m/s closing, aligned", 20.0, "corner", 0.0)


def corner_on_corner_20_offset() -> Result:
    return _collision("corner on corner, 20 m/s closing, 0.3 mm offset", 20.0, "corner", 3e-4)


def corner_on_corner_40() -> Result:
    return _collision("corner on corner, 40 m/s closing, aligned", 40.0, "corner", 0.0)


def edge_on_corner_20() -> Result:
    return _collision("corner on edge, 20 m/s closing", 20.0, "edge", 0.0)


def edge_on_corner_40() -> Result:
    return _collision("corner on edge, 40 m/s closing", 40.0, "edge", 0.0)


def tower_on_corners() -> Result:
    """50 grains, each standing point down on the middle of the flat top of the one
    below, the lowest point down on the floor: an equilibrium, unstable but for round-off."""
    r = Result("tower of 50 grains balanced on corners", "engine")
    n, height, half = 50, GRAIN_SIZE, 0.5 * GRAIN_SIZE
    s = cs.Scene()
    for k in range(n):
        y = k * height
        s.grain([[0.0, y], [half, y + height], [-half, y + height]])
    sim = s.build()
    wall = 0.05
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    sim.add_half_plane("left", (-wall, 0.0), (1.0, 0.0))
    sim.add_half_plane("right", (wall, 0.0), (-1.0, 0.0))
    weight = n * cs.GRAIN_MATERIAL[0] * (half * height) * G
    samples = []
    run = Runner(sim, r, s.triangles, s.quads, box=(-wall, wall, 0.0))
    run.run(0.05, chunk_time=1e-4, each=lambda sm: samples.append((sm.time, sm.reactions[0][1])))
    if not run.failed:
        check = Check(r)
        late = [abs(f) for t, f in samples if t > 0.04]
        mean = float(np.mean(late))
        check(abs(mean - weight) < 0.01 * weight, f"the floor carries {mean / weight:.4f} of the weight")
        sway = float(np.abs(sim.positions[:, 0]).max() - half)
        check(sway < 1e-6, f"it stands: the widest node is {sway:.1e} m beyond the grains' half base")
    return run.finish()


def slivers_beside_grains() -> Result:
    """A floor row of slivers (aspect 20: 3 mm base, 0.15 mm high) between normal grains,
    and a row of normal grains dropped on them from 0.2 mm: they tip over and, within
    0.3 s, come to rest with the floor carrying their weight."""
    r = Result("slivers of aspect 20 beside normal grains", "engine")
    s = cs.Scene()
    pitch, gap = GRAIN_SIZE + 2e-4, 1e-4
    cols = 6
    for i in range(cols):
        x = gap + i * 2 * pitch
        s.grain(cs.right_triangle((x, 0.0)))
        s.grain([[x + pitch, 0.0], [x + pitch + GRAIN_SIZE, 0.0], [x + pitch + 0.5 * GRAIN_SIZE, GRAIN_SIZE / 20.0]])
    width = gap + cols * 2 * pitch
    for i in range(cols):
        x = gap + i * 2 * pitch + 0.5 * pitch
        s.grain(cs.right_triangle((x, GRAIN_SIZE + 2e-4)))
    sim = s.build()
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    sim.add_half_plane("left", (0.0, 0.0), (1.0, 0.0))
    sim.add_half_plane("right", (width, 0.0), (-1.0, 0.0))
    mass = float(sim.node_masses.sum())
    samples = []
    run = Runner(sim, r, s.triangles, s.quads, box=(0.0, width, 0.0))
    run.run(0.3, chunk_time=2e-4, each=lambda sm: samples.append((sm.time, sm.reactions[:, 1].sum())))
    if not run.failed:
        check = Check(r)
        late = [abs(f) for t, f in samples if t > 0.28]
        mean = float(np.mean(late))
        check(abs(mean - mass * G) < 0.01 * mass * G, f"the floor carries {mean / (mass * G):.4f} of the weight")
        rms = float(np.sqrt(np.mean(np.sum(sim.velocities**2, axis=1))))
        check(rms < 1e-3, f"at rest: rms node speed {rms:.1e} m/s")
    return run.finish()


def _pile_at_099(name: str, cfg: dict) -> Result:
    """The 4 x 3 pile under gravity stepped at 0.99 of the critical step: stable, its
    ledger balanced, and its centre of mass never above its start (with energy kept and
    kinetic and elastic energy never negative, it cannot rise)."""
    r = Result(name, "engine")
    critical = cs.pile_sim(4, 3, config=cfg).stable_step["critical"]
    sim = cs.pile_sim(4, 3, config={**cfg, "dt": 0.99 * critical})
    s = cs.pile(4, 3)
    m = sim.node_masses

    def com_y(sm):
        return float((m * sm.positions[:, 1]).sum() / m.sum())

    y0 = com_y(sim)
    highest = [y0]
    run = Runner(sim, r, s.triangles, s.quads, box=(0.0, cs.bin_width(4), 0.0))
    run.run(0.02, chunk_time=2e-5, each=lambda sm: highest.append(com_y(sm)))
    if not run.failed:
        check = Check(r)
        check(abs(sim.dt / critical - 0.99) < 1e-12, f"dt = {sim.dt / critical:.4f} of critical")
        rise = max(highest) - y0
        check(rise <= 0.0, f"the centre of mass rose at most {rise:.1e} m above its start")
    return run.finish()


def pile_at_099_critical() -> Result:
    return _pile_at_099("pile at 0.99 of critical, undamped, frictionless",
                        {"friction": False, "contact_damping": False, "bulk_viscosity": False})


def pile_at_099_critical_damped() -> Result:
    return _pile_at_099("pile at 0.99 of critical, default damping and friction", {})


# ----- impacts into the shipped bed ------------------------------------------

_BED: dict = {}


def shipped_bed() -> dict:
    """The shipped settled small bed: scene, state, model, grain vertices (read once)."""
    if not _BED:
        with open_run(SHIPPED) as b:
            _BED.update(scene=from_toml(b.scene_text), state=b.checkpoint[0], model=b.model, vertices=b.grain_vertices(-1))
    return _BED


@dataclass
class Shot:
    """An impact into the shipped bed, ready to run."""

    sim: object
    model: object
    scene: object
    body: int
    v0: np.ndarray
    surface_y: float
    radius: float
    g: float


def shot(speed: float, angle: float, *, aim: float = 0.07, start_height: float = 0.002, scene: dict | None = None,
         config: dict | None = None, g: float = G, omega: float = 0.0) -> Shot:
    """The 16 mm disk fired at `speed` (m/s), `angle` (deg) into the shipped bed, its
    straight path meeting the surface at `aim` (m), from `start_height` (m) above it."""
    b = shipped_bed()
    given = dict(scene or {})
    # launch_at = "start": the straight path these cases (and their recorded table) were defined with
    given["projectile"] = {"launch_at": "start", **given.get("projectile", {}), "speed": speed, "angle_deg": angle,
                           "aim_x": aim, "start_height": start_height}
    sc = from_dict(given, base=b["scene"])
    sc.bed = b["scene"].bed  # the bed is what it is
    r = 0.5 * sc.projectile.diameter
    surface_y = surface_height(b["vertices"], aim, sc.bed.width)
    _, prof = surface_profile(b["vertices"], sc.bed.width)
    plan = launch(sc, surface_y)
    model = impact_model(b["model"], sc, plan.start, float(np.nanmax(prof)) + sc.bed.wall_margin)
    sim = make_simulation(model, sc, config={"threads": 1, **(config or {})})  # an impact's penalty (raised when fast or soft)
    sim.set_gravity([0.0], [[0.0, -g]])
    sim.load_state(b["state"], allow_extension=True)
    pb = int(model.projectile_body)
    sim.set_body_velocity(pb, plan.velocity, omega)
    return Shot(sim, model, sc, pb, np.array(plan.velocity), surface_y, r, g)


def fire(name: str, sh: Shot, duration: float, extra: Callable | None = None, expected_error: str | None = None) -> Result:
    """Runs `sh` for `duration` s and checks what every impact must do: it touches the
    bed, and the bed only takes energy from the disk (its speed never exceeds the launch
    speed plus what gravity gave; its mechanical energy ends lower)."""
    r = Result(name, "bed", expected_error=expected_error)
    sim = sh.sim
    track = []

    def sample(sm):
        _, _, c = sm.body_properties(sh.body)
        v, w = sm.body_motion(sh.body)
        _, n_grains, _ = sm.body_contact_force(sh.body)
        track.append((sm.time, c[0], c[1], v[0], v[1], w, n_grains > 0))

    sample(sim)
    m = sh.model
    wall_top = float(np.nanmax(m.obstacle_vertices[..., 1]))
    run = Runner(sim, r, m.triangles, m.quads, box=(0.0, float(m.bin_width), 0.0), wall_top=wall_top)
    # a sample at least every 0.25 mm of the disk's travel: a fast disk's dig lasts a tenth of a millisecond
    run.run(duration, chunk_time=min(5e-5, 2.5e-4 / max(float(np.linalg.norm(sh.v0)), 1e-9)), each=sample)
    if run.failed:
        return run.finish()
    tr = np.array(track, dtype=float)
    check = Check(r)
    touching = tr[:, 6] > 0
    check(touching.any(), "the disk touched the bed")
    # Translational, rotational and potential energy of the disk per unit mass: the bed
    # (passive, at rest) can only take from it.
    mass, inertia, _ = sim.body_properties(sh.body)
    v0, y0 = float(np.linalg.norm(sh.v0)), tr[0, 2]
    speed = np.hypot(tr[:, 3], tr[:, 4])
    energy = 0.5 * speed**2 + 0.5 * (inertia / mass) * tr[:, 5] ** 2 + sh.g * (tr[:, 2] - y0)
    e0 = energy[0]
    check(bool((energy <= e0 * (1 + 1e-6)).all()), f"never more energy than at launch (peak {float(energy.max() / e0):.6f} of it)")
    check(energy[-1] < e0, f"the disk's mechanical energy fell to {energy[-1] / e0:.3f} of its launch value")
    depth = sh.surface_y + sh.radius - float(tr[:, 2].min())
    r.checks.append(f"info: deepest disk bottom {depth * 1e3:.2f} mm below the surface; final speed {speed[-1]:.2f} m/s")
    if extra is not None:
        extra(check, tr, sh, depth)
    return run.finish()


def _digs(check, tr, sh, depth):
    check(depth > 0, f"it digs in ({depth * 1e3:.2f} mm below the surface)")


def _deflected(check, tr, sh, depth):
    # An oblique impact may dig in or ricochet (the class is the bed's answer, not the
    # case's); either way the bed can only push: the disk's vertical velocity ends above
    # its launch value, and its bottom never reaches the floor.
    vy0, vy1 = float(sh.v0[1]), float(tr[-1, 4])
    check(vy1 > vy0 + 0.1 * abs(vy0), f"the bed pushed it up (v_y {vy0:.2f} -> {vy1:.2f} m/s)")
    lowest = float(tr[:, 2].min()) - sh.radius
    check(lowest > 0.0, f"it stays above the floor (bottom at {lowest * 1e3:.1f} mm; {depth * 1e3:.2f} mm below the surface)")


def _shallow(check, tr, sh, depth):
    # A graze: the vertical speed is v sin(angle), small; the disk skims, it is not buried.
    check(depth < sh.radius, f"it skims ({depth * 1e3:.2f} mm deep, under a radius)")


def _straight_down(check, tr, sh, depth):
    drift = float(np.abs(tr[:, 1] - tr[0, 1]).max())
    check(drift < sh.radius, f"head-on, it stays under its aim (drift {drift * 1e3:.2f} mm)")
    _digs(check, tr, sh, depth)


def _ballistic(check, tr, sh, depth):
    # Before the first contact the disk flies under gravity alone: v_y(t) = v_y0 - g t.
    free = tr[: int(np.argmax(tr[:, 6] > 0))]
    free = free[free[:, 0] > 0] if len(free) else free
    if len(free) == 0:
        check(False, "no free flight sampled before contact")
        return
    # (The velocity is read at a half step: within g dt of the exact v_y(t).)
    err = float(np.abs(free[:, 4] - (sh.v0[1] - sh.g * free[:, 0])).max())
    tol = 1.01 * sh.g * sh.sim.dt + 1e-9 * np.linalg.norm(sh.v0)
    check(err <= tol, f"free flight follows v_y0 - g t to {err:.1e} m/s (allowed {tol:.1e})")


def impact_case(name, speed, angle, duration, extra=None, expected_error=None, **kw) -> Callable[[], Result]:
    """A case firing :func:`shot` (`speed` m/s, `angle` deg, options `kw`) for `duration` s."""
    def case() -> Result:
        return fire(name, shot(speed, angle, **kw), duration, extra, expected_error)
    case.__name__ = name
    return case


def frictionless_bed() -> Result:
    sh = shot(5.0, 30.0, scene={"materials": {"friction": 0.0, "wall_friction": 0.0}})

    def extra(check, tr, sh, depth):
        e = sh.sim.energies
        check(e["friction_dissipation"] == 0.0, f"no friction, no friction loss ({e['friction_dissipation']:.1e} J)")
    return fire("frictionless bed (mu = 0), 5 m/s at 30 deg", sh, 0.008, extra)


def mu2_bed() -> Result:
    sh = shot(5.0, 30.0, scene={"materials": {"friction": 2.0, "wall_friction": 2.0}})

    def extra(check, tr, sh, depth):
        e = sh.sim.energies
        check(e["friction_dissipation"] > 0.0, f"friction dissipates ({e['friction_dissipation']:.2e} J)")
    return fire("mu = 2 bed, 5 m/s at 30 deg", sh, 0.008, extra)


def _modulus(factor: float, name: str) -> Result:
    base = shipped_bed()["scene"].materials.grain
    sh = shot(5.0, 30.0, scene={"materials": {"grain": {"density": base.density, "youngs_modulus": factor * base.youngs_modulus,
                                                         "poisson_ratio": base.poisson_ratio}}})
    ref = shot(5.0, 30.0)

    def extra(check, tr, sh_, depth):
        # The grains' element limit scales as 1 / sqrt(E): stiffer grains set a limit
        # sqrt(10) times shorter; softer ones a longer one, so the disk's elements set it.
        # (The step is the smaller of that and the contact's limit, whose penalty a soft
        # bed raises for the impact.)
        st, st0 = sh.sim.stable_step, ref.sim.stable_step
        ratio = st["element"] / st0["element"]
        if factor > 1:
            theory = factor**-0.5
            check(abs(ratio / theory - 1) < 0.02, f"the element limit scales {ratio:.3f} times ({theory:.3f} in theory)")
        else:
            by_disk = st["element_index"] >= len(sh.model.triangles)
            check(by_disk and ratio >= 1.0, f"the disk's elements set the element limit ({ratio:.3f} times the default bed's)")
        check.r.checks.append(f"info: the step is {sh.sim.dt / ref.sim.dt:.2f} times the default bed's")
    return fire(name, sh, 0.008, extra)


def soft_grains() -> Result:
    return _modulus(0.01, "very soft grains (E / 100), 5 m/s at 30 deg")


def stiff_grains() -> Result:
    return _modulus(10.0, "very stiff grains (E x 10), 5 m/s at 30 deg")


def step_099_critical() -> Result:
    ref = shot(5.0, 30.0)
    critical = ref.sim.stable_step["critical"]
    sh = shot(5.0, 30.0, config={"dt": 0.99 * critical})

    def extra(check, tr, sh, depth):
        check(abs(sh.sim.dt / critical - 0.99) < 1e-12, "dt = 0.99 of the critical step throughout")
    return fire("step at 0.99 of critical, 5 m/s at 30 deg", sh, 0.008, extra)


def dense_disk(speed: float, angle: float) -> Callable[[], Result]:
    """A case firing a disk of 10 times the study's density at `speed` m/s, `angle` deg."""
    def case() -> Result:
        d = shipped_bed()["scene"].materials.disk
        sh = shot(speed, angle, scene={"materials": {"disk": {"density": 10 * d.density, "youngs_modulus": d.youngs_modulus,
                                                               "poisson_ratio": d.poisson_ratio}}})
        return fire(f"disk 10x denser, {speed:g} m/s at {angle:g} deg", sh, 0.008, _digs)
    return case


def restart_mid_impact() -> Result:
    """A run saved in the middle of the impact and restored into a new simulation of the
    same model (as ``--resume`` does) goes on exactly as the uninterrupted one, bit for bit."""
    a = shot(10.0, 45.0)
    r = fire("restart in the middle of an impact, 10 m/s at 45 deg", a, 0.002)
    if r.outcome != "completed":
        return r
    check = Check(r)
    _, _, (_, cy) = a.sim.body_properties(a.body)
    below = a.surface_y + a.radius - cy
    check(below > 0, f"saved in the middle of the impact, the disk {below * 1e3:.2f} mm into the bed")
    state = a.sim.save_state()
    b = make_simulation(a.model, a.scene, config={"threads": 1})
    b.set_gravity([0.0], [[0.0, -a.g]])
    b.load_state(state)
    n = 2000
    a.sim.step(n)
    b.step(n)
    same = np.array_equal(a.sim.positions, b.positions) and np.array_equal(a.sim.velocities, b.velocities)
    check(same, f"{n} steps after the restart, positions and velocities are bitwise those of the uninterrupted run")
    r.balance = max(r.balance, float(b.energies["balance_relative"]))
    return r


def shake_table() -> Result:
    """The settled bed (true density, deformable) under the study's whole shake table
    (1.4 s: gravity to +5 m/s², up, then -12 m/s²): the bed is thrown and lands again."""
    b = shipped_bed()
    r = Result("settled bed under the full shake table", "bed")
    m = b["model"]
    sim = make_simulation(m, b["scene"], config={"threads": 1})
    sim.load_state(b["state"])
    t0 = sim.time
    times, acc = _core.shake_schedule()
    sim.set_gravity(times + t0, acc)
    top0 = float(sim.positions[:, 1].max())
    wall_top = float(np.nanmax(m.obstacle_vertices[..., 1]))
    run = Runner(sim, r, m.triangles, m.quads, box=(0.0, float(m.bin_width), 0.0), wall_top=wall_top)
    run.run(t0 + float(times[-1]) + 0.05, chunk_time=1e-3)
    if not run.failed:
        check = Check(r)
        top = float(sim.positions[:, 1].max())
        # Shaking does not loosen a settled bed: its top ends no higher than a grain above.
        check(top < top0 + GRAIN_SIZE, f"the bed's top moved {(top - top0) * 1e3:.2f} mm")
    return run.finish()


#: Every case: name -> (function, fast enough for the test suite).
CASES: dict[str, tuple[Callable[[], Result], bool]] = {
    "corner_corner_20": (corner_on_corner_20, False),
    "corner_corner_20_offset": (corner_on_corner_20_offset, True),
    "corner_corner_40": (corner_on_corner_40, False),
    "edge_corner_20": (edge_on_corner_20, True),
    "edge_corner_40": (edge_on_corner_40, True),
    "tower_50": (tower_on_corners, True),
    "slivers_20": (slivers_beside_grains, True),
    "pile_099": (pile_at_099_critical, False),
    "pile_099_damped": (pile_at_099_critical_damped, False),
    "impact_20_90": (impact_case("20 m/s head-on", 20.0, 90.0, 0.004, _straight_down), True),
    "impact_30_90": (impact_case("30 m/s head-on", 30.0, 90.0, 0.003, _straight_down), False),
    "impact_50_90": (impact_case("50 m/s head-on", 50.0, 90.0, 0.002, _straight_down), False),
    "impact_20_30": (impact_case("20 m/s at 30 deg", 20.0, 30.0, 0.004, _deflected, aim=0.04), False),
    "impact_30_45": (impact_case("30 m/s at 45 deg", 30.0, 45.0, 0.003, _deflected, aim=0.04), False),
    "impact_50_90_penalty_4": (impact_case("50 m/s head-on, penalty_scale 4 set by hand", 50.0, 90.0, 0.002, _straight_down,
                                           scene={"numerics": {"penalty_scale": 4.0, "impact_overlap": 0.0}}), False),
    "impact_50_30": (impact_case("50 m/s at 30 deg", 50.0, 30.0, 0.002, _deflected, aim=0.04), False),
    "graze_5": (impact_case("graze 5 m/s at 5 deg", 5.0, 5.0, 0.008, _shallow, start_height=0.0005, aim=0.05), False),
    "graze_10": (impact_case("graze 5 m/s at 10 deg", 5.0, 10.0, 0.008, _shallow, start_height=0.001, aim=0.05), False),
    "graze_10_fast": (impact_case("graze 20 m/s at 10 deg", 20.0, 10.0, 0.003, _shallow, start_height=0.001, aim=0.04), False),
    "vertical_5": (impact_case("vertical 5 m/s (90 deg)", 5.0, 90.0, 0.008, _straight_down), True),
    "gentle_1_20": (impact_case("gentle 1 m/s at 20 deg", 1.0, 20.0, 0.012, None, start_height=0.0005, aim=0.05), False),
    "rigid_disk_20": (impact_case("rigid disk 20 m/s head-on", 20.0, 90.0, 0.004, _straight_down,
                                  scene={"projectile": {"rigid": True}}), True),
    "backspin_5_30": (impact_case("5 m/s at 30 deg with 300 rad/s backspin", 5.0, 30.0, 0.008, None, omega=300.0), False),
    "dense_5_30": (dense_disk(5.0, 30.0), True),
    "dense_10_90": (dense_disk(10.0, 90.0), False),
    "mu_0": (frictionless_bed, True),
    "mu_2": (mu2_bed, False),
    "soft_E_100": (soft_grains, False),
    "stiff_E_x10": (stiff_grains, False),
    "dt_099": (step_099_critical, True),
    "restart_mid_impact": (restart_mid_impact, True),
    "gravity_moon": (impact_case("g / 6 (the Moon), 5 m/s at 30 deg", 5.0, 30.0, 0.008, _ballistic, g=G / 6), False),
    "gravity_asteroid": (impact_case("g / 100 (a small asteroid), 5 m/s at 30 deg", 5.0, 30.0, 0.008, _ballistic, g=G / 100), True),
    "gravity_zero": (impact_case("zero gravity, 5 m/s at 30 deg", 5.0, 30.0, 0.008, _ballistic, g=0.0), True),
    "shake_table": (shake_table, False),
}
