"""One impact into a settled bed.

Loads the bed's settled state (never re-settles it), finds the free surface under
the aim point, places the projectile on its path (by default the ballistic path
that reaches the aim point with the requested speed and angle at first contact,
see :mod:`dfem.projectile`), launches it (initial velocity, or a body impulse over
``launch_duration``) under constant gravity, and runs until the impact class is
decided or ``run.duration`` (the maximum) is reached. The disk's flight (an
impulse launch's impulse included) is computed in closed form until it comes
within ``run.approach_gap`` of the bed or the bin (``run.ballistic_approach``;
the bed is held as its file has it meanwhile), and the engine starts there, its
clock at that time: the track holds the flight's closed-form samples from t = 0,
frame 0 is at the flight's end. The projectile track is
recorded densely (``outputs.track_interval``), frames at ``outputs.frame_interval``;
frame 0 is the bed before the impact. A track sample is in contact when the disk touches
grains at that instant or has touched something since the last sample (its velocity
changed by more than gravity's and the launch's: a touch shorter than a sample).

The run ends early, with the class resolved (the rules of
:mod:`dfem.analysis.classify`, with the same thresholds):

- at rest: speed and spin times radius below ``CLASS_REST_FROUDE`` sqrt(g r)
  (0.05 sqrt(g r)), held for ``run.rest_time`` after the first contact;
- left the bin: the disk entirely outside the bin's width, or more than ten
  diameters above its walls;
- ricochet: a contact-free flight of at least ``CLASS_FLIGHT_SAMPLES`` samples
  after the first contact that has travelled ``CLASS_RICOCHET_TRAVEL`` r or
  whose bottom is ``CLASS_RICOCHET_CLEARANCE`` r above the pre-impact surface.

Each can be switched off (``run.stop_at_rest``, ``run.stop_when_left``,
``run.stop_at_ricochet``). A run that reaches ``run.duration`` first is
classified ``unresolved`` in its summary, with the reason.

The bed is the bed: an impact scene whose grain material, friction or
restitution (``materials.grain.*``, ``materials.friction``,
``materials.restitution``, ``materials.wall_friction``,
``materials.wall_restitution``) differs from the bed file's is refused (settle a
bed with those materials); its geometry (``bed``) is always the bed file's.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from pathlib import Path

import numpy as np

from . import _core
from .bed import clear_flight, first_touch, surface_height, surface_profile, touch_height
from .io import RunFileError, RunWriter, check_resumable, open_run, repair_truncated
from .model import ModelInfo
from .progress import Interruptible, Progress
from .analysis import defaults as class_defaults
from .analysis.classify import classify_impact
from .analysis.geometry import free_surface_profile, inside_bin
from .analysis.track import Track, penetration
from .projectile import Launch, ballistic_state, impact_gravity, launch, mesh, outline
from .scene import Scene, from_toml, to_toml
from .settle import rms_speed
from .simulation import (bin_obstacles, contact_penalty_scale, engine_summary, file_kept_on_stop, make_simulation, next_frame_time,
                         record_frame, resumed_scene, set_grains_rigid, started)

REST_FACTOR = class_defaults.CLASS_REST_FROUDE  # of sqrt(g r): the analysis' "at rest"
LEFT_BIN = "projectile left the bin"  #: the stop reason of a run that ended with the disk out of the bin
#: m/s: a change of the disk's velocity between two track samples beyond gravity's (and the
#: launch's) that marks a contact between them (free flight changes it by rounding, 1e-14)
KICK_SPEED = 1e-6

#: Scene fields that make the bed what it is at rest: an impact scene must not change them.
BED_MATERIAL_FIELDS = (
    "materials.grain.density", "materials.grain.youngs_modulus", "materials.grain.poisson_ratio",
    "materials.friction", "materials.restitution", "materials.wall_friction", "materials.wall_restitution",
)


def check_bed_materials(scene: Scene, bed_scene: Scene, bed_path: str | Path = "the bed") -> None:
    """Raises ValueError naming every field of :data:`BED_MATERIAL_FIELDS` where the impact `scene`
    differs from the scene the bed was settled with (`bed_scene`), with both values."""
    def get(sc, path):
        obj = sc
        for part in path.split("."):
            obj = getattr(obj, part)
        return obj

    diffs = [f"{f} = {get(scene, f)!r} (the bed has {get(bed_scene, f)!r})" for f in BED_MATERIAL_FIELDS
             if get(scene, f) != get(bed_scene, f)]
    if diffs:
        raise ValueError(
            f"{bed_path}: the impact scene changes the bed's materials: {'; '.join(diffs)}. A bed rests under its own "
            "materials and is not re-settled for an impact: settle a bed with these materials (dfem settle with "
            "the same [materials]) and fire into it, or leave these fields as the bed's")


def impact_model(bed_model: ModelInfo, scene: Scene, start: tuple[float, float], wall_height: float) -> ModelInfo:
    """The bed's topology plus the projectile (its nodes and quads appended, one body)."""
    nodes, quads = mesh(scene, start)
    nb = bed_model.nodes0.shape[0]
    n_bodies = len(bed_model.body_role)
    names, ov, on, op = bin_obstacles(scene, wall_height)
    return ModelInfo(
        nodes0=np.vstack([bed_model.nodes0, nodes]),
        triangles=bed_model.triangles,
        quads=np.asarray(quads, dtype=np.int64) + nb,
        triangle_body=bed_model.triangle_body,
        quad_body=np.full(len(quads), n_bodies, dtype=np.int64),
        body_material=np.append(bed_model.body_material, 1),
        body_role=np.append(bed_model.body_role, 1).astype(np.int8),
        materials=bed_model.materials,
        obstacle_names=names,
        obstacle_vertices=ov,
        obstacle_normal=on,
        obstacle_point=op,
        thickness=bed_model.thickness,
        bin_width=bed_model.bin_width,
        bin_depth=bed_model.bin_depth,
        projectile_body=n_bodies,
        projectile_radius=0.5 * scene.projectile.diameter,
    )


def aimed(scene: Scene, vertices, aim_x: float, to_first_touch: bool = True) -> tuple[Launch, float, float, float]:
    """The launch of a shot at aim point `aim_x` (m) on the bed of grain `vertices` (m):
    its plan, the surface height there (the analysis' zero of depths), and the disk
    centre's height and x where it touches the grains, m.

    With ``launch_at = "contact"`` and `to_first_touch`, the touch is where the disk's own
    polygon (its mesh, inside the circle) first meets a grain along the path: a grain
    standing up before the aim point is met earlier, a hollow later. Each move translates
    the path; repeated until the planned touch is the first one. Without it the touch is
    the disk above the aim point, whatever the path meets before."""
    r = 0.5 * scene.projectile.diameter
    surface_y = surface_height(vertices, aim_x, scene.bed.width)
    touch_y = touch_height(vertices, aim_x, r)
    plan = launch(scene, surface_y, touch_y, aim_x=aim_x)
    touch_x = aim_x
    if scene.projectile.launch_at == "contact" and to_first_touch:
        disk = outline(scene)
        for _ in range(20):
            u = first_touch(vertices, plan.touch, plan.touch_velocity, plan.gravity, plan.flight_time, disk)
            if abs(u) * scene.projectile.speed < 1e-7:
                break
            (touch_x, touch_y), _ = ballistic_state(plan.touch, plan.touch_velocity, plan.gravity, u)
            plan = launch(scene, surface_y, touch_y, touch_x, aim_x)
    return plan, surface_y, touch_y, touch_x


def aim_from_start(scene: Scene, vertices) -> tuple[float, tuple[Launch, float, float, float]]:
    """The aim point (m) of a shot that leaves from ``projectile.start_x``, and its
    :func:`aimed` launch. Such a shot is not moved to its first touch: like the reference
    study's, it meets whatever lies on its path (a grain standing up before the aim point
    is met a little earlier, at a speed and angle the run's summary reports). Its start is
    then the aim point less a run that depends on the launch alone (speed, angle, gravity,
    start_height), not on the surface: one probe measures it. Raises ValueError when the
    path meets the surface outside the bin."""
    p, width = scene.projectile, scene.bed.width
    r = 0.5 * p.diameter
    if p.start_x - r < 0.0:
        raise ValueError(f"projectile.start_x = {p.start_x!r}: puts the disk outside the bin (its left edge at "
                         f"{p.start_x - r:.4f} m < 0): start it at least one radius ({r:g} m) from the left wall")

    def shot_at(aim: float):
        if not 0.0 < aim < width:
            raise ValueError(
                f"projectile.start_x = {p.start_x!r} at projectile.angle_deg = {p.angle_deg!r}: the path meets the surface "
                f"at x = {aim:.4f} m, outside the bin (0, {width:g}) m; start further left or steepen the angle")
        return aimed(scene, vertices, aim, to_first_touch=False)

    probe = p.start_x + p.start_height / math.tan(math.radians(p.angle_deg))  # the straight path's aim
    aim = probe + p.start_x - shot_at(probe)[0].start[0]
    return aim, shot_at(aim)


def impulse_duration(scene: Scene) -> float | None:
    """The launch impulse's duration (s), or None for a velocity launch."""
    p = scene.projectile
    return p.launch_duration if p.launch == "impulse" else None


def free_flight(plan: Launch, t: float, launch_duration: float | None = None) -> tuple[tuple[float, float], tuple[float, float]]:
    """Centre (m) and velocity (m/s) of the disk `t` (s) after its launch from ``plan.start``
    under ``plan.gravity``: a velocity launch's free flight, or with `launch_duration` (s) an
    impulse launch's (from rest, ``plan.acceleration`` and gravity during the impulse, then free).
    Both exact: every node of the disk takes the same acceleration, so it moves rigidly."""
    (x0, y0), g = plan.start, plan.gravity
    if launch_duration is None:
        (vx, vy), ax, ay = plan.velocity, 0.0, 0.0
    else:
        (vx, vy), (ax, ay) = (0.0, 0.0), plan.acceleration
        tl = min(t, launch_duration)
        x0, y0 = x0 + 0.5 * ax * tl * tl, y0 + 0.5 * (ay - g) * tl * tl
        vx, vy = ax * tl, (ay - g) * tl
        t, ax, ay = t - tl, 0.0, 0.0
    return (x0 + vx * t, y0 + vy * t - 0.5 * g * t * t), (vx, vy - g * t)


def closed_form_flight(scene: Scene, plan: Launch, vertices) -> float:
    """How much of the disk's flight (s from its launch) an impact computes in closed form
    (``run.ballistic_approach``): until the disk comes within ``run.approach_gap`` of a grain or
    the bin (:func:`dfem.bed.clear_flight`, the bed held as settled), at most until its centre
    would reach the floor or ``run.duration``; an impulse launch's impulse first, then its free
    flight. 0 with ``ballistic_approach`` off. A disk whose every node takes the same
    acceleration needs no engine: it moves rigidly and unstrained, so only the bed's own
    residual motion is left out."""
    run, p = scene.run, scene.projectile
    if not run.ballistic_approach:
        return 0.0
    g, r, disk, width, gap = plan.gravity, 0.5 * p.diameter, outline(scene), scene.bed.width, run.approach_gap
    impulse = impulse_duration(scene)
    t0 = 0.0
    if impulse is not None:  # the impulse, from rest under its load and gravity
        t0 = min(impulse, run.duration)
        ax, ay = plan.acceleration
        t = clear_flight(vertices, plan.start, (0.0, 0.0), (ax, ay - g), disk, width, gap, t0)
        if t < t0:
            return t
    start, v0 = free_flight(plan, t0, impulse)
    y0, vy = start[1], v0[1]
    if g > 0.0:
        to_floor = (vy + math.sqrt(max(vy * vy + 2.0 * g * (y0 - r), 0.0))) / g
    else:
        to_floor = (y0 - r) / -vy if vy < 0.0 else math.inf
    t_max = min(run.duration - t0, to_floor)
    return t0 + clear_flight(vertices, start, v0, (0.0, -g), disk, width, gap, t_max)


def held_since(since: float, t: float, holds: bool) -> float:
    """When a condition that holds at time `t` (s) began: `since` if it already held
    (not NaN), else `t`; NaN when it does not hold."""
    if not holds:
        return math.nan
    return t if math.isnan(since) else since


def impact(bed_path: str | Path, path: str | Path, scene: Scene | None = None, *, quiet: bool = False, resume: bool = False) -> dict:
    """Fires the projectile of `scene` (default: the bed's own scene) into the
    settled bed of `bed_path` and writes the impact file `path`; returns its summary.

    With ``resume``, continues an interrupted impact from its last checkpoint; a `scene`
    given then must equal the file's (but for the thread count), or RunFileError names
    the fields that differ.
    """
    wall0 = time.monotonic()
    path = Path(path)
    if resume:
        repair_truncated(path)
        with open_run(path) as old:
            state, cp = check_resumable(old, "impact")
            scene = resumed_scene(path, scene, from_toml(old.scene_text))
            model = old.model
            track_attrs = dict(old.track.attrs) if old.track is not None else {}
            bed_quality = {k: old.attrs[k] for k in ("bed_mass_scaling", "bed_rms_speed_m_s") if k in old.attrs}
            vertices = old.grain_vertices(0)  # the bed before the impact: the pre-impact surface
        if "surface_y" not in track_attrs or "surface_top" not in cp:
            raise RunFileError(f"{path}: impact file without /track surface_y or checkpoint surface_top: cannot resume")
        writer = RunWriter.append(path, "impact")
        writer.truncate_after_step(int(cp["step"]))
        first_contact = float(cp.get("first_contact", math.nan))
        rest_since = float(cp.get("rest_since", math.nan))
        surface_y, top = float(track_attrs["surface_y"]), float(cp["surface_top"])
        free_run, free_x0 = int(cp.get("free_run", 0)), float(cp.get("free_x0", math.nan))
        decided_at, decided = float(cp.get("decided_at", math.nan)), str(cp.get("decided", ""))
        bed_rest_since = float(cp.get("bed_rest_since", math.nan))
        # the sample before the checkpoint, for the contact test of the next one
        last = ([float(cp["last_t"]), (float(cp["last_vx"]), float(cp["last_vy"]))] if "last_t" in cp else [])
    else:
        last = []
        if Path(bed_path).exists() and path.exists() and os.path.samefile(bed_path, path):
            raise RunFileError(f"-o {path}: is the input bed file; choose another output path")
        with open_run(bed_path) as bed:
            if bed.kind != "bed":
                raise RunFileError(f"{bed_path}: is a {bed.kind!r} file, expected a settled bed")
            if bed.checkpoint is None or not str(bed.attrs.get("status", "")).startswith("complete"):
                raise ValueError(f"{bed_path}: the bed is not settled (status {bed.attrs.get('status')!r}); run `dfem settle` to the end")
            bed_scene = from_toml(bed.scene_text)
            state, _ = bed.checkpoint
            bed_model = bed.model
            vertices = bed.grain_vertices(-1)
            seed = int(bed.attrs.get("seed", 0))
            bed_summary = bed.summary
            if not isinstance(bed_summary, dict):
                raise RunFileError(f"{bed_path}: a complete bed file without its /summary: settle it again")
            bed_quality = {"bed_mass_scaling": float(bed_summary.get("mass_scaling", 1.0)),
                           "bed_rms_speed_m_s": float(bed_summary.get("rms_grain_speed_m_s", math.nan))}
        scene = (scene or bed_scene).copy()
        # The bed is what it is: its geometry comes from the bed file, and its materials must be the bed's.
        check_bed_materials(scene, bed_scene, bed_path)
        scene.bed = bed_scene.bed
        scene.validate()
        if bed_quality["bed_mass_scaling"] > 1.0:
            warnings.warn(
                f"{bed_path}: settled with mass scaling {bed_quality['bed_mass_scaling']:g}; at the true density it is not "
                f"quite still (rms grain speed {bed_quality['bed_rms_speed_m_s']:.1e} m/s at the end of settling), so strain "
                "and skin-zone results include the bed's own motion: settle with mass_scaling = 1 for those",
                RuntimeWarning, stacklevel=2)
        r = 0.5 * scene.projectile.diameter
        if scene.projectile.start_x is not None:
            aim_x, (plan, surface_y, touch_y, touch_x) = aim_from_start(scene, vertices)
        else:
            aim_x = scene.projectile.aim_x if scene.projectile.aim_x is not None else 0.5 * scene.bed.width
            plan, surface_y, touch_y, touch_x = aimed(scene, vertices, aim_x)
        _, prof = surface_profile(vertices, scene.bed.width)
        top = float(np.max(prof))
        clear_y = touch_height(vertices, plan.start[0], r)  # the lowest the disk's centre can be there
        if plan.start[1] < clear_y:
            raise ValueError(
                f"projectile start ({plan.start[0]:.4f}, {plan.start[1]:.4f}) m puts the disk "
                f"{clear_y - plan.start[1]:.4f} m into the bed: raise projectile.start_height, aim elsewhere "
                "(projectile.aim_x) or steepen projectile.angle_deg")
        flight = closed_form_flight(scene, plan, vertices)
        impulse = impulse_duration(scene)
        start, _ = free_flight(plan, flight, impulse)
        model = impact_model(bed_model, scene, start, top + scene.bed.wall_margin)
        writer = RunWriter(
            path, "impact", to_toml(scene), model, seed,
            attrs={"bed_source": str(bed_path), "bed_source_abs": os.path.abspath(bed_path), **bed_quality},
            stress=scene.effects.stress_output, strain=scene.effects.stress_output, contacts=scene.effects.contact_output,
            compression=scene.outputs.compression, compression_level=scene.outputs.compression_level,
        )
        track_attrs = dict(radius=r, angle_deg=scene.projectile.angle_deg, speed=scene.projectile.speed, aim_x=aim_x,
                           surface_y=surface_y, touch_y=touch_y, touch_x=touch_x, launch=scene.projectile.launch,
                           launch_at=scene.projectile.launch_at, start_x=float(plan.start[0]), flight_closed_form_s=flight)
        writer.set_track_attrs(**track_attrs)
        first_contact, rest_since = math.nan, math.nan
        free_run, free_x0 = 0, math.nan
        decided_at, decided, bed_rest_since = math.nan, "", math.nan
    grains_rigid = scene.bed.grains_rigid if scene.run.grains_rigid is None else scene.run.grains_rigid
    sim = started(writer, lambda: make_simulation(model, scene, grains_rigid=grains_rigid))
    p = scene.projectile
    pb = int(model.projectile_body)
    r = 0.5 * p.diameter
    g = impact_gravity(scene)
    sim.set_gravity([0.0], [[0.0, -g]])
    # the same plan on resume: it depends on the scene, surface_y and the touch point only
    plan = (launch(scene, surface_y, track_attrs.get("touch_y"), track_attrs.get("touch_x"), track_attrs.get("aim_x"))
            if resume else launch(scene, surface_y, touch_y, touch_x, aim_x))
    if resume:
        if p.launch == "impulse":
            sim.add_body_load(pb, plan.acceleration, 0.0, p.launch_duration)
        sim.load_state(state)
    else:
        sim.load_state(state, allow_extension=True)
        set_grains_rigid(sim, model, grains_rigid)  # the bed's state holds its own rigid set
        # The engine starts where the flight in closed form ends, with the disk's velocity there
        # (an impulse still acting then acts for the rest of its duration).
        sim.set_start_time(flight)
        sim.set_body_velocity(pb, free_flight(plan, flight, impulse)[1])
        if p.launch == "impulse":
            sim.add_body_load(pb, plan.acceleration, 0.0, p.launch_duration)
    o, run = scene.outputs, scene.run
    bed_masses = np.where(np.isin(np.asarray(sim.node_body), np.flatnonzero(model.body_role == 0)), sim.node_masses, 0.0)
    v_rest = REST_FACTOR * math.sqrt(max(g, 1e-12) * r)
    pre_surface = free_surface_profile(vertices, 0.0, scene.bed.width)
    n_flight = class_defaults.CLASS_FLIGHT_SAMPLES
    ric_travel, ric_clear = class_defaults.CLASS_RICOCHET_TRAVEL * r, class_defaults.CLASS_RICOCHET_CLEARANCE * r
    rows: dict[str, list] = {k: [] for k in ("time", "position", "velocity", "spin", "in_contact", "contact_force")}

    def sample() -> tuple[bool, float, float]:
        _, _, c = sim.body_properties(pb)
        v, w = sim.body_motion(pb)
        f, n_grains, n_walls = sim.body_contact_force(pb)
        t = sim.time
        # In contact: touching grains now, or touched since the last sample (a touch shorter than
        # a sample changes the disk's momentum by more than gravity and the launch would).
        touching = n_grains > 0
        if not touching and last and not (p.launch == "impulse" and last[0] < p.launch_duration):
            (t0, v0) = last
            touching = math.hypot(v[0] - v0[0], v[1] - v0[1] + g * (t - t0)) > KICK_SPEED
        last[:] = [t, v]
        rows["time"].append(t)
        rows["position"].append(c)
        rows["velocity"].append(v)
        rows["spin"].append(w)
        rows["in_contact"].append(touching)
        rows["contact_force"].append(f)
        return touching, math.hypot(*v), abs(w) * r

    def flush_track() -> None:
        if rows["time"]:
            writer.append_track({k: np.asarray(v) for k, v in rows.items()})
            for v in rows.values():
                v.clear()

    def write_checkpoint(frame: int) -> None:
        flush_track()
        writer.append_energies(sim.energy_history(clear=True))
        writer.write_checkpoint(sim.save_state(), sim.time, sim.step_count, frame, first_contact=first_contact,
                                rest_since=rest_since, surface_top=top, sample_steps=sample_steps, next_frame=next_frame,
                                free_run=free_run, free_x0=free_x0, decided_at=decided_at, decided=decided,
                                bed_rest_since=bed_rest_since, last_t=last[0], last_vx=last[1][0], last_vy=last[1][1])

    def write_frame() -> int:
        return record_frame(writer, sim, scene)

    # Samples every `sample_steps` steps (fixed for the run, so a resumed run samples
    # and writes frames at exactly the steps an uninterrupted one would).
    if resume:
        sample_steps, next_frame = int(cp["sample_steps"]), float(cp["next_frame"])
    else:
        sample_steps = max(1, round(o.track_interval / sim.dt))
        next_frame = o.frame_interval * (math.floor(flight / o.frame_interval) + 1)
        # The flight in closed form, sampled as the engine would have: free, no contact.
        for t in np.arange(0.0, flight, o.track_interval):
            c, v = free_flight(plan, float(t), impulse)
            for k, val in (("time", float(t)), ("position", c), ("velocity", v), ("spin", 0.0), ("in_contact", False),
                           ("contact_force", (0.0, 0.0))):
                rows[k].append(val)
        sample()
        write_checkpoint(write_frame())
    progress = Progress(f"impact {p.angle_deg:g} deg {p.speed:g} m/s", run.duration, quiet, upper_bound=True)
    reason = None
    with file_kept_on_stop(writer, sim, write_checkpoint, write_frame, flush_track), Interruptible() as stop:
        while reason is None:
            stop.absorb(sim.step, sample_steps, progress=lambda st, t, dt: progress.update(st, t, dt), every=sample_steps)
            touching, speed, spin = sample()
            t = sim.time
            if touching and first_contact != first_contact:
                first_contact = t
            resting = first_contact == first_contact and speed < v_rest and spin < v_rest
            rest_since = held_since(rest_since, t, resting)
            cx, cy = rows["position"][-1]
            # The current contact-free run after the first contact (a flight once it is n_flight samples long).
            if first_contact == first_contact and not touching:
                free_run += 1
                if free_run == 1:
                    free_x0 = cx
            else:
                free_run, free_x0 = 0, math.nan
            flying = free_run >= n_flight
            clearance = cy - r - float(pre_surface(cx)) if flying else -math.inf
            if not decided:  # once decided, only the bed's rest is awaited (below)
                if run.stop_at_rest and resting and t - rest_since >= run.rest_time:
                    reason = f"projectile at rest (speed < {v_rest:.3g} m/s) for {run.rest_time:g} s"
                elif run.stop_when_left and (cx - r > scene.bed.width or cx + r < 0.0 or cy - r > top + 10 * p.diameter):
                    reason = LEFT_BIN
                elif run.stop_at_ricochet and flying and (abs(cx - free_x0) >= ric_travel or clearance >= ric_clear):
                    reason = (f"ricochet: airborne for {abs(cx - free_x0) / r:.3g} r, bottom {clearance / r:.3g} r "
                              "above the pre-impact surface")
            if run.bed_rest_speed is not None and (reason is not None or decided):
                # Decided: go on until the bed is at rest (its last frame is what the analysis reads).
                if not decided:
                    decided_at, decided, reason = t, reason, None
                bed_speed = rms_speed(sim, bed_masses, scene.bed.width)
                bed_rest_since = held_since(bed_rest_since, t, bed_speed < run.bed_rest_speed)
                if t - bed_rest_since >= run.rest_time:  # False while NaN (not at rest)
                    reason = f"{decided}; then the bed at rest (rms grain speed {bed_speed:.2e} m/s < {run.bed_rest_speed:g} m/s)"
            if reason is None and t >= run.duration:
                reason = (f"{decided}; duration {run.duration:g} s reached before the bed came to rest" if decided
                          else f"duration {run.duration:g} s reached")
            if t >= next_frame or reason is not None:
                next_frame = next_frame_time(t, next_frame, o.frame_interval)
                write_checkpoint(write_frame())
            if stop.requested and reason is None:
                raise stop.exception()
    with open_run(path) as done:
        tr = done.track
        balance = done.energies.get("balance_relative")
    # The class is read from the track up to its decision (the bed's rest may come later).
    if decided:
        keep = np.asarray(tr["time"]) <= decided_at + 1e-12
        tr = {k: np.asarray(v)[keep] for k, v in tr.items()}
    summary = _impact_summary(scene, sim, tr, plan, pre_surface, first_contact, decided or reason, time.monotonic() - wall0,
                              contact_penalty_scale(scene, model))
    summary["stop_reason"] = reason
    summary["decided_at_s"] = decided_at if decided else None
    summary["flight_closed_form_s"] = float(track_attrs.get("flight_closed_form_s", 0.0))
    summary["class_decided_by"] = decided or None
    summary["bed_rms_speed_at_end_m_s"] = rms_speed(sim, bed_masses, scene.bed.width)
    out_of_bin = (bed_masses > 0) & ~inside_bin(sim.positions, (0.0, scene.bed.width, -math.inf))
    summary["grains_out_of_bin"] = int(np.unique(np.asarray(sim.node_body)[out_of_bin]).size)
    summary["energy_balance_relative_max"] = float(np.nanmax(balance)) if balance is not None and len(balance) else None
    summary.update(bed_quality)
    writer.write_summary(summary)
    writer.set_status("complete", reason)
    writer.close()
    progress.done(reason)
    return summary


def contact_velocity(time, position, velocity, in_contact, touch_y: float, g: float) -> tuple[float, tuple[float, float]]:
    """Time (s) and velocity (m/s) of the first contact, from a sampled free flight.

    time (n,) s, position (n, 2) m (disk centre), velocity (n, 2) m/s, in_contact (n,) bool;
    touch_y : m, centre height at which the disk touches the surface; g : m/s^2 (along -y).
    The last sample without contact is advanced ballistically to the time its centre reaches
    `touch_y`, clamped to the interval up to the first sample in contact (the contact began
    somewhere in it): the velocity before any deceleration. (NaN, (NaN, NaN)) without contact.
    """
    hit = np.flatnonzero(np.asarray(in_contact, dtype=bool))
    if hit.size == 0:
        return math.nan, (math.nan, math.nan)
    b = int(hit[0])
    if b == 0:
        return float(time[0]), (float(velocity[0][0]), float(velocity[0][1]))
    a = b - 1
    (ya, vxa, vya), span = (float(position[a][1]), float(velocity[a][0]), float(velocity[a][1])), float(time[b] - time[a])
    # ya + vya s - g s^2 / 2 = touch_y: the first non-negative root
    if g > 0.0:
        disc = vya * vya + 2.0 * g * (ya - touch_y)
        s = (vya + math.sqrt(disc)) / g if disc >= 0.0 else span
    else:
        s = (touch_y - ya) / vya if vya < 0.0 else span
    s = min(max(s, 0.0), span)
    return float(time[a]) + s, (vxa, vya - g * s)


def _finite_or_none(v) -> float | None:
    return float(v) if np.isfinite(v) else None


def _impact_summary(scene: Scene, sim: _core.Simulation, track: dict, plan: Launch, pre_surface, first_contact: float,
                    reason: str, wall: float, penalty: float) -> dict:
    r = 0.5 * scene.projectile.diameter
    p = scene.projectile
    pos = np.asarray(track["position"])
    vel = np.asarray(track["velocity"])
    contact = np.asarray(track["in_contact"], dtype=bool)
    g = plan.gravity
    touch_y = plan.touch[1] if math.isfinite(plan.touch[1]) else plan.surface_y + r
    t_c, v_in = contact_velocity(track["time"], pos, vel, contact, touch_y, g)
    if not contact.any():
        v_in = (float(vel[-1, 0]), float(vel[-1, 1]))
    speed_in = math.hypot(*v_in)
    angle_in = math.degrees(math.atan2(-v_in[1], v_in[0]))
    tr = Track(np.asarray(track["time"]), pos, vel, np.asarray(track["spin"]), contact,
               np.asarray(track["contact_force"]), r)
    bed_x = (0.0, scene.bed.width)
    cls = classify_impact(tr, pre_surface, gravity=max(g, 1e-12), rest_time=scene.run.rest_time, left_bin=reason == LEFT_BIN,
                          bed_x=bed_x)
    history_balance = float(sim.energies.get("balance_relative", float("nan")))
    return {
        "kind": "impact",
        "angle_deg": p.angle_deg,
        "speed_m_s": p.speed,
        "launch": p.launch,
        "launch_at": p.launch_at,
        # v / sqrt(g r); None without gravity (no Froude scaling exists then)
        "froude": p.speed / math.sqrt(scene.gravity.g * r) if scene.gravity.g > 0 else None,
        "surface_y_m": plan.surface_y,
        "start_m": [float(plan.start[0]), float(plan.start[1])],
        "start_gap_m": float(plan.start_gap),
        "first_contact_s": None if first_contact != first_contact else first_contact,
        # the velocity just before the first contact (the last free sample advanced ballistically)
        "contact_time_s": None if t_c != t_c else t_c,
        "speed_at_contact_m_s": speed_in,
        "angle_at_contact_deg": angle_in,
        "impact_velocity_m_s": [float(v_in[0]), float(v_in[1])],
        "impact_angle_deg": angle_in,
        "class": cls.label,
        "class_reason": cls.reason,
        "class_provisional": cls.provisional,
        "n_hops": cls.n_hops,
        "crater_depth_m": cls.max_depth,
        "final_velocity_m_s": [float(vel[-1, 0]), float(vel[-1, 1])],
        "final_position_m": [float(pos[-1, 0]), float(pos[-1, 1])],
        # below the pre-impact free surface under the disk's centre (the same zero as crater_depth_m
        # and the analysis' transient crater depth: over the bed only), not clamped at zero
        "deepest_bottom_below_surface_m": _finite_or_none(np.max(penetration(tr, pre_surface, bed_x))),
        "stop_reason": reason,
        "simulated_time_s": sim.time,
        "steps": sim.step_count,
        "wall_time_s": wall,
        "dt_s": sim.dt,
        "stable_step": dict(sim.stable_step),
        "energy_balance_relative": history_balance,
        # the contact stiffness the impact ran with, as a multiple of 0.1 E t (simulation.contact_penalty_scale)
        "penalty_scale": penalty,
        **engine_summary(sim),
    }
