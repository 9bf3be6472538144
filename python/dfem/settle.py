"""Settling a bed: pour, fall, shake, rest; write the settled bed.

The protocol follows the reference study: grains poured on a lattice fall and
settle under gravity; then the shake of Table 2 (its rows from 0.3 s on, started
once the poured bed has come to rest); then the run goes on until the bed stays
at rest. "At rest" is measured, not assumed: the rms grain speed
``sqrt(sum m v^2 / sum m)`` below ``settle.rest_speed`` for ``settle.hold_time``.
The run ends at rest (after ``settle.min_time``, by default the end of the
gravity schedule) or at ``settle.max_time``, and says which.

With a constant gravity schedule there is no shake; with a table schedule the
table runs from t = 0 and the rest test starts after its last row.

Rigid grains on demand (docs/settling.md): the phases in ``settle.rigid_phases``
("fall", "shake") run with rigid grains (and ``settle.rigid_contact_resolution``
steps per contact, ``settle.rigid_penalty_scale`` times the penalty); the grains turn
deformable when the first phase not listed begins, the penalty is ramped back over
``PENALTY_RAMP``, and the bed must come to rest again. ``bed.grains_rigid`` keeps them
rigid throughout.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .analysis.geometry import inside_bin
from .bed import bulk_packing, lattice_top, pour, surface_profile
from .io import RunWriter, check_resumable, open_run, repair_truncated
from .model import ModelInfo
from .progress import Interruptible, Progress
from .scene import SETTLE_CHECK_INTERVAL, Scene, from_toml, to_toml
from .simulation import (bin_obstacles, contact_penalty_scale, engine_summary, file_kept_on_stop, gravity_rows, make_simulation,
                         material_rows, next_frame_time, record_frame, resumed_scene, set_grains_rigid, started)

CHECK_INTERVAL = SETTLE_CHECK_INTERVAL  # s, how often the rest test looks at the bed
#: a grain faster than this many times the rest threshold is reported as one of the bed's
#: fast grains (the summary's ``fast_grains``, and the reason of a settle cut at max_time)
FAST_GRAIN = 10.0


def bed_model(scene: Scene) -> ModelInfo:
    """Topology of the poured bed of `scene` (grains only, tall walls for pouring)."""
    nodes, tris = pour(scene)
    n = len(tris)
    names, ov, on, op = bin_obstacles(scene, lattice_top(scene) + scene.bed.spacing())
    return ModelInfo(
        nodes0=nodes,
        triangles=tris,
        quads=np.zeros((0, 4), dtype=np.int64),
        triangle_body=np.arange(n, dtype=np.int64),
        quad_body=np.zeros(0, dtype=np.int64),
        body_material=np.zeros(n, dtype=np.int64),
        body_role=np.zeros(n, dtype=np.int8),
        materials=material_rows(scene),
        obstacle_names=names,
        obstacle_vertices=ov,
        obstacle_normal=on,
        obstacle_point=op,
        thickness=1.0,
        bin_width=scene.bed.width,
        bin_depth=scene.bed.depth,
        projectile_body=-1,
        projectile_radius=0.0,
    )


def _bed_masses(sim: _core.Simulation, masses: np.ndarray, width: float | None) -> np.ndarray:
    """`masses` (kg per m of thickness) with the nodes outside the bin's walls at 0."""
    return masses if width is None else np.where(inside_bin(sim.positions, (0.0, width, -math.inf)), masses, 0.0)


def rms_speed(sim: _core.Simulation, masses: np.ndarray, width: float | None = None) -> float:
    """sqrt(sum m |v|^2 / sum m) over the nodes, m/s; given the bin's `width` (m), over the
    nodes between its walls only: a grain thrown over a wall falls for ever and is no
    longer the bed whose rest is awaited."""
    v = sim.velocities
    masses = _bed_masses(sim, masses, width)
    return math.sqrt(float((masses * (v * v).sum(axis=1)).sum() / masses.sum()))


def fast_grains(sim: _core.Simulation, masses: np.ndarray, triangles: np.ndarray, width: float, speed: float) -> tuple[int, float]:
    """The grains in the bin faster than `speed` (m/s, the rms over each grain's nodes), and
    their share of the bed's sum of m |v|^2: a bed that will not come to rest is often held
    up by a few rattlers (grains rocking between two supports; docs/settling.md)."""
    v = sim.velocities
    mv2 = _bed_masses(sim, masses, width) * (v * v).sum(axis=1)
    grain_mv2, grain_m = mv2[triangles].sum(axis=1), masses[triangles].sum(axis=1)
    fast = grain_mv2 > grain_m * speed * speed
    total = float(mv2.sum())
    return int(fast.sum()), float(grain_mv2[fast].sum() / total) if total > 0.0 else 0.0


@dataclass
class _Phase:
    """Where the protocol is: "fall", "shake", "final" or "unload", and its clocks (s)."""

    name: str
    rest_since: float = math.nan
    shake_start: float = math.nan
    fall_end: float = math.nan
    unload_start: float = math.nan
    deformable_from: float = math.nan  #: when rigid grains turned deformable
    penalty_from: float = math.nan  #: when the soft settling penalty began its ramp back


def grains_rigid_in(scene: Scene, phase: str) -> bool:
    """Whether the grains are rigid during settling phase `phase` of `scene`."""
    return scene.bed.grains_rigid or phase in scene.settle.rigid_phases


def contact_resolution(scene: Scene, rigid: bool) -> float:
    """Steps per contact duration with rigid (`rigid`) or deformable grains."""
    r = scene.settle.rigid_contact_resolution
    return r if rigid and r is not None else scene.numerics.contact_resolution


UNLOAD_RAMP = 0.02  # s, gravity ramp of the unloading phase
#: s, over which a soft settling penalty (``settle.rigid_penalty_scale``) is raised back to the
#: scene's, geometrically, one stage per rest test: about a dozen periods of the bed's slowest
#: vertical mode at the soft penalty (estimated at 0.8 ms for the shipped bed at 0.1), so the
#: bed lifts off its deeper overlaps instead of being thrown up by them (docs/settling.md)
PENALTY_RAMP = 0.01


def penalty_scale(scene: Scene, base: float, phase: _Phase, t: float) -> float:
    """The contact penalty (``numerics.penalty_scale`` units) at time `t` (s) of settling
    phase `phase`: `base` (the scene's) times ``settle.rigid_penalty_scale`` during the
    phases in ``settle.rigid_phases``, raised back to `base` over ``PENALTY_RAMP`` from
    ``phase.penalty_from``."""
    f = scene.settle.rigid_penalty_scale
    if f is None or f == 1.0:
        return base
    if phase.penalty_from != phase.penalty_from:  # not ramping yet: still in a listed phase
        return base * f if phase.name in scene.settle.rigid_phases else base
    x = min(1.0, max(0.0, (t - phase.penalty_from) / PENALTY_RAMP))
    return base if x >= 1.0 else base * f ** (1.0 - x)


def _unload_rows(scene: Scene, start: float) -> list[tuple[float, float]]:
    """Gravity ramped from its final value to that over the mass scaling, from `start` (s).

    With densities scaled by s, a bed at rest under g / s carries exactly the true
    weight, so the state is in equilibrium once the true densities and g are restored
    (as the impact does). Without it the bed springs up, releasing (s - 1) / s of its
    contact energy: the paper bed moved 83 um (median) in 11 ms. Unloading is not
    free either: the friction locked in under s times the weight now exceeds the
    Coulomb limit at some contacts, and the bed creeps (reported as its final rms speed).
    """
    g = scene.gravity.rows()[-1][1]
    return [(start, g), (start + UNLOAD_RAMP, g / scene.settle.mass_scaling)]


def _gravity_plan(scene: Scene) -> tuple[str, list[tuple[float, float]]]:
    g = scene.gravity
    if g.schedule == "shake":
        return "fall", [(0.0, g.rows()[0][1])]
    return "final", g.rows()


def _shake_rows(scene: Scene) -> list[tuple[float, float]]:
    """The shake of Table 2 from its first change on, starting at 0."""
    rows = scene.gravity.rows()
    t0 = rows[1][0]
    return [(t - t0, a) for t, a in rows[1:]]


def settle(scene: Scene, path: str | Path, *, quiet: bool = False, resume: bool = False) -> dict:
    """Pours, settles and writes the bed of `scene` to `path` (an HDF5 bed file,
    see docs/file-format.md); returns the summary that is also stored in the file.

    With ``resume``, continues an interrupted settling from the file's last checkpoint;
    `scene` must then equal the file's (but for the thread count), or RunFileError names
    the fields that differ.
    """
    scene.validate()
    path = Path(path)
    wall0 = time.monotonic()
    if resume:
        repair_truncated(path)
        with open_run(path) as old:
            state, cp = check_resumable(old, "bed")
            scene = resumed_scene(path, scene, from_toml(old.scene_text))
            model = old.model
        writer = RunWriter.append(path, "bed")
        writer.truncate_after_step(int(cp["step"]))
        phase = _Phase(str(cp["phase"]), float(cp["rest_since"]), float(cp["shake_start"]), float(cp["fall_end"]),
                       float(cp.get("unload_start", math.nan)), float(cp.get("deformable_from", math.nan)),
                       float(cp.get("penalty_from", math.nan)))
    else:
        model = bed_model(scene)
        writer = RunWriter(
            path, "bed", to_toml(scene), model, scene.bed.seed,
            stress=scene.effects.stress_output, strain=scene.effects.stress_output, contacts=scene.effects.contact_output,
        )
        phase = _Phase(_gravity_plan(scene)[0])
    s = scene.settle
    grains_rigid = grains_rigid_in(scene, phase.name)
    base_penalty = contact_penalty_scale(scene, model)
    # A resumed run starts where its checkpoint was: the penalty of that time (see below).
    penalty_now = penalty_scale(scene, base_penalty, phase, float(cp["time"]) if resume else 0.0)
    sim = started(writer, lambda: make_simulation(model, scene, mass_scaling=s.mass_scaling, ledger_interval=s.ledger_interval,
                                                  grains_rigid=grains_rigid,
                                                  config={"contact_resolution": contact_resolution(scene, grains_rigid),
                                                          "penalty_scale": penalty_now}))
    kind, rows = _gravity_plan(scene)
    fall_min = math.sqrt(2.0 * lattice_top(scene) / max(scene.gravity.g, 1e-9))
    if phase.name == "shake" or (phase.name == "final" and kind == "fall"):
        rows = [(t + phase.shake_start, a) for t, a in _shake_rows(scene)]
    elif phase.name == "unload":
        rows = _unload_rows(scene, phase.unload_start)
    sim.set_gravity(*gravity_rows(rows))
    if resume:
        sim.load_state(state)
    schedule_end = rows[-1][0]
    min_time = s.min_time if s.min_time is not None else schedule_end
    masses = sim.node_masses
    progress = Progress(f"settle {scene.name} ({len(model.triangles)} grains)", s.max_time, quiet, upper_bound=True)

    def write_checkpoint(frame: int) -> None:
        writer.append_energies(sim.energy_history(clear=True))
        writer.write_checkpoint(sim.save_state(), sim.time, sim.step_count, frame, phase=phase.name, rest_since=phase.rest_since,
                                shake_start=phase.shake_start, fall_end=phase.fall_end, unload_start=phase.unload_start,
                                deformable_from=phase.deformable_from, penalty_from=phase.penalty_from, check_steps=check_steps,
                                next_frame=next_frame)

    def phase_begins() -> None:
        # When a phase not in settle.rigid_phases begins, rigid grains turn deformable
        # (unstrained, motion and contacts kept) and a soft settling penalty starts its ramp
        # back; the bed must then come to rest again.
        nonlocal grains_rigid
        if grains_rigid and not grains_rigid_in(scene, phase.name):
            set_grains_rigid(sim, model, False)
            sim.set_contact_resolution(contact_resolution(scene, False))
            grains_rigid, phase.deformable_from, phase.rest_since = False, sim.time, math.nan
        if penalty_now != base_penalty and phase.penalty_from != phase.penalty_from and phase.name not in s.rigid_phases:
            phase.penalty_from, phase.rest_since = sim.time, math.nan

    def ramp_penalty(t: float) -> bool:
        """Sets the penalty of time `t`; whether it is being raised back (the ramp)."""
        nonlocal penalty_now
        p = penalty_scale(scene, base_penalty, phase, t)
        if p != penalty_now:
            sim.set_penalty_scale(p)
            penalty_now = p
        return penalty_now != base_penalty and phase.penalty_from == phase.penalty_from

    def write_frame() -> int:
        return record_frame(writer, sim, scene)

    # The rest test runs every `check_steps` steps (fixed for the run: a resumed run
    # checks and writes frames at exactly the steps an uninterrupted one would).
    if resume:
        check_steps, next_frame = int(cp["check_steps"]), float(cp["next_frame"])
    else:
        check_steps = max(1, round(CHECK_INTERVAL / sim.dt))
        next_frame = s.frame_interval
        write_checkpoint(write_frame())
    reason = None
    with file_kept_on_stop(writer, sim, write_checkpoint, write_frame), Interruptible() as stop:
        while reason is None:
            stop.absorb(sim.step, check_steps, progress=lambda st, t, dt: progress.update(st, t, dt, phase.name), every=check_steps)
            t = sim.time
            speed = rms_speed(sim, masses, scene.bed.width)
            # Landing is judged at rest_speed, the finished bed at final_rest_speed. An unloaded
            # (mass-scaled) bed ends at rest_speed too: the unloading makes frictional contacts
            # slip and it creeps for a long time (the paper bed: about 2e-4 m/s rms 0.25 s later).
            strict = phase.name == "final" and s.mass_scaling == 1.0
            threshold = s.final_rest_speed if strict else s.rest_speed
            # While gravity is being ramped down, or the penalty up, the bed is not at rest,
            # whatever its speed. The penalty is set here, before any checkpoint of this
            # test, so that a resumed run starts with the one its checkpoint ran on.
            unloading = phase.name == "unload" and t < rows[-1][0]
            ramping = ramp_penalty(t)
            at_rest = speed < threshold and not unloading and not ramping
            phase.rest_since = (phase.rest_since if phase.rest_since == phase.rest_since else t) if at_rest else math.nan
            rested = at_rest and t - phase.rest_since >= s.hold_time
            if phase.name == "fall" and ((rested and t >= fall_min) or t >= fall_min + 1.0):
                phase = _Phase("shake", math.nan, t, t)
                phase_begins()
                rows = [(r + t, a) for r, a in _shake_rows(scene)]
                sim.set_gravity(*gravity_rows(rows))
                schedule_end = rows[-1][0]
                min_time = s.min_time if s.min_time is not None else schedule_end
            elif phase.name == "shake" and t >= schedule_end:
                # The final rest is held at final_rest_speed from here: time spent below the
                # shake's looser rest_speed does not count toward it.
                phase.name, phase.rest_since = "final", math.nan
                phase_begins()
            elif phase.name == "final" and rested and t >= min_time and s.mass_scaling > 1.0:
                phase.name, phase.unload_start, phase.rest_since = "unload", t, math.nan
                rows = _unload_rows(scene, t)
                sim.set_gravity(*gravity_rows(rows))
            elif phase.name in ("final", "unload") and rested and t >= min_time:
                under = f" after unloading to g / {s.mass_scaling:g} (the true weight)" if phase.name == "unload" else ""
                reason = f"bed at rest{under}: rms grain speed {speed:.2e} m/s < {threshold:g} m/s for {s.hold_time:g} s"
            if reason is None and t >= s.max_time:
                n, share = fast_grains(sim, masses, model.triangles, scene.bed.width, FAST_GRAIN * threshold)
                reason = (f"max_time {s.max_time:g} s reached (rms grain speed {speed:.2e} m/s; {n} grains faster than "
                          f"{FAST_GRAIN * threshold:g} m/s carry {100.0 * share:.0f} % of its kinetic energy)")
            if t >= next_frame or reason is not None:
                next_frame = next_frame_time(t, next_frame, s.frame_interval)
                write_checkpoint(write_frame())
            if stop.requested and reason is None:
                raise stop.exception()
    vertices = sim.positions[model.triangles]
    centroids = vertices.mean(axis=1)
    fast_speed = FAST_GRAIN * s.final_rest_speed
    n_fast, fast_share = fast_grains(sim, masses, model.triangles, scene.bed.width, fast_speed)
    x, y = surface_profile(vertices, scene.bed.width, scene.bed.grain.size)
    summary = {
        "kind": "bed",
        "scene": scene.name,
        "seed": scene.bed.seed,
        "grains": int(len(model.triangles)),
        "stop_reason": reason,
        "simulated_time_s": sim.time,
        "steps": sim.step_count,
        "wall_time_s": time.monotonic() - wall0,
        "dt_s": sim.dt,
        "stable_step": dict(sim.stable_step),
        "mass_scaling": s.mass_scaling,
        "phases": {"fall_end_s": phase.fall_end, "shake_start_s": phase.shake_start, "unload_start_s": phase.unload_start,
                   "deformable_from_s": phase.deformable_from, "penalty_ramp_from_s": phase.penalty_from},
        "grains_rigid": bool(scene.bed.grains_rigid),
        "rigid_phases": list(scene.settle.rigid_phases),
        "rigid_penalty_scale": scene.settle.rigid_penalty_scale,
        "bulk_packing": bulk_packing(vertices, scene.bed.width, scene.bed.grain.size),
        "surface": {"x_m": x.tolist(), "y_m": y.tolist(), "mean_m": float(np.nanmean(y)), "min_m": float(np.nanmin(y)), "max_m": float(np.nanmax(y))},
        # Escaped grains (centroid beyond a wall or below the floor); resting wall contact
        # overlaps of a fraction of a micron do not count.
        "grains_outside_bin": int(((centroids[:, 0] < 0.0) | (centroids[:, 0] > scene.bed.width) | (centroids[:, 1] < 0.0)).sum()),
        "deepest_wall_overlap_m": float(max(0.0, -vertices[..., 0].min(), vertices[..., 0].max() - scene.bed.width, -vertices[..., 1].min())),
        **engine_summary(sim),
        "ns_per_grain_step": 1e9 * sum(sim.stats["times"].values()) / max(1, len(model.triangles) * sim.step_count),
        "rms_grain_speed_m_s": rms_speed(sim, masses, scene.bed.width),
        "fast_grains": {"speed_m_s": fast_speed, "count": n_fast, "share_of_kinetic_energy": fast_share},
    }
    writer.write_summary(summary)
    writer.set_status("complete", reason)
    writer.close()
    progress.done(reason)
    return summary
