"""Scenes: one schema, usable as a TOML file and as Python dataclasses.

A scene describes everything a run needs: materials, the bed and its grains,
the gravity schedule, how settling ends, the projectile and its launch, which
physics terms are on, what is written, how long the impact runs, and the
numerical knobs. Defaults reproduce the reference study (:mod:`dfem.paper`).

Scene files are data only: TOML, read with :mod:`tomllib`; nothing in them is
executed. Validation happens before anything runs and reports every problem at
once, one line each, naming the field, the value and what is allowed::

    projectile.angle_deg = 95: must be in (0, 90]

Unknown keys are errors, not silently ignored.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field, fields
from typing import Any, get_args, get_origin, get_type_hints

from . import paper

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class SceneError(ValueError):
    """Invalid scene: ``problems`` lists one message per problem."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("invalid scene:\n  " + "\n  ".join(self.problems))


@dataclass
class Material:
    """An isotropic linear elastic material."""

    density: float  #: kg/m^3
    youngs_modulus: float  #: Pa
    poisson_ratio: float  #: dimensionless, in (-1, 0.5)


@dataclass
class Materials:
    """Materials (Table 1) and contact properties of every pair."""

    grain: Material = field(default_factory=lambda: Material(paper.GRAIN_DENSITY, paper.GRAIN_YOUNGS_MODULUS, paper.GRAIN_POISSON_RATIO))
    disk: Material = field(default_factory=lambda: Material(paper.DISK_DENSITY, paper.DISK_YOUNGS_MODULUS, paper.DISK_POISSON_RATIO))
    friction: float = paper.FRICTION  #: grain-grain and grain-disk Coulomb coefficient
    restitution: float = 0.5  #: grain-grain and grain-disk normal restitution, (0, 1]
    wall_friction: float = paper.FRICTION  #: against the bin
    wall_restitution: float = 0.5  #: against the bin


@dataclass
class Grain:
    """The shape of every grain (one triangle)."""

    shape: str = "right"  #: "right" (isosceles, legs ``size``), "equilateral" (side ``size``) or "custom"
    size: float = paper.GRAIN_LEG  #: m
    vertices: list[list[float]] | None = None  #: custom: three (x, y) in m, counter-clockwise

    def corners(self) -> list[tuple[float, float]]:
        """The three vertices (m) in the grain's own frame, centroid at the origin, counter-clockwise."""
        if self.shape == "right":
            v = [(0.0, 0.0), (self.size, 0.0), (0.0, self.size)]
        elif self.shape == "equilateral":
            v = [(0.0, 0.0), (self.size, 0.0), (0.5 * self.size, 0.5 * math.sqrt(3.0) * self.size)]
        else:
            v = [(float(p[0]), float(p[1])) for p in (self.vertices or [])]
        cx = sum(p[0] for p in v) / 3.0
        cy = sum(p[1] for p in v) / 3.0
        return [(x - cx, y - cy) for x, y in v]

    def area(self) -> float:
        """Area, m^2."""
        (x0, y0), (x1, y1), (x2, y2) = self.corners()
        return 0.5 * ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))

    def radius(self) -> float:
        """Largest distance from the centroid to a vertex, m."""
        return max(math.hypot(x, y) for x, y in self.corners())


@dataclass
class Bed:
    """The bin and the grains poured into it."""

    width: float = paper.BED_WIDTH  #: m, inner width of the bin
    depth: float = paper.BED_DEPTH  #: m, target depth of the settled bed
    grain: Grain = field(default_factory=Grain)
    packing: float = 0.75  #: expected packing fraction of the settled bed: sets the grain count
    lattice_spacing: float | None = None  #: m, cell of the pouring lattice (default 2.2 x grain radius)
    seed: int = 1  #: seed of the random placement and orientation
    wall_margin: float = 0.005  #: m, height of the walls above the settled surface during impacts
    #: rigid grains throughout (settling, impacts and the plate push on this bed): each the rigid
    #: limit of its CST grain (the same lumped masses and their polar moment); no element forces
    grains_rigid: bool = False

    def grain_count(self) -> int:
        """Number of grains: expected packing x bin area / grain area."""
        return max(1, round(self.packing * self.width * self.depth / self.grain.area()))

    def spacing(self) -> float:
        """Lattice cell size, m."""
        return self.lattice_spacing if self.lattice_spacing is not None else 2.2 * self.grain.radius()


def shake_rows() -> list[tuple[float, float]]:
    """The reference study's shake table (Table 2) as (time s, vertical gravity m/s^2) rows,
    read from the engine (``dfem._core.shake_schedule``), the only copy."""
    from . import _core

    t, a = _core.shake_schedule()
    return [(float(ti), float(ai[1])) for ti, ai in zip(t, a)]


@dataclass
class Gravity:
    """Gravity during settling (impacts use constant ``g``)."""

    schedule: str = "shake"  #: "constant", "shake" (Table 2) or "table"
    g: float = paper.GRAVITY  #: m/s^2, magnitude for "constant" and for impacts
    table: list[list[float]] | None = None  #: rows (time s, vertical acceleration m/s^2, negative down)

    def rows(self) -> list[tuple[float, float]]:
        """The schedule as (time, vertical acceleration) rows."""
        if self.schedule == "shake":  # the engine's table (one copy: dfem-core load::paper_shake_schedule)
            return shake_rows()
        if self.schedule == "table":
            return [(float(t), float(a)) for t, a in (self.table or [])]
        return [(0.0, -self.g)]

    def end(self) -> float:
        """Time of the last row, s."""
        return self.rows()[-1][0]


@dataclass
class Settle:
    """How settling ends."""

    max_time: float = 3.0  #: s, hard limit
    min_time: float | None = None  #: s, earliest end (default: end of the gravity schedule)
    rest_speed: float = 2.0e-3  #: m/s, rms grain speed below which the poured bed has landed (ends the fall)
    #: m/s, rms grain speed below which the finished bed is still: the strain analysis reads
    #: 3e-4 of a 3 mm grain (0.9 um), and 1e-5 m/s drifts 1 um in a 0.1 s impact
    final_rest_speed: float = 1.0e-5
    hold_time: float = 0.05  #: s, how long the bed must stay at rest
    #: grain density multiplier while settling (>1 is faster: the step grows as its square root;
    #: the bed is then unloaded to g / mass_scaling so that it rests under its true weight)
    mass_scaling: float = 1.0
    frame_interval: float = 0.05  #: s
    ledger_interval: int = 1000  #: steps between energy ledger records
    #: phases run with rigid grains, the first of "fall" and "shake" in that order (a shake
    #: schedule only): no element forces and the contact's step; the grains turn deformable
    #: (unstrained, motion kept) when the first phase not listed begins, and the bed then rests
    #: again to final_rest_speed
    rigid_phases: list[str] = field(default_factory=list)
    #: steps per contact duration while the grains are rigid (None: numerics.contact_resolution);
    #: numerics.contact_resolution is restored when they turn deformable
    rigid_contact_resolution: float | None = None
    #: contact penalty while in rigid_phases, as a fraction of numerics.penalty_scale (None: the
    #: same): fewer steps (the contact's step grows as its inverse square root); raised back
    #: over 10 ms when the first phase not listed begins, before the bed rests again
    rigid_penalty_scale: float | None = None


@dataclass
class Projectile:
    """The disk and its launch."""

    diameter: float = paper.PROJECTILE_DIAMETER  #: m
    refinement: int = 0  #: quad mesh level: 32 x 4^level quads
    #: m, gap between the disk and the surface where its free flight begins (with launch_at = "contact",
    #: or the apex of its path if that is lower: a slow, shallow shot never rises 2.2 cm)
    start_height: float = paper.START_HEIGHT
    angle_deg: float = 30.0  #: degrees below the horizontal, in (0, 90], at contact or at launch (see launch_at)
    speed: float = 5.0  #: m/s, at contact or at launch (see launch_at)
    aim_x: float | None = None  #: m, where the path meets the surface (default: mid-bin)
    #: m, x of the disk's centre at its start, instead of aim_x: every shot leaves from one point, as in
    #: the reference study, and meets the surface where its path from there does (the aim point then moves
    #: with the angle: about start_height / tan(angle_deg) downrange)
    start_x: float | None = None
    #: what speed and angle_deg mean: "contact" (the velocity when the disk first touches the bed at aim_x;
    #: it starts on the ballistic path under gravity that gets it there) or "start" (the launch velocity
    #: on the straight path through aim_x, start_height above the surface: the reference study's set-up,
    #: where gravity bends slow shots)
    launch_at: str = "contact"
    launch: str = "velocity"  #: "velocity" (initial velocity) or "impulse" (acceleration over launch_duration)
    launch_duration: float = paper.LAUNCH_DURATION  #: s
    rigid: bool = False  #: rigid disk instead of deformable quads


@dataclass
class Effects:
    """Physics terms and outputs switched on (a term that is off costs nothing)."""

    friction: bool = True
    contact_damping: bool = True
    bulk_viscosity: bool = True
    hourglass: bool = True
    gravity: bool = True
    energy_ledger: bool = True
    stress_output: bool = True  #: write element stress and strain with every frame
    contact_output: bool = False  #: write the contact list with every frame


@dataclass
class Outputs:
    """What is written during an impact."""

    frame_interval: float = 0.005  #: s
    track_interval: float = 1.0e-4  #: s, projectile track sampling
    ledger_interval: int = 50  #: steps between energy ledger records
    #: HDF5 filter of the frame datasets (positions, velocities, stress, strain, contacts):
    #: "none", "gzip" (smaller, slower to write) or "lzf" (fast, less compact)
    compression: str = "none"
    compression_level: int = 4  #: gzip level, 1 (fast) to 9 (small); unused by the other filters


@dataclass
class Run:
    """Length and stop conditions of an impact: it runs until its class is decided, at most ``duration``."""

    #: s, the longest the impact runs; it ends earlier once the class is resolved (the three stops
    #: below); a run that reaches it is classified "unresolved"
    duration: float = 0.5
    stop_at_rest: bool = True  #: stop once the projectile has been at rest for rest_time
    rest_time: float = 0.02  #: s
    stop_when_left: bool = True  #: stop once the projectile has left the bin
    #: stop once a contact-free flight is a ricochet (travelled a diameter, or its bottom a radius above the surface)
    stop_at_ricochet: bool = True
    #: m/s: once the class is decided, the run goes on until the bed's rms grain speed stays below
    #: this for rest_time (at most duration), so that its last frame is a bed at rest (what the skin
    #: zone and the packing changes are read from); None: the run stops when the class is decided
    bed_rest_speed: float | None = None
    #: the bed's grains rigid during the impact (each the rigid limit of its CST grain: no strain
    #: or stress of its own); None: as the bed was settled (its bed.grains_rigid)
    grains_rigid: bool | None = None
    #: the disk's flight to the bed (an impulse launch's impulse included) in closed form, the bed
    #: held as settled, up to the moment it comes within approach_gap of a grain or the bin; the
    #: engine steps from there. False: the whole flight is stepped with the bed
    ballistic_approach: bool = True
    approach_gap: float = 5e-4  #: m, see ballistic_approach


@dataclass
class Numerics:
    """Numerical knobs (see the engine's Config for their meaning)."""

    dt_safety: float = 0.8  #: fraction of the stable increment (the exact element limit), (0, 1]
    penalty_scale: float = 1.0  #: contact stiffness over 0.1 E thickness
    contact_resolution: float = 10.0  #: steps per contact duration (0: off)
    element_law: str = "svk"  #: "svk" or "corotational"
    threads: int = 0  #: worker threads (0: all cores)
    max_penetration_fraction: float = 0.5  #: of the smaller element's inradius
    #: overlap (share of the median grain's inradius) an impact's contact stiffness is sized
    #: for: a faster or softer impact raises the penalty above penalty_scale (0: never)
    impact_overlap: float = 0.1
    bulk_viscosity_linear: float = 0.06
    hourglass_coefficient: float = 0.05
    hourglass_damping: float = 0.1
    local_damping: float = 0.05  #: damping ratio of the contact nodes' own ringing, [0, 1]
    narrow_phase: str = "sat"  #: "sat" (separating axis, incident edge clipped), "node_to_face", "slab" or "parry"


@dataclass
class Scene:
    """A whole scene."""

    name: str = "paper"
    #: accuracy against run time (None, "fast", "balanced" or "reference"; see FIDELITY): given in
    #: a scene file or dict, it sets the knobs of FIDELITY that the same file or dict does not set
    fidelity: str | None = None
    materials: Materials = field(default_factory=Materials)
    bed: Bed = field(default_factory=Bed)
    gravity: Gravity = field(default_factory=Gravity)
    settle: Settle = field(default_factory=Settle)
    projectile: Projectile = field(default_factory=Projectile)
    effects: Effects = field(default_factory=Effects)
    outputs: Outputs = field(default_factory=Outputs)
    run: Run = field(default_factory=Run)
    numerics: Numerics = field(default_factory=Numerics)

    def copy(self) -> Scene:
        """A deep copy."""
        return from_dict(to_dict(self))

    def with_fidelity(self, name: str) -> Scene:
        """A copy with every knob of the fidelity preset `name` (:data:`FIDELITY`) set."""
        return from_dict({"fidelity": name}, base=self)

    def validate(self) -> Scene:
        """Raises :class:`SceneError` listing every problem; returns self when valid.
        Warns (RuntimeWarning) about a custom sliver grain that cuts the stable step more than 100x."""
        problems = check(self)
        if problems:
            raise SceneError(problems)
        _warn_sliver(self.bed.grain)
        return self


#: settling phases that may run with rigid grains, in their order (``settle.rigid_phases`` lists
#: the first of them: the grains turn deformable once)
RIGID_PHASE_ORDER = ("fall", "shake")
SETTLE_CHECK_INTERVAL = 1.0e-3  #: s, how often settling tests for rest and its end (settle.max_time at least this)
SLIVER_FACTOR = 100.0  #: warn when a grain's smallest altitude is this many times below an equilateral one's


def sliver_factor(grain: Grain) -> float:
    """How many times smaller the grain's smallest altitude is than that of an equilateral
    triangle with the same longest side: about how much it cuts the element's stable step."""
    v = grain.corners()
    sides = [math.dist(v[i], v[(i + 1) % 3]) for i in range(3)]
    area = abs(grain.area())
    if area == 0.0:
        return math.inf
    return (0.5 * math.sqrt(3.0) * max(sides)) / (2.0 * area / max(sides))


def _warn_sliver(grain: Grain) -> None:
    if grain.shape != "custom":
        return
    f = sliver_factor(grain)
    if f > SLIVER_FACTOR:
        import warnings

        warnings.warn(f"bed.grain.vertices = {grain.vertices!r}: a sliver (smallest altitude {f:.3g} times below an "
                      f"equilateral grain's of the same size): the stable step shrinks about {f:.3g} times",
                      RuntimeWarning, stacklevel=3)


# ----- presets -------------------------------------------------------------

PRESETS = ("paper", "small")


def preset(name: str) -> Scene:
    """A named scene: ``paper`` (0.32 m x 0.16 m bed, about 8,500 grains) or
    ``small`` (about 1,500 grains, same grain and projectile, for demos and tests)."""
    if name == "paper":
        return Scene(name="paper").validate()
    if name == "small":
        # Aimed left of the middle: room for a ricochet or a roll-out before the right wall.
        return Scene(name="small", bed=Bed(width=0.14, depth=0.065), projectile=Projectile(aim_x=0.05)).validate()
    raise SceneError([f"preset = {name!r}: must be one of {', '.join(PRESETS)}"])


# ----- fidelity --------------------------------------------------------------

#: What accuracy costs in time, chosen from the trade-off study (benchmarks/bench_tradeoff.py,
#: README; each knob's wall time and error measured alone on a 20 ms impact on the small bed):
#: "fast" takes the largest safe step (0.95 of the stable increment: 0.81x the time) and drops
#: the local dashpot of the contact nodes (0.84x; both within the ensemble spread of the
#: defaults); "balanced" is the defaults; "reference" is that study's reference (0.45 of the
#: increment, 40 steps per contact, the 128-quad disk: about 6.5x the time, energy balance
#: error 2e-4). The penalty stays 0.1 E t in all three: x0.3 is faster but lets the disk sink
#: 0.5 mm deeper, x3 is dearer and no closer. Rigid grains are not offered: not measured yet.
FIDELITY = {
    "fast": {"numerics": {"dt_safety": 0.95, "penalty_scale": 1.0, "contact_resolution": 10.0, "local_damping": 0.0},
             "projectile": {"refinement": 0}},
    "balanced": {"numerics": {"dt_safety": 0.8, "penalty_scale": 1.0, "contact_resolution": 10.0, "local_damping": 0.05},
                 "projectile": {"refinement": 0}},
    "reference": {"numerics": {"dt_safety": 0.45, "penalty_scale": 1.0, "contact_resolution": 40.0, "local_damping": 0.05},
                  "projectile": {"refinement": 1}},
}


def _with_fidelity(data: dict) -> dict:
    """`data` over the knobs of its ``fidelity`` preset (the keys `data` gives win)."""
    name = data.get("fidelity")
    if isinstance(name, str) and name in FIDELITY:
        return _merge(FIDELITY[name], data)
    return data


# ----- validation ----------------------------------------------------------

def _finite_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v) and v > 0


def _nonneg(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v) and v >= 0


_RULES: dict[str, tuple[str, Any]] = {
    "materials.*.density": ("must be finite and > 0 (kg/m^3)", _positive),
    "materials.*.youngs_modulus": ("must be finite and > 0 (Pa)", _positive),
    "materials.*.poisson_ratio": ("must be in (-1, 0.5)", lambda v: -1 < v < 0.5),
    "materials.friction": ("must be finite and >= 0", _nonneg),
    "materials.wall_friction": ("must be finite and >= 0", _nonneg),
    "materials.restitution": ("must be in (0, 1]", lambda v: 0 < v <= 1),
    "materials.wall_restitution": ("must be in (0, 1]", lambda v: 0 < v <= 1),
    "bed.width": ("must be finite and > 0 (m)", _positive),
    "bed.depth": ("must be finite and > 0 (m)", _positive),
    "bed.packing": ("must be in (0, 1)", lambda v: 0 < v < 1),
    "bed.lattice_spacing": ("must be None or finite and > 0 (m)", lambda v: v is None or _positive(v)),
    "bed.seed": ("must be an integer in [0, 2**63)", lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63),
    "bed.wall_margin": ("must be finite and >= 0 (m)", _nonneg),
    "bed.grain.shape": ("must be 'right', 'equilateral' or 'custom'", lambda v: v in ("right", "equilateral", "custom")),
    "bed.grain.size": ("must be finite and > 0 (m)", _positive),
    "gravity.schedule": ("must be 'constant', 'shake' or 'table'", lambda v: v in ("constant", "shake", "table")),
    "gravity.g": ("must be finite and >= 0 (m/s^2)", _nonneg),
    "settle.max_time": ("must be finite and > 0 (s)", _positive),
    "settle.min_time": ("must be None or finite and >= 0 (s)", lambda v: v is None or _nonneg(v)),
    "settle.rest_speed": ("must be finite and > 0 (m/s)", _positive),
    "settle.final_rest_speed": ("must be finite and > 0 (m/s)", _positive),
    "settle.hold_time": ("must be finite and >= 0 (s)", _nonneg),
    "settle.mass_scaling": ("must be in [1, 1e4]", lambda v: _positive(v) and 1 <= v <= 1e4),
    "settle.frame_interval": ("must be finite and > 0 (s)", _positive),
    "settle.ledger_interval": ("must be an integer >= 1", lambda v: isinstance(v, int) and v >= 1),
    "settle.rigid_phases": ("must be the first phases of the protocol, in order: [], ['fall'] or ['fall', 'shake'] "
                            "(the grains can turn deformable once, not back)",
                            lambda v: isinstance(v, list) and v == list(RIGID_PHASE_ORDER[:len(v)])),
    "settle.rigid_contact_resolution": ("must be None or finite and > 0 (steps per contact duration)",
                                        lambda v: v is None or _positive(v)),
    "settle.rigid_penalty_scale": ("must be None or in (0, 1] (a fraction of numerics.penalty_scale)",
                                   lambda v: v is None or (_positive(v) and v <= 1.0)),
    "bed.grains_rigid": ("must be true or false", lambda v: isinstance(v, bool)),
    "run.bed_rest_speed": ("must be unset or finite and > 0 (m/s)", lambda v: v is None or _positive(v)),
    "run.grains_rigid": ("must be unset (as the bed) or true or false", lambda v: v is None or isinstance(v, bool)),
    "run.ballistic_approach": ("must be true or false", lambda v: isinstance(v, bool)),
    "run.approach_gap": ("must be finite and > 0 (m)", _positive),
    "projectile.diameter": ("must be finite and > 0 (m)", _positive),
    "projectile.refinement": ("must be an integer in [0, 4]", lambda v: isinstance(v, int) and 0 <= v <= 4),
    "projectile.start_height": ("must be finite and >= 0 (m)", _nonneg),
    "projectile.angle_deg": ("must be in (0, 90]", lambda v: 0 < v <= 90),
    "projectile.speed": ("must be finite and >= 0 (m/s)", _nonneg),
    "projectile.aim_x": ("must be None or finite (m)", lambda v: v is None or math.isfinite(v)),
    "projectile.start_x": ("must be None or finite (m)", lambda v: v is None or math.isfinite(v)),
    "projectile.launch": ("must be 'velocity' or 'impulse'", lambda v: v in ("velocity", "impulse")),
    "projectile.launch_at": ("must be 'contact' (speed and angle at first contact) or 'start' (at launch, "
                             "on the straight path)", lambda v: v in ("contact", "start")),
    "projectile.launch_duration": ("must be finite and > 0 (s)", _positive),
    "outputs.frame_interval": ("must be finite and > 0 (s)", _positive),
    "outputs.track_interval": ("must be finite and > 0 (s)", _positive),
    "outputs.ledger_interval": ("must be an integer >= 1", lambda v: isinstance(v, int) and v >= 1),
    "outputs.compression": ("must be 'none', 'gzip' or 'lzf'", lambda v: v in ("none", "gzip", "lzf")),
    "outputs.compression_level": ("must be an integer in [1, 9]", lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 9),
    "fidelity": (f"must be unset or one of {', '.join(repr(k) for k in FIDELITY)}", lambda v: v is None or v in FIDELITY),
    "run.duration": ("must be finite and > 0 (s)", _positive),
    "run.rest_time": ("must be finite and >= 0 (s)", _nonneg),
    "numerics.dt_safety": ("must be in (0, 1]", lambda v: 0 < v <= 1),
    "numerics.penalty_scale": ("must be finite and > 0", _positive),
    "numerics.local_damping": ("must be in [0, 1]", lambda v: 0 <= v <= 1),
    "numerics.contact_resolution": ("must be finite and >= 0", _nonneg),
    "numerics.element_law": ("must be 'svk' or 'corotational'", lambda v: v in ("svk", "corotational")),
    "numerics.threads": ("must be an integer in [0, 1024]", lambda v: isinstance(v, int) and 0 <= v <= 1024),
    "numerics.max_penetration_fraction": ("must be finite and > 0", _positive),
    "numerics.impact_overlap": ("must be finite and >= 0 (0: the penalty stays penalty_scale)", _nonneg),
    "numerics.bulk_viscosity_linear": ("must be finite and >= 0", _nonneg),
    "numerics.hourglass_coefficient": ("must be finite and >= 0", _nonneg),
    "numerics.hourglass_damping": ("must be finite and >= 0", _nonneg),
    "numerics.narrow_phase": ("must be 'sat', 'node_to_face', 'slab' or 'parry'", lambda v: v in ("sat", "node_to_face", "slab", "parry")),
}


def _walk(obj: Any, prefix: str = ""):
    for f in fields(obj):
        v = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(v):
            yield from _walk(v, path + ".")
        else:
            yield path, v


def _rule(path: str):
    if path in _RULES:
        return _RULES[path]
    parts = path.split(".")
    if len(parts) == 3 and parts[0] == "materials":
        return _RULES.get(f"materials.*.{parts[2]}")
    return None


def check(scene: Scene) -> list[str]:
    """Every problem of the scene, one message each (empty when valid)."""
    problems = []
    for path, v in _walk(scene):
        rule = _rule(path)
        if rule is None:
            continue
        text, ok = rule
        try:
            good = bool(ok(v))
        except TypeError:
            good = False
        if not good:
            problems.append(f"{path} = {v!r}: {text}")
    if problems:
        return problems
    # Cross-field checks, once every field is of the right kind.
    g = scene.bed.grain
    if g.shape == "custom" or g.vertices is not None:
        v = g.vertices
        if g.shape != "custom":
            problems.append(f"bed.grain.vertices = {v!r}: only used with bed.grain.shape = 'custom' "
                            f"(the shape is {g.shape!r}); remove it or set the shape to 'custom'")
        elif not (isinstance(v, list) and len(v) == 3 and all(isinstance(p, list) and len(p) == 2 for p in v)):
            problems.append(f"bed.grain.vertices = {v!r}: must be three [x, y] pairs (m) for a custom grain")
        elif not all(_finite_number(x) for p in v for x in p):
            problems.append(f"bed.grain.vertices = {v!r}: every coordinate must be a finite number (m)")
        elif g.area() <= 0:
            problems.append(f"bed.grain.vertices = {v!r}: must be counter-clockwise and not collinear (signed area {g.area():.3e} m^2)")
    if not problems:
        if scene.bed.spacing() < 2.0 * g.radius():
            problems.append(
                f"bed.lattice_spacing = {scene.bed.lattice_spacing!r}: must be >= {2 * g.radius():.4g} m "
                "(twice the grain radius) so that randomly turned grains cannot overlap"
            )
        if scene.bed.width < 3 * scene.bed.spacing():
            problems.append(f"bed.width = {scene.bed.width!r}: must hold at least 3 lattice cells ({3 * scene.bed.spacing():.4g} m)")
        if scene.bed.depth < 3 * g.size:
            problems.append(f"bed.depth = {scene.bed.depth!r}: must be at least 3 grain sizes ({3 * g.size:.4g} m)")
    if scene.gravity.schedule == "table" or scene.gravity.table is not None:
        t = scene.gravity.table
        if scene.gravity.schedule != "table":
            problems.append(f"gravity.table = {t!r}: only used with gravity.schedule = 'table' "
                            f"(the schedule is {scene.gravity.schedule!r}); remove it or set the schedule to 'table'")
        elif not (isinstance(t, list) and t and all(isinstance(r, list) and len(r) == 2 for r in t)):
            problems.append(f"gravity.table = {t!r}: must be a list of [time s, acceleration m/s^2] rows")
        else:
            times = [r[0] for r in t]
            bad = [i for i, r in enumerate(t) if not all(_finite_number(x) for x in r)]
            if bad:
                problems.append(f"gravity.table rows {bad}: all values must be finite numbers (got {[t[i] for i in bad]!r})")
            elif any(b <= a for a, b in zip(times, times[1:])):
                problems.append(f"gravity.table times = {times!r}: must be strictly increasing")
    s = scene.settle
    if s.max_time < SETTLE_CHECK_INTERVAL:  # its end is tested once per interval: it would overshoot
        problems.append(f"settle.max_time = {s.max_time!r}: must be at least {SETTLE_CHECK_INTERVAL:g} s "
                        "(settling tests for its end once per millisecond)")
    if s.rigid_phases and scene.gravity.schedule != "shake":
        problems.append(f"settle.rigid_phases = {s.rigid_phases!r}: the fall and shake phases exist with "
                        f"gravity.schedule = 'shake' only (it is {scene.gravity.schedule!r}); use bed.grains_rigid "
                        "for rigid grains throughout")
    if s.rigid_penalty_scale is not None and not s.rigid_phases:
        problems.append(f"settle.rigid_penalty_scale = {s.rigid_penalty_scale!r}: applies during settle.rigid_phases, "
                        "which is empty: list the phases to settle with rigid grains and the soft penalty")
    if s.min_time is not None and s.min_time > s.max_time:
        problems.append(f"settle.min_time = {s.min_time!r}: must not exceed settle.max_time = {s.max_time!r}")
    o, r = scene.outputs, scene.run
    if o.track_interval > r.duration:  # the stop tests run once per track sample: the run would overshoot
        problems.append(f"outputs.track_interval = {o.track_interval!r}: must not exceed run.duration = {r.duration!r} s "
                        "(the run is checked for its end once per track sample)")
    p = scene.projectile
    if p.aim_x is not None and not (0 < p.aim_x < scene.bed.width):
        problems.append(f"projectile.aim_x = {p.aim_x!r}: must be inside the bin, in (0, {scene.bed.width!r})")
    if p.start_x is not None and p.aim_x is not None:
        problems.append(f"projectile.start_x = {p.start_x!r} and projectile.aim_x = {p.aim_x!r}: give one of them "
                        "(start_x fixes where the shot leaves, aim_x where it meets the surface)")
    if p.start_x is not None and not (0 < p.start_x < scene.bed.width):
        problems.append(f"projectile.start_x = {p.start_x!r}: must be inside the bin, in (0, {scene.bed.width!r})")
    return problems


# ----- dict / TOML ---------------------------------------------------------

def to_dict(scene: Any) -> dict:
    """The scene as nested dicts (None values left out)."""
    out = {}
    for f in fields(scene):
        v = getattr(scene, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif v is not None:
            out[f.name] = v
    return out


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def differences(given: Scene, stored: Scene, ignore: tuple[str, ...] = ()) -> list[str]:
    """The fields where ``given`` differs from ``stored``, one ``"path = value (the file has
    value)"`` each, sorted by path; fields in ``ignore`` are left out."""
    a, b = _flat(to_dict(given)), _flat(to_dict(stored))
    return [f"{k} = {a.get(k)!r} (the file has {b.get(k)!r})" for k in sorted(set(a) | set(b))
            if k not in ignore and a.get(k) != b.get(k)]


_SKIP = object()  # a sub-table that could not be read (its problem recorded): keep the default


def _convert(path: str, hint: Any, value: Any, problems: list[str]) -> Any:
    """`value` as the field's type, or a problem recorded."""
    origin = get_origin(hint)
    args = get_args(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            problems.append(f"{path} = {value!r}: must be a table")
            return _SKIP
        return _from_dict(hint, value, path + ".", problems)
    if origin is not None and type(None) in args:  # Optional[X]
        if value is None:
            return None
        inner = [a for a in args if a is not type(None)][0]
        return _convert(path, inner, value, problems)
    if hint is bool:
        if not isinstance(value, bool):
            problems.append(f"{path} = {value!r}: must be true or false")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            problems.append(f"{path} = {value!r}: must be an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f"{path} = {value!r}: must be a number")
            return value
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            problems.append(f"{path} = {value!r}: must be a string")
        return value
    if origin is list:
        if not isinstance(value, list):
            problems.append(f"{path} = {value!r}: must be a list")
        return value
    return value


def _from_dict(cls: type, data: dict, prefix: str, problems: list[str]):
    hints = get_type_hints(cls)
    names = [f.name for f in fields(cls)]
    for key in data:
        if key not in names:
            problems.append(f"{prefix}{key}: unknown key (allowed: {', '.join(names)})")
    kwargs = {}
    for f in fields(cls):
        if f.name in data:
            value = _convert(prefix + f.name, hints[f.name], data[f.name], problems)
            if value is _SKIP or (value is None and dataclasses.is_dataclass(hints[f.name])):
                continue  # an unreadable sub-table (its problem recorded): keep the default
            kwargs[f.name] = value
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            problems.append(f"{prefix}{f.name}: missing (required)")
    try:
        return cls(**kwargs)
    except TypeError:
        return None


def from_dict(data: dict, base: Scene | None = None) -> Scene:
    """A validated scene from nested dicts; keys not given keep the values of `base`
    (default: the ``paper`` scene). A ``fidelity`` key sets the knobs of its preset
    (:data:`FIDELITY`) that `data` does not set. Raises :class:`SceneError` listing every problem."""
    merged = _merge(to_dict(base if base is not None else Scene()), _with_fidelity(data))
    problems: list[str] = []
    scene = _from_dict(Scene, merged, "", problems)
    if scene is not None:
        # Range checks too, except for the fields already reported.
        reported = {p.split(" ")[0].rstrip(":") for p in problems}
        problems += [p for p in check(scene) if p.split(" ")[0] not in reported]
    if problems:
        raise SceneError(problems)
    return scene


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def from_toml(text: str, base: Scene | None = None) -> Scene:
    """A validated scene from TOML text (see :func:`from_dict`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError([f"TOML syntax: {e}"]) from None
    preset_name = data.pop("preset", None)
    if preset_name is not None and base is None:
        base = preset(preset_name)
    return from_dict(data, base)


def load(path_or_preset: str) -> Scene:
    """A scene from a TOML file, or a preset name (``paper``, ``small``)."""
    if path_or_preset in PRESETS:
        return preset(path_or_preset)
    try:
        with open(path_or_preset, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise SceneError([f"scene {path_or_preset!r}: not a preset ({', '.join(PRESETS)}) and not a readable file ({e.strerror})"]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError([f"{path_or_preset}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start}); "
                          "scene files are UTF-8 TOML"]) from None
    try:
        return from_toml(text)
    except SceneError as e:
        raise SceneError([f"{path_or_preset}: {p}" for p in e.problems]) from None


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(scene: Scene) -> str:
    """The scene as TOML text that :func:`from_toml` reads back to an equal scene."""
    lines: list[str] = []

    def table(name: str, d: dict):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        if name:
            lines.append(f"\n[{name}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs.items():
            table(f"{name}.{k}" if name else k, v)

    table("", to_dict(scene))
    return "\n".join(lines).lstrip("\n") + "\n"
