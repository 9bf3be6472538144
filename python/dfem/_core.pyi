"""Type stubs for ``dfem._core``, the compiled engine (Rust, ``crates/dfem-core``,
bound by ``crates/dfem-py``).

2D plane strain, SI units throughout (m, s, kg, N, Pa, J); forces and energies are
per the out-of-plane thickness (config ``thickness``, default 1 m). y is up.
Array shapes are written ``(n, 2)``: ``n`` nodes, ``e`` elements (triangles first,
then quads), ``b`` bodies, ``o`` obstacles, ``m`` contact points or materials.
Invalid input raises ``ValueError`` naming the offending field or index and the
allowed range; a failing run raises :class:`SimulationError`.
"""

from collections.abc import Callable
from typing import Any, Final, TypedDict, final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import Self

__version__: Final[str]

CONFIG_KEYS: Final[list[str]]
"""Keys accepted in ``Simulation(config=...)``: the numerical options
(thickness, dt_safety, dt, dt_force, contact_resolution, dt_update_interval,
dt_floor_fraction, penalty_scale, tangential_stiffness_ratio, skin,
max_penetration_fraction, min_jacobian, max_speed_fraction, bulk_viscosity_linear,
bulk_viscosity_quadratic, hourglass_coefficient, hourglass_damping, ledger_interval,
max_energy_error, local_damping, narrow_phase, element_law, threads) and the effect switches
(friction, contact_damping, bulk_viscosity, hourglass, gravity, energy_ledger)."""

ENERGY_NAMES: Final[list[str]]
"""Energy ledger terms, in order: kinetic, strain, artificial, gravity_potential,
contact_elastic, friction_dissipation, contact_damping_dissipation,
bulk_viscous_dissipation, hourglass_dissipation, external_work, boundary_work,
balance_error, balance_relative."""

_ProgressCallback = Callable[[int, float, float], object]
"""``progress(step, time_s, dt_s)``, called between chunks of ``every`` steps."""

_Vec2 = tuple[float, float]

class _Config(TypedDict, total=False):
    """The flat ``config`` dict of :class:`Simulation` (every key optional; see
    ``CONFIG_KEYS``). Unknown keys are refused."""

    thickness: float
    """Out-of-plane thickness, m (default 1)."""
    dt_safety: float
    """Fraction of the stable increment used when the step is automatic, in (0, 1] (default 0.8)."""
    dt: float | None
    """A fixed step, s; refused above the critical step unless ``dt_force``."""
    dt_force: bool
    """Accept ``dt`` even above the critical step."""
    contact_resolution: float
    """At least this many steps per contact duration (default 10; 0 = off)."""
    dt_update_interval: int
    """Re-estimate the stable increment every this many steps (>= 1, default 100)."""
    dt_floor_fraction: float
    """A stable increment below this fraction of the first stops the run, in [0, 1)."""
    penalty_scale: float
    """Normal penalty per point is penalty_scale · 0.1 · E_pair · thickness (> 0, default 1)."""
    tangential_stiffness_ratio: float
    """k_t / k_n (default Mindlin's 2(1-ν)/(2-ν) for ν = 0.2)."""
    skin: float | None
    """Verlet-list skin, m (default 0.1 × 4 median inradii)."""
    max_penetration_fraction: float
    """Overlap deeper than this fraction of the smaller inradius stops the run (default 0.5)."""
    min_jacobian: float
    """det F below this stops the run, in (0, 1) (default 0.05)."""
    max_speed_fraction: float
    """A node faster than this fraction of the slowest c_d stops the run (default 0.5)."""
    bulk_viscosity_linear: float
    """Linear bulk viscosity b1 (default 0.06)."""
    bulk_viscosity_quadratic: float
    """Quadratic bulk viscosity b2 (default 0)."""
    hourglass_coefficient: float
    """Flanagan–Belytschko hourglass stiffness fraction (default 0.05)."""
    hourglass_damping: float
    """Hourglass damping ratio (default 0.1)."""
    ledger_interval: int
    """Record a ledger entry every this many steps (>= 1, default 1)."""
    max_energy_error: float
    """Relative balance error that stops the run (default 0 = never)."""
    local_damping: float
    """Damping ratio of the contact nodes' own ringing against the bodies' motion, in [0, 1] (default 0.05)."""
    narrow_phase: str
    """``'sat'`` (default: separating axis, incident edge clipped), ``'node_to_face'``, ``'slab'`` or ``'parry'`` (polygon pairs; boundary segments are node to face)."""
    element_law: str
    """``'svk'`` (St. Venant–Kirchhoff, default) or ``'corotational'``."""
    threads: int
    """Worker threads, in [1, 1024]; results are bitwise identical for any count."""
    friction: bool
    contact_damping: bool
    bulk_viscosity: bool
    hourglass: bool
    gravity: bool
    energy_ledger: bool

class _StableStep(TypedDict):
    """Components of the stable increment (:attr:`Simulation.stable_step`)."""

    element: float
    """Element estimate, s (inf if every body is rigid)."""
    element_index: int | None
    """Element that sets it."""
    contact: float
    """Contact estimate, s (inf without contact)."""
    critical: float
    """Critical increment, 1/critical² = 1/element² + 1/contact², s."""
    resolution: float
    """Contact resolution limit, s (inf when off)."""
    ratio: float
    """dt / critical."""

class _Energies(TypedDict):
    """One ledger reading, J (:attr:`Simulation.energies`)."""

    kinetic: float
    strain: float
    artificial: float
    gravity_potential: float
    contact_elastic: float
    friction_dissipation: float
    contact_damping_dissipation: float
    bulk_viscous_dissipation: float
    hourglass_dissipation: float
    external_work: float
    boundary_work: float
    balance_error: float
    balance_relative: float
    total: float
    """The balance total (stored + dissipated - work done)."""

class _EnergyHistory(TypedDict):
    """Ledger records as arrays of one entry per record (:meth:`Simulation.energy_history`)."""

    step: NDArray[np.uint64]
    time: NDArray[np.float64]
    kinetic: NDArray[np.float64]
    strain: NDArray[np.float64]
    artificial: NDArray[np.float64]
    gravity_potential: NDArray[np.float64]
    contact_elastic: NDArray[np.float64]
    friction_dissipation: NDArray[np.float64]
    contact_damping_dissipation: NDArray[np.float64]
    bulk_viscous_dissipation: NDArray[np.float64]
    hourglass_dissipation: NDArray[np.float64]
    external_work: NDArray[np.float64]
    boundary_work: NDArray[np.float64]
    balance_error: NDArray[np.float64]
    balance_relative: NDArray[np.float64]

class _Contacts(TypedDict):
    """Active contact points of the last step (:meth:`Simulation.contacts`)."""

    element_a: NDArray[np.int64]
    """(m,) element A."""
    element_b: NDArray[np.int64]
    """(m,) element B, or ``-1 - k`` for obstacle k."""
    point: NDArray[np.float64]
    """(m, 2) contact point, m."""
    normal: NDArray[np.float64]
    """(m, 2) unit normal from B to A."""
    depth: NDArray[np.float64]
    """(m,) overlap, m."""
    normal_force: NDArray[np.float64]
    """(m,) normal force (>= 0), N."""
    tangential_force: NDArray[np.float64]
    """(m,) tangential force on A along (-n_y, n_x), N."""
    tangential_vector: NDArray[np.float64]
    """(m, 2) tangential force on A, N."""

class _PhaseTimes(TypedDict):
    """Wall-clock seconds spent in each phase of the step."""

    elements: float
    broad_phase: float
    narrow_phase: float
    scatter: float
    integration: float
    ledger: float

class _Stats(TypedDict):
    """Counters and phase times (:attr:`Simulation.stats`)."""

    pairs: int
    contact_points: int
    builds: int
    max_depth: float
    """m."""
    max_depth_run: float
    """m."""
    max_depth_fraction_run: float
    skin: float
    """m."""
    times: _PhaseTimes

class _Effects(TypedDict):
    """Physics terms switched on (:attr:`Simulation.effects`)."""

    friction: bool
    contact_damping: bool
    bulk_viscosity: bool
    hourglass: bool
    gravity: bool
    energy_ledger: bool

class SimulationError(RuntimeError):
    """A run failure: attributes kind, step, time, element, body, node, quantity, value, limit.

    The simulation keeps the state of the last good step (``step_count == step``)."""

    kind: str
    """One of ``non_finite``, ``inverted_element``, ``degenerate_element``,
    ``deep_penetration``, ``unstable``, ``time_step_collapse``, ``energy_balance``."""
    step: int
    """Step at which the failure was detected."""
    time: float
    """Simulated time at detection, s."""
    element: int | None
    """Element involved, if any."""
    body: int | None
    """Body involved, if any."""
    node: int | None
    """Node involved, if any."""
    quantity: str
    """Name of the offending quantity, e.g. ``det F`` or ``node speed (m/s)``."""
    value: float
    """Its value (SI)."""
    limit: float
    """The limit it broke (SI)."""

@final
class Simulation:
    """An explicit simulation of elastic grains (triangles) and projectile (quads) in
    contact, in 2D plane strain, SI units (see `dfem-core`)."""

    def __new__(
        cls,
        nodes: ArrayLike,
        materials: ArrayLike,
        body_material: ArrayLike,
        triangles: ArrayLike | None = None,
        triangle_body: ArrayLike | None = None,
        quads: ArrayLike | None = None,
        quad_body: ArrayLike | None = None,
        body_rigid: ArrayLike | None = None,
        body_contact: ArrayLike | None = None,
        interactions: ArrayLike | None = None,
        friction: float = 0.84,
        restitution: float = 0.5,
        config: _Config | dict[str, Any] | None = None,
    ) -> Self:
        """Builds and validates a model.

        nodes: (n, 2) m; triangles: (t, 3) node indices (counter-clockwise);
        quads: (q, 4) node indices (counter-clockwise, convex); triangle_body (t,),
        quad_body (q,): body of each element (default 0); body_material: (b,) material
        of each body; body_rigid, body_contact: (b,) flags (default False, True);
        materials: (m, 3) rows of (density kg/m³, Young's modulus Pa, Poisson's ratio);
        interactions: rows (material a, material b, friction, restitution), material
        index m meaning rigid obstacles; friction, restitution: defaults for every
        other pair; config: flat dict of options and effects (see ``CONFIG_KEYS``).

        Raises ``ValueError`` for wrong shapes or dtypes, non-finite values, bad
        material constants, clockwise/degenerate elements, out-of-range indices, a
        node in two bodies or in none, bad config values, or a fixed ``dt`` above the
        critical step without ``dt_force``."""

    # ----- obstacles and loads ------------------------------------------------

    def add_half_plane(self, name: str, point: _Vec2, normal: _Vec2, friction: float | None = None, restitution: float | None = None) -> int:
        """Adds a fixed half-plane obstacle through `point` (m) whose free side is along `normal`; returns its index."""
    def add_polygon(self, name: str, vertices: ArrayLike, friction: float | None = None, restitution: float | None = None) -> int:
        """Adds a convex polygon obstacle (3 or 4 counter-clockwise vertices (k, 2), m); returns its index."""
    def add_box(self, name: str, lower: _Vec2, upper: _Vec2, friction: float | None = None, restitution: float | None = None) -> int:
        """Adds an axis-aligned box obstacle from `lower` to `upper` (m); returns its index."""
    def set_obstacle_velocity(self, index: int, times: ArrayLike, velocities: ArrayLike) -> None:
        """Prescribes the velocity of obstacle `index` as a piecewise-linear table: times (k,) s, velocities (k, 2) m/s."""
    def set_gravity(self, times: ArrayLike, accelerations: ArrayLike) -> None:
        """Sets gravity as a piecewise-linear table: times (k,) s (strictly increasing), accelerations (k, 2) m/s² (constant outside)."""
    def add_body_load(self, body: int, acceleration: _Vec2, start: float, end: float) -> None:
        """Adds a uniform acceleration (m/s²) on every node of `body` during [start, end) s; the velocity change is exactly acceleration × (end - start)."""
    def add_constraint(self, node: int, fix_x: bool, fix_y: bool, velocity: _Vec2 = ...) -> None:
        """Prescribes the x and/or y velocity (m/s, default (0, 0)) of a node (not of a rigid body)."""
    def set_start_time(self, t: float) -> None:
        """Starts the run's clock at `t` (s) instead of zero; only before the first step."""
    def set_body_velocity(self, body: int, velocity: _Vec2, omega: float = 0.0) -> None:
        """Gives `body` a rigid motion: centroid velocity (m/s) and spin `omega` (rad/s, counter-clockwise)."""
    def set_body_rigid(self, body_rigid: ArrayLike) -> None:
        """Makes each body rigid or deformable as `body_rigid` (b,) says, from the next step on,
        keeping its motion (a body made rigid takes the best-fitting rigid motion and loses its
        strain; contact history is kept; the stable step is re-estimated)."""
    def set_contact_resolution(self, steps: float) -> None:
        """Sets the contact resolution (steps per contact duration, 0 = off) from now on;
        the step is re-estimated."""
    def set_penalty_scale(self, scale: float) -> None:
        """Sets the contact penalty (``penalty_scale``, stiffness over 0.1 E thickness) from now
        on; contacts keep their overlaps, the ledger books the change of their stored energy as
        external work, and the step is re-estimated."""
    @property
    def body_rigid(self) -> NDArray[np.bool_]:
        """Whether each body is rigid now (b,)."""
    def set_positions(self, positions: ArrayLike) -> None:
        """Overwrites node positions (n, 2) m of deformable bodies (rigid bodies keep theirs)."""
    def set_velocities(self, velocities: ArrayLike) -> None:
        """Overwrites node velocities (n, 2) m/s of deformable bodies (rigid bodies keep theirs)."""

    # ----- running ----------------------------------------------------------------

    def step(self, n: int, progress: _ProgressCallback | None = None, every: int = 1000) -> None:
        """Advances `n` steps with the GIL released; calls `progress(step, time, dt)` every
        `every` steps; Ctrl-C is checked about every 0.05 s of wall time, whatever `every`
        is, and stops between two steps (state consistent, the run can go on).

        Raises :class:`SimulationError` if the run fails, ``KeyboardInterrupt`` on
        Ctrl-C, and ``RuntimeError`` ("Already borrowed") if another thread is using
        the simulation."""
    def run_until(self, t: float, progress: _ProgressCallback | None = None, every: int = 1000) -> None:
        """Advances until the time reaches `t` (s), ending at or just past it; same options as `step`."""

    # ----- state ---------------------------------------------------------------

    @property
    def positions(self) -> NDArray[np.float64]:
        """Node positions (n, 2), m."""
    @property
    def velocities(self) -> NDArray[np.float64]:
        """Node velocities at the last half step (n, 2), m/s."""
    @property
    def reference_positions(self) -> NDArray[np.float64]:
        """Reference node coordinates (n, 2), m."""
    @property
    def node_masses(self) -> NDArray[np.float64]:
        """Lumped nodal masses (n,), kg."""
    @property
    def node_body(self) -> NDArray[np.uint32]:
        """Body of each node (n,)."""
    @property
    def element_body(self) -> NDArray[np.uint32]:
        """Body of each element (e,), triangles first then quads."""
    def body_nodes(self, body: int) -> NDArray[np.uint32]:
        """Node indices of body `b` (ascending)."""
    def body_properties(self, body: int) -> tuple[float, float, tuple[float, float]]:
        """Mass (kg), polar moment of inertia about the reference centroid (kg m²; of its lumped node masses, rigid or deformable) and current centroid (m) of body `b`."""
    def body_motion(self, body: int) -> tuple[tuple[float, float], float]:
        """Mass-weighted velocity (vx, vy) m/s and spin rad/s (counter-clockwise) of body `b`:
        omega = Σ m r × v / Σ m |r|² about the current centroid (exact for a rigid motion)."""
    def body_contact_force(self, body: int) -> tuple[tuple[float, float], int, int]:
        """Total contact force (fx, fy) N on body `b` at the last step, and its numbers of
        contact points with other bodies and with obstacles."""
    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
    @property
    def n_elements(self) -> int:
        """Number of elements."""
    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
    @property
    def time(self) -> float:
        """Simulated time, s."""
    @property
    def step_count(self) -> int:
        """Steps taken."""
    @property
    def dt(self) -> float:
        """Time increment in use, s."""
    @property
    def stable_step(self) -> _StableStep:
        """Stable increment and its parts, s: element, element_index, contact, critical,
        resolution, and the ratio dt / critical."""
    @property
    def energies(self) -> _Energies:
        """The last energy ledger reading (J) as a dict (``ENERGY_NAMES`` and ``total``)."""
    def energy_history(self, clear: bool = False) -> _EnergyHistory:
        """Ledger records so far as a dict of arrays (step, time and every term); `clear` drops them after reading.

        At most ``history_limit`` records (config, default 100,000) are kept: when full,
        every second one is dropped and the interval between records doubles
        (:attr:`history_stride`); clearing restores ``ledger_interval``."""
    @property
    def history_stride(self) -> int:
        """Steps between the energy records now kept (``ledger_interval`` times a power of 2)."""
    def contacts(self) -> _Contacts:
        """Active contact points of the last step as a dict of arrays: element_a (m,),
        element_b (m,) (-1 - obstacle index for obstacles), point (m, 2) m, normal (m, 2)
        (from B to A), depth (m,) m, normal_force (m,) N, tangential_force (m,) N (along
        (-n_y, n_x)), tangential_vector (m, 2) N, the force on A."""
    def element_stress_strain(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cauchy stress (e, 4) Pa and Almansi strain (e, 4), global frame, columns xx, yy, xy, zz."""
    @property
    def reactions(self) -> NDArray[np.float64]:
        """Force the bodies exert on each obstacle at the last step (o, 2), N."""
    @property
    def obstacle_names(self) -> list[str]:
        """Obstacle names, in index order."""
    @property
    def obstacle_positions(self) -> NDArray[np.float64]:
        """Obstacle positions at the current time (o, 2), m (a half-plane's point, a polygon's first vertex, a box's lower corner)."""
    @property
    def node_forces(self) -> NDArray[np.float64]:
        """Nodal internal plus contact forces of the last step (n, 2), N (without gravity and body loads)."""
    @property
    def stats(self) -> _Stats:
        """Counters and phase times: pairs, contact_points, builds, max_depth (m),
        max_depth_run (m), max_depth_fraction_run, times (dict, s), skin (m)."""
    @property
    def memory(self) -> dict[str, int]:
        """Bytes the engine holds for this simulation, by part (the allocations of its
        arrays: model, node state, elements, contact shapes and forces, Verlet list,
        grid, contact history, contact points, the rest)."""
    @property
    def effects(self) -> _Effects:
        """Effects switched on, as a dict of booleans."""
    def save_state(self) -> bytes:
        """The full dynamic state (positions, velocities, time, step, contact history…) as bytes."""
    def load_state(self, state: bytes, allow_extension: bool = False) -> None:
        """Restores a state from `save_state`; with `allow_extension` the saved model may be
        a prefix of this one (e.g. a settled bed restored into bed + projectile).

        Raises ``ValueError`` for a state from another model, or a truncated or damaged one."""

__all__ = [
    "Simulation",
    "SimulationError",
    "CONFIG_KEYS",
    "ENERGY_NAMES",
    "__version__",
    "disk_mesh",
    "shake_schedule",
    "damping_ratio_for_restitution",
    "estimate_memory",
    "available_memory",
]

def disk_mesh(centre: _Vec2, radius: float, level: int = 0) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Quad mesh of a disk: (nodes (n, 2) m, quads (q, 4)); level 0 has 32 quads, each
    level (up to 6) quadruples them; the boundary is the regular polygon inscribed in the circle."""

def shake_schedule() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The reference study's shake table (Table 2): (times (k,) s, accelerations (k, 2) m/s²)."""

def damping_ratio_for_restitution(e: float) -> float:
    """Damping ratio of the non-pulling dashpot that gives restitution `e`, in (0, 1]."""


def estimate_memory(nodes: int, triangles: int, quads: int, bodies: int) -> int:
    """Estimated memory of a model with these counts in the engine, bytes (on the high side)."""

def available_memory() -> int | None:
    """Memory the process may still use, bytes: ``DFEM_MEMORY_LIMIT`` when set, else the
    kernel's MemAvailable; None when unknown."""
