"""From a scene and a topology to an engine :class:`dfem._core.Simulation`.

One place decides how scene fields map to the engine: materials and their
pairs, bodies and flags, the bin's obstacles (always in the order floor, left
wall, right wall, so contact history keyed on obstacle indices survives from a
settled bed to its impacts), and the numerical configuration.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from . import _core
from .model import ModelInfo
from .progress import Terminated, stops_ignored
from .projectile import mesh, mesh_mass_properties
from .scene import Scene

GRAIN_MATERIAL, DISK_MATERIAL, OBSTACLES = 0, 1, 2
WALL_THICKNESS = 0.02  # m, bin walls are boxes this thick (far thicker than any overlap)


def engine_config(scene: Scene, ledger_interval: int | None = None) -> dict:
    """The engine configuration dict of `scene` (see ``dfem._core.CONFIG_KEYS``); the ledger
    records every `ledger_interval` steps (default: the scene's impact outputs)."""
    n, e = scene.numerics, scene.effects
    return {
        "thickness": 1.0,
        "dt_safety": n.dt_safety,
        "penalty_scale": n.penalty_scale,
        "contact_resolution": n.contact_resolution,
        "element_law": n.element_law,
        "threads": n.threads or os.cpu_count() or 1,
        "max_penetration_fraction": n.max_penetration_fraction,
        "bulk_viscosity_linear": n.bulk_viscosity_linear,
        "hourglass_coefficient": n.hourglass_coefficient,
        "hourglass_damping": n.hourglass_damping,
        "local_damping": n.local_damping,
        "narrow_phase": n.narrow_phase,
        "ledger_interval": ledger_interval or scene.outputs.ledger_interval,
        "friction": e.friction,
        "contact_damping": e.contact_damping,
        "bulk_viscosity": e.bulk_viscosity,
        "hourglass": e.hourglass,
        "gravity": e.gravity,
        "energy_ledger": e.energy_ledger,
    }


def material_rows(scene: Scene, mass_scaling: float = 1.0) -> np.ndarray:
    """(2, 3) rows (density, E, nu) of the grain (density times `mass_scaling`) and the disk."""
    g, d = scene.materials.grain, scene.materials.disk
    return np.array([[g.density * mass_scaling, g.youngs_modulus, g.poisson_ratio], [d.density, d.youngs_modulus, d.poisson_ratio]])


def bin_obstacles(scene: Scene, wall_height: float) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """The bin as (names, vertices (3, 4, 2), normals (3, 2), points (3, 2)): a floor
    half-plane at y = 0 and two wall boxes from the floor to `wall_height` (m)."""
    w, t = scene.bed.width, WALL_THICKNESS
    nan4 = np.full((4, 2), np.nan)
    box = lambda x0, x1: np.array([[x0, -t], [x1, -t], [x1, wall_height], [x0, wall_height]])  # noqa: E731
    vertices = np.stack([nan4, box(-t, 0.0), box(w, w + t)])
    normals = np.array([[0.0, 1.0], [np.nan, np.nan], [np.nan, np.nan]])
    points = np.array([[0.0, 0.0], [-t, -t], [w, -t]])
    return ["floor", "left_wall", "right_wall"], vertices, normals, points


def contact_penalty_scale(scene: Scene, model: ModelInfo) -> float:
    """The contact stiffness a simulation of `model` runs with, as a multiple of 0.1 E t
    (see ``numerics.penalty_scale``): the scene's, or, for a model with the projectile
    (an impact), more when the launch is fast or the
    materials soft enough that the disk would sink into the first grain it meets by more
    than ``numerics.impact_overlap`` of the median grain's inradius.

    The estimate is the undamped point-mass one: the disk at speed v meeting one free
    grain of mass m (the pair's reduced mass mu) through the linear penalty k overlaps it
    by v sqrt(mu / k), so the penalty that keeps that overlap at f r is
    k = mu (v / (f r))^2. The grains behind the first one make the real overlap larger
    (about 1.4 times, measured on the small bed at 20-50 m/s), which the default
    f = 0.1 of the inradius leaves well inside the engine's limit (max_penetration_fraction).
    Stiffer contact costs steps: the stable increment falls as 1/sqrt(penalty)."""
    n = scene.numerics
    if n.impact_overlap == 0 or model.projectile_body < 0 or len(model.triangles) == 0:
        return n.penalty_scale
    x = model.nodes0[model.triangles]  # (grains, 3, 2) reference shapes
    e1, e2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    perimeter = np.linalg.norm(x - np.roll(x, -1, axis=1), axis=2).sum(axis=1)
    inradius, area = float(np.median(2.0 * area / perimeter)), float(np.median(area))
    g, d = scene.materials.grain, scene.materials.disk
    t = float(model.thickness)
    m = g.density * area * t
    big_m, _, _ = mesh_mass_properties(*mesh(scene, (0.0, 0.0)), d.density, t)  # the disk's mesh, not pi r^2
    mu = m * big_m / (m + big_m)
    k1 = 0.1 * 2.0 * g.youngs_modulus * d.youngs_modulus / (g.youngs_modulus + d.youngs_modulus) * t
    needed = mu * (scene.projectile.speed / (n.impact_overlap * inradius)) ** 2 / k1
    return max(n.penalty_scale, needed)


def make_simulation(model: ModelInfo, scene: Scene, *, mass_scaling: float = 1.0, ledger_interval: int | None = None,
                    config: dict | None = None, grains_rigid: bool | None = None) -> _core.Simulation:
    """An engine simulation of `model` with the scene's materials, contact pairs,
    bin, effects and numerics (gravity left at the engine default; set it after);
    `config` overrides engine options (``dfem._core.CONFIG_KEYS``, e.g. a fixed ``dt``);
    rigid grains if `grains_rigid` (default: ``scene.bed.grains_rigid``). The penalty is
    :func:`contact_penalty_scale`'s: raised for a fast or soft impact."""
    m = scene.materials
    pairs = np.array(
        [
            [GRAIN_MATERIAL, GRAIN_MATERIAL, m.friction, m.restitution],
            [GRAIN_MATERIAL, DISK_MATERIAL, m.friction, m.restitution],
            [DISK_MATERIAL, DISK_MATERIAL, m.friction, m.restitution],
            [GRAIN_MATERIAL, OBSTACLES, m.wall_friction, m.wall_restitution],
            [DISK_MATERIAL, OBSTACLES, m.wall_friction, m.wall_restitution],
        ]
    )
    body_material = np.where(model.body_role == 1, DISK_MATERIAL, GRAIN_MATERIAL)
    rigid = (model.body_role == 1) & bool(scene.projectile.rigid)
    g, d = scene.materials.grain, scene.materials.disk
    materials = (f"materials.grain.youngs_modulus = {g.youngs_modulus:g} Pa, density = {g.density:g}; "
                 f"materials.disk.youngs_modulus = {d.youngs_modulus:g} Pa, density = {d.density:g}")
    try:
        config = {"penalty_scale": contact_penalty_scale(scene, model), **(config or {})}
        sim = _new_engine(model, scene, mass_scaling, ledger_interval, config, pairs, body_material, rigid)
    except ValueError as e:
        if str(e).startswith("time_step_collapse"):  # name the scene's fields too
            raise ValueError(f"stable time step: {e} ({materials})") from None
        raise
    for k, name in enumerate(model.obstacle_names):
        if np.isfinite(model.obstacle_normal[k]).all():
            sim.add_half_plane(name, tuple(model.obstacle_point[k]), tuple(model.obstacle_normal[k]))
        else:
            sim.add_polygon(name, model.obstacle_vertices[k])
    if scene.bed.grains_rigid if grains_rigid is None else grains_rigid:
        set_grains_rigid(sim, model, True)
    if not (math.isfinite(sim.dt) and sim.dt > 0.0):  # a run could never advance (and would divide by it)
        st = dict(sim.stable_step)
        raise ValueError(
            f"stable time step dt = {sim.dt:g} s (element limit {st.get('element', float('nan')):g} s at element "
            f"{st.get('element_index', '?')}, contact limit {st.get('contact', float('nan')):g} s): the materials are "
            f"out of reach ({materials})")
    return sim


def set_grains_rigid(sim: _core.Simulation, model: ModelInfo, rigid: bool) -> None:
    """Makes the grains of `model` rigid or deformable from the next step on, motion kept
    (see ``Simulation.set_body_rigid``); the projectile keeps its own."""
    mask = np.array(sim.body_rigid, dtype=bool)
    mask[model.body_role == 0] = rigid
    sim.set_body_rigid(mask)


def _new_engine(model, scene, mass_scaling, ledger_interval, config, pairs, body_material, rigid) -> _core.Simulation:
    m = scene.materials
    return _core.Simulation(
        model.nodes0,
        materials=material_rows(scene, mass_scaling),
        body_material=body_material,
        triangles=model.triangles,
        triangle_body=model.triangle_body,
        quads=model.quads,
        quad_body=model.quad_body,
        body_rigid=rigid,
        interactions=pairs,
        friction=m.friction,
        restitution=m.restitution,
        config={**engine_config(scene, ledger_interval), **(config or {})},
    )


def started(writer, make: Callable[[], _core.Simulation]) -> _core.Simulation:
    """``make()``, the engine of a run whose file `writer` is open; if the engine refuses the
    model (ValueError), the file is marked ``"failed: <why>"`` and closed before re-raising."""
    try:
        return make()
    except ValueError as e:
        writer.set_status(f"failed: {e}", "the engine refused the model")
        writer.close()
        raise


def resumed_scene(path, given: Scene | None, stored: Scene) -> Scene:
    """The scene a resumed run of `path` goes on with: the file's own (`stored`), with the
    thread count of `given` (threads do not change the results). RunFileError naming every
    field where `given` (the caller's scene; None: no wish) differs from the file's."""
    from .io import RunFileError
    from .scene import differences

    if given is None:
        return stored
    diff = differences(given, stored, ignore=("numerics.threads",))
    if diff:
        more = f" and {len(diff) - 6} more" if len(diff) > 6 else ""
        raise RunFileError(f"--resume {path}: the options differ from the file's: {'; '.join(diff[:6])}{more}; "
                           "resume with the run's own options, or start a new run with another output path")
    scene = stored.copy()
    scene.numerics.threads = given.numerics.threads
    return scene


def gravity_rows(rows: list[tuple[float, float]], shift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(times (k,), accelerations (k, 2)) from (time, vertical) rows shifted by `shift` s."""
    t = np.array([r[0] + shift for r in rows], dtype=float)
    a = np.array([[0.0, r[1]] for r in rows], dtype=float)
    return t, a


def record_frame(writer, sim: _core.Simulation, scene: Scene) -> int:
    """Writes the engine's current state as a frame of `writer` (an :class:`dfem.io.RunWriter`),
    with stress/strain and contacts when the scene's outputs ask for them; returns its index."""
    stress = strain = contacts = None
    if scene.effects.stress_output:
        stress, strain = sim.element_stress_strain()
    if scene.effects.contact_output:
        contacts = sim.contacts()
    return writer.write_frame(sim.time, sim.step_count, sim.positions, sim.velocities, stress=stress, strain=strain, contacts=contacts)


def next_frame_time(t: float, next_frame: float, interval: float) -> float:
    """The first time after `t` (s) on the frame grid ``next_frame + k * interval``."""
    return next_frame + interval * max(1, math.floor((t - next_frame) / interval) + 1)


def engine_summary(sim: _core.Simulation) -> dict:
    """The engine's part of a run summary: deepest overlap over the smaller inradius, wall time
    per phase (s), at the last step the candidate pairs, contact points and the run's list
    builds, memory by part (bytes), and the energy ledger (J)."""
    st = sim.stats
    return {
        "max_overlap_fraction": float(st["max_depth_fraction_run"]),
        "engine_time_s": dict(st["times"]),
        "engine_contacts": {k: int(st[k]) for k in ("pairs", "contact_points", "builds")},
        "engine_memory_bytes": dict(sim.memory),
        "energies": dict(sim.energies),
    }


@contextmanager
def file_kept_on_stop(writer, sim: _core.Simulation, write_checkpoint: Callable[[int], None],
                      write_frame: Callable[[], int], flush: Callable[[], None] = lambda: None) -> Iterator[None]:
    """Runs the body of a settle or impact loop so that a stop leaves its file readable.

    Ctrl-C or SIGTERM: a checkpoint at the last frame, status "running" (resumable). A run
    failure: `flush` (buffered samples), the energies so far and the failing state as
    a last frame to look at, status "failed: ...". Both close `writer` and re-raise.
    """
    try:
        yield
    except KeyboardInterrupt as e:
        how = "terminated (SIGTERM)" if isinstance(e, Terminated) else "interrupted"
        with stops_ignored():  # a burst of signals must not cut the checkpoint short
            write_checkpoint(max(writer.n_frames - 1, 0))
            writer.set_status("running", f"{how} at t = {sim.time:.6g} s (resume with --resume)")
            writer.close()
        raise
    except _core.SimulationError as e:
        flush()
        writer.append_energies(sim.energy_history(clear=True))
        write_frame()
        writer.set_status(f"failed: {e}", f"run failure at step {e.step}")
        writer.close()
        raise
