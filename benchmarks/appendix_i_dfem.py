"""The dfem half of the reference study's Appendix I: an impact into a bed of disk grains.

The same case as benchmarks/appendix_i_lammps.py (its constants, pour, settle rule,
launch and crater measures are imported from there), run in dfem: each grain a disk
grain (a rigid body of one inscribed triangle touching others through its circle;
2D masses, pi r^2 rho t, and inertia m r^2 / 2), the projectile dfem's deformable disk
of 32 CPE4R quads, dfem's contact law (penalty, dashpot, Coulomb friction) for every
pair and the walls. So the two runs differ in the contact law and in the masses (LAMMPS
uses spheres), not in the bed protocol. The study lowered its LAMMPS projectile's
density "to ensure the same projectile-to-grain mass ratio": dfem's projectile gets
that mass ratio too, the LAMMPS run's sphere ratio (D/d)^3 rho_p/rho_g, which in 2D
takes a density rho_p D/d (3,654 kg/m^3; ``--projectile-density`` sets another, e.g.
541.7 for the same density and a 2D mass ratio of 9.5 instead of 64). With ``--triangles`` the bed is the same number
of dfem's 3 mm right-triangle grains instead (equal area: the disk's diameter is that of
the triangle's area), poured in the same lattice: what grain shape does, in one code.

What in the projectile holds its energy can be varied for the impact alone (the bed is settled
as always, so the same seed gives the same bed): ``--rigid-projectile``, ``--projectile-modulus``,
``--disk-level`` (mesh refinement), ``--impact-config KEY=VALUE`` (an engine setting, e.g.
``hourglass_damping=1``); ``--aim-offset`` shifts the aim for a replicate on the same bed.

Writes benchmarks/results/appendix_i_dfem[_triangles][_<variant>...][_<tag>].{json,csv,png}: wall
times, steps, dt, the projectile's kinetic energy from the first contact, the surface
before and after, crater and mound, and (when its JSON of the same tag exists) the
LAMMPS run overlaid on the figure.

    python benchmarks/appendix_i_dfem.py [--quick] [--triangles] [--threads 2] [--rigid-projectile]
        [--projectile-modulus PA] [--disk-level N] [--impact-config KEY=VALUE] [--aim-offset M] [--replot STEM]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import appendix_i_lammps as ai  # noqa: E402
import lammps_bed as lb  # noqa: E402

RESULTS = ai.RESULTS
LEG = 3e-3  # m, the triangle grain of --triangles (its area is the disk's)
GRAIN, PROJECTILE = 0, 1  # dfem material indices


def pour(n: int, width: float, d: float, seed: int):
    """The LAMMPS run's pour (lb.lattice_pour) for grains `d` (m) across (a triangle: its
    circumscribed circle about the centroid), and a turn for each (a third draw).
    Returns (centres (n, 2) m, velocities (n, 2) m/s, angles (n,) rad)."""
    rng = np.random.default_rng(seed)
    xy, v = lb.lattice_pour(n, width, d, rng)
    return xy, v, rng.uniform(0.0, 2 * math.pi, n)


def grain_mesh(centres: np.ndarray, turn: np.ndarray, r: float, triangles: bool):
    """Nodes (3 n, 2) and triangles (n, 3): a disk grain's inscribed triangle, or the right triangle
    of legs LEG turned by `turn` with its centroid at the centre."""
    if triangles:
        local = np.array([[0.0, 0.0], [LEG, 0.0], [0.0, LEG]]) - LEG / 3.0
    else:
        a = np.pi / 2 + np.arange(3) * 2 * np.pi / 3
        local = r * np.column_stack([np.cos(a), np.sin(a)])
    c, s = np.cos(turn), np.sin(turn)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    nodes = centres[:, None, :] + np.einsum("nij,kj->nki", rot, local)
    return nodes.reshape(-1, 2), np.arange(3 * len(centres)).reshape(-1, 3)


def simulation(nodes, tris, n_grains: int, r: float, disks: bool, threads: int, projectile=None, density: float = ai.PROJECTILE.density,
               rigid_projectile: bool = False, modulus: float = ai.PROJECTILE.youngs_modulus, config=None):
    """The engine simulation of the grains (and the projectile's quads, one body: deformable, or
    rigid if `rigid_projectile`; `density` kg/m^3 and Young's `modulus` Pa) in the bin; `config`:
    engine settings (`dfem._core` Config keys) on top of the thread count."""
    from dfem import _core

    quads, qbody, body_material = np.zeros((0, 4), np.int64), np.zeros(0, np.int64), np.zeros(n_grains, np.int64)
    rigid = np.full(n_grains, disks)
    radius = np.full(n_grains, r if disks else 0.0)
    if projectile is not None:
        pn, pq = projectile
        quads, qbody = pq + len(nodes), np.full(len(pq), n_grains)
        nodes = np.vstack([nodes, pn])
        body_material = np.append(body_material, PROJECTILE)
        rigid, radius = np.append(rigid, rigid_projectile), np.append(radius, 0.0)
    g, p = ai.GRAIN, ai.PROJECTILE
    mats = np.array([[g.density, g.youngs_modulus, g.poisson_ratio], [density, modulus, p.poisson_ratio]])
    sim = _core.Simulation(nodes, mats, body_material, triangles=tris, triangle_body=np.arange(n_grains), quads=quads,
                           quad_body=qbody, body_rigid=rigid, friction=ai.FRICTION, restitution=ai.RESTITUTION,
                           config={"threads": threads, **(config or {})}, disk_radius=radius)
    return sim


def add_bin(sim, width: float) -> None:
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    sim.add_half_plane("left", (0.0, 0.0), (1.0, 0.0))
    sim.add_half_plane("right", (width, 0.0), (-1.0, 0.0))


def grain_centres(sim, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 2) m and centre velocities (n, 2) m/s of the grains (the means of their three nodes)."""
    x = np.asarray(sim.positions)[: 3 * n].reshape(n, 3, 2).mean(axis=1)
    v = np.asarray(sim.velocities)[: 3 * n].reshape(n, 3, 2).mean(axis=1)
    return x, v


def settle(sim, n: int, rest_speed: float, max_time: float, chunk_time: float = 2e-3, min_time=None, log=None) -> dict:
    """The LAMMPS run's settle rule (lb.settle_loop), checked every `chunk_time` s."""

    def advance() -> float:
        w = time.perf_counter()
        sim.run_until(sim.time + chunk_time)
        return time.perf_counter() - w

    def rms() -> float:
        v = grain_centres(sim, n)[1]
        return float(math.sqrt(np.mean(np.sum(v * v, axis=1))))

    s0 = sim.step_count
    out = lb.settle_loop(advance, rms, lambda: sim.time, top=float(grain_centres(sim, n)[0][:, 1].max()), gravity=9.81,
                         rest_speed=rest_speed, min_time=min_time, max_time=max_time, log=log)
    return out | {"steps": sim.step_count - s0}


def profile(sim, n: int, r: float, width: float, vertices: bool, max_speed: float = math.inf):
    """The surface: max grain top per column (disks: lb.surface_profile; triangles: dfem's upper
    envelope of the grains' edges, dfem.bed.surface_profile, on the same columns)."""
    x, v = grain_centres(sim, n)
    keep = np.hypot(*v.T) < max_speed
    if vertices:
        from dfem.bed import surface_profile

        xs, ys = surface_profile(np.asarray(sim.positions)[: 3 * n].reshape(n, 3, 2)[keep], width, ai.COLUMN)
        return np.asarray(xs), np.asarray(ys)
    return lb.surface_profile(x[keep, 0], x[keep, 1], np.full(int(keep.sum()), r), width, ai.COLUMN)


def touch_height(sim, n: int, r: float, x: float, radius: float, triangles: bool) -> float:
    """The lowest centre height (m) of a disk of `radius` above x clearing every grain (triangles:
    their edges, dfem.bed.touch_height)."""
    if triangles:
        from dfem.bed import touch_height as edges_touch

        return edges_touch(np.asarray(sim.positions)[: 3 * n].reshape(n, 3, 2), x, radius)
    return lb.disk_touch_height(grain_centres(sim, n)[0], r, x, radius)


def first_below(t: np.ndarray, ke: np.ndarray) -> dict:
    """The first time (s) the kinetic energy falls below 1e-3 and 1e-4 of ke[0] (None if never)."""
    out = {}
    for f in (1e-3, 1e-4):
        k = np.flatnonzero(ke < f * ke[0])
        out[f"{f:g}"] = float(t[k[0]]) if len(k) else None
    return out


def main(argv=None) -> int:
    from dfem import _core

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ai.bed_arguments(ap)
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--triangles", action="store_true", help="dfem's 3 mm right-triangle grains instead of disks")
    ap.add_argument("--projectile-density", type=float, default=None,
                    help="kg/m^3 (default: the LAMMPS run's projectile-to-grain mass ratio in 2D, rho_p D / d)")
    ap.add_argument("--rigid-projectile", action="store_true",
                    help="the projectile's quads one rigid body (no vibration of its own); output tagged 'rigidp'")
    ap.add_argument("--projectile-modulus", type=float, default=ai.PROJECTILE.youngs_modulus,
                    help=f"Pa, the deformable projectile's Young's modulus (default {ai.PROJECTILE.youngs_modulus:g}, the "
                         "LAMMPS run's; the contact penalty follows the softer of the pair); output tagged 'E<value>'")
    ap.add_argument("--disk-level", type=int, default=0,
                    help="the projectile mesh's refinement level (0: 32 quads, 16 outline segments; each level x4 quads, "
                         "x2 segments); output tagged 'L<level>'")
    ap.add_argument("--impact-config", metavar="KEY=VALUE", action="append", default=[],
                    help="an engine setting for the impact only (the settle is unchanged), e.g. hourglass_damping=0.5; "
                         "repeatable; output tagged with each")
    ap.add_argument("--aim-offset", type=float, default=0.0,
                    help="m, the aim point's shift from the bin's middle (a replicate of the impact on the same bed); "
                         "output tagged 'aim<mm>mm'")
    ap.add_argument("--relax-max", type=float, default=ai.RELAX_MAX,
                    help=f"s of relaxing after the stop before the surface is taken (default {ai.RELAX_MAX:g}; "
                         "a short one takes the surface with thrown grains still flying)")
    ap.add_argument("--replot", metavar="STEM", help="only redraw the figure of results/STEM.json (no simulation)")
    a = ap.parse_args(argv)
    if a.replot:
        out = json.loads((RESULTS / f"{a.replot}.json").read_text())
        lammps = RESULTS / out["lammps"]["file"] if "lammps" in out else None
        figure(out, json.loads(lammps.read_text()) if lammps else None, RESULTS / f"{a.replot}.png")
        print(f"rewrote {RESULTS / a.replot}.png")
        return 0
    full = ai.bed_size(a)
    impact_config = {}
    for item in a.impact_config:
        key, sep, value = item.partition("=")
        try:
            impact_config[key.strip()] = float(value)
        except ValueError:
            ap.error(f"--impact-config {item!r}: must be KEY=NUMBER (a numeric engine setting, e.g. hourglass_damping=0.5)")
    try:  # an unknown or out-of-range setting is refused now, not after the settle
        _core.Simulation(np.array([[0.0, 0.0], [1e-3, 0.0], [0.0, 1e-3]]), np.array([[2600.0, 7e9, 0.2]]), np.zeros(1, np.int64),
                         triangles=np.array([[0, 1, 2]]), triangle_body=np.zeros(1, np.int64), config=impact_config)
    except (ValueError, TypeError) as e:
        ap.error(f"--impact-config: {e}")
    suffix = f"_{a.tag}" if a.tag else ""
    matched = a.projectile_density is None
    rho_p = ai.PROJECTILE.density * ai.PROJECTILE_DIAMETER / ai.GRAIN_DIAMETER if matched else a.projectile_density
    stem = ("appendix_i_dfem" + ("_triangles" if a.triangles else "") + ("" if matched else f"_rho{rho_p:g}")
            + ("_rigidp" if a.rigid_projectile else "")
            + ("" if a.projectile_modulus == ai.PROJECTILE.youngs_modulus else f"_E{a.projectile_modulus / 1e9:g}GPa")
            + (f"_L{a.disk_level}" if a.disk_level else "")
            + "".join(f"_{k}{v:g}" for k, v in impact_config.items())
            + (f"_aim{1e3 * a.aim_offset:+g}mm" if a.aim_offset else "") + suffix)
    d, r = ai.GRAIN_DIAMETER, 0.5 * ai.GRAIN_DIAMETER
    n = lb.grain_count(a.width, a.depth, d, a.packing)
    shape = "right triangles of 3 mm legs" if a.triangles else f"disks of {d * 1e3:g} mm"
    print(f"bed {a.width:g} x {a.depth:g} m, {n} grains: {shape} (area fraction {a.packing:g}), {a.threads} threads", flush=True)
    # A right triangle of 3 mm legs reaches sqrt(5) mm from its centroid.
    centres, v0, turn = pour(n, a.width, 2.0 * math.sqrt(5.0) / 3.0 * LEG if a.triangles else d, a.seed)
    nodes, tris = grain_mesh(centres, turn, r, a.triangles)
    sim = simulation(nodes, tris, n, r, not a.triangles, a.threads)
    add_bin(sim, a.width)
    for b in range(n):
        sim.set_body_velocity(b, tuple(v0[b]), 0.0)
    print(f"dt {sim.dt:.3e} s ({dict(sim.stable_step)})", flush=True)
    st = settle(sim, n, a.rest_speed, 3.0, log=lambda s: print(s, flush=True))
    print(f"settled: {st['time_s']:.3f} s simulated, {st['steps']} steps, {st['wall_s']:.0f} s wall, rms {st['rms_speed_m_s']:.2e} m/s", flush=True)
    x, before = profile(sim, n, r, a.width, a.triangles)
    state, dt_settle = sim.save_state(), sim.dt

    # -- the impact: the bed restored into bed + projectile
    R = 0.5 * ai.PROJECTILE_DIAMETER
    aim = 0.5 * a.width + a.aim_offset
    th = math.radians(ai.ANGLE_DEG)
    ux, uy = math.cos(th), -math.sin(th)
    y_touch = touch_height(sim, n, r, aim, R, a.triangles)
    start = (aim - ai.START_GAP * ux, y_touch - ai.START_GAP * uy)
    pn, pq = _core.disk_mesh(tuple(start), R, a.disk_level)
    sim = simulation(nodes, tris, n, r, not a.triangles, a.threads, projectile=(np.asarray(pn), np.asarray(pq)), density=rho_p,
                     rigid_projectile=a.rigid_projectile, modulus=a.projectile_modulus, config=impact_config)
    add_bin(sim, a.width)
    sim.load_state(state, allow_extension=True)
    sim.set_body_velocity(n, (ai.SPEED * ux, ai.SPEED * uy), 0.0)
    masses = np.asarray(sim.node_masses)
    pnodes = np.arange(3 * n, len(masses))
    mp = float(masses[pnodes].sum())
    ke0 = 0.5 * mp * ai.SPEED ** 2

    def projectile():
        xs, vs = np.asarray(sim.positions)[pnodes], np.asarray(sim.velocities)[pnodes]
        m = masses[pnodes][:, None]
        c, u = (m * xs).sum(0) / mp, (m * vs).sum(0) / mp
        touching = bool(np.linalg.norm(np.asarray(sim.body_contact_force(n)[0])) > 0.0)
        return c, u, touching

    rows, t_contact, wall_imp, s0 = [], None, 0.0, sim.step_count
    t_placed = sim.time
    while t_contact is None:
        w = time.perf_counter()
        sim.step(5)
        wall_imp += time.perf_counter() - w
        if projectile()[2]:
            t_contact = sim.time
        if sim.time - t_placed > 0.01:
            raise RuntimeError("the projectile did not reach the bed")
    print(f"first contact {1e3 * (t_contact - t_placed):.3f} ms after placing it; dt {sim.dt:.3e} s", flush=True)
    reason = None
    while reason is None:
        c, u, touching = projectile()
        t = sim.time - t_contact
        ke = 0.5 * mp * float(u @ u)
        rows.append((t, ke, *c, *u, touching))
        if ke < ai.KE_STOP * ke0:
            reason = f"projectile kinetic energy below {ai.KE_STOP:g} of the initial"
        elif t >= ai.MAX_IMPACT_TIME:
            reason = f"{ai.MAX_IMPACT_TIME:g} s after the first contact"
        else:
            w = time.perf_counter()
            sim.run_until(sim.time + ai.SAMPLE)
            wall_imp += time.perf_counter() - w
            if len(rows) % 200 == 0:
                print(f"  impact t = {t * 1e3:.1f} ms  KE/KE0 {ke / ke0:.2e}  ({wall_imp:.0f} s wall)", flush=True)
    imp_steps = sim.step_count - s0
    relax = settle(sim, n, ai.RELAX_SPEED, a.relax_max, chunk_time=min(5e-3, a.relax_max), min_time=0.0)
    print(f"relaxed {relax['time_s']:.3f} s more ({relax['wall_s']:.0f} s wall) to rms grain speed {relax['rms_speed_m_s']:.2e} m/s", flush=True)
    x, after = profile(sim, n, r, a.width, a.triangles, max_speed=0.05)
    c_end = projectile()[0]
    arr = np.array([row[:6] for row in rows])
    t_s, ke_s = arr[:, 0], arr[:, 1]
    t_zero = ai.ke_zero_time(t_s, ke_s)
    ns_settle = st["wall_s"] * 1e9 / (n * st["steps"])
    ns_impact = wall_imp * 1e9 / ((n + 1) * imp_steps)
    every = max(1, int(round(5e-4 / ai.SAMPLE)))
    area = n * (LEG * LEG / 2 if a.triangles else math.pi * r * r)
    out = {
        "what": "Appendix I, dfem side: impact of dfem's disk into a settled 2D bed of "
                + ("triangle grains" if a.triangles else "disk grains") + " (benchmarks/appendix_i_dfem.py)",
        "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor(), "platform": platform.platform(),
                    "threads": a.threads},
        "bed": {"width_m": a.width, "depth_m": a.depth, "full_size": full, "packing_area_fraction": a.packing,
                "grains": n, "grain_shape": "right triangle, 3 mm legs" if a.triangles else "disk",
                "grain_diameter_m": d, "grain": ai.GRAIN.__dict__, "friction": ai.FRICTION,
                "restitution": ai.RESTITUTION, "seed": a.seed, "settled_surface_mean_m": float(np.mean(before)),
                "settled_area_fraction": float(area / (a.width * np.mean(before))),
                "masses": "2D (plane strain, unit thickness): disks pi r^2 rho t, inertia m r^2 / 2"},
        "projectile": {"diameter_m": ai.PROJECTILE_DIAMETER, **ai.PROJECTILE.__dict__, "density": rho_p, "youngs_modulus": a.projectile_modulus, "mass_kg": mp,
                       "mass_ratio_to_grain": mp / float(masses[:3].sum()),
                       "density_rule": "the LAMMPS run's sphere mass ratio, in 2D" if matched else "given",
                       "mesh": f"{len(pq)} CPE4R quads (level {a.disk_level}), " + ("one rigid body" if a.rigid_projectile else "deformable"), "angle_deg": ai.ANGLE_DEG, "speed_m_s": ai.SPEED,
                       "aim_x_m": aim, "start_m": list(start), "initial_ke_J": ke0},
        "impact_config": impact_config, "dt_s": {"settle": dt_settle, "impact": sim.dt},
        "settle": {k: v for k, v in st.items() if k != "history"} | {"ns_per_particle_step": ns_settle},
        "impact": {"steps": imp_steps, "wall_s": wall_imp, "ns_per_particle_step": ns_impact, "stop_reason": reason,
                   "simulated_after_contact_s": float(t_s[-1]), "ke_zero_time_s": t_zero, "ke_zero_fraction": ai.KE_ZERO,
                   "ke_stop_time_s": float(t_s[-1]) if reason.startswith("projectile") else None,
                   "final_position_m": [float(arr[-1, 2]), float(arr[-1, 3])],
                   "final_velocity_m_s": [float(arr[-1, 4]), float(arr[-1, 5])],
                   "final_depth_of_bottom_below_mean_surface_m": float(np.mean(before) - (arr[-1, 3] - R)),
                   "energy_balance_relative": float(sim.energies["balance_relative"]), "crater": None},
        "relax_after_impact": {"time_s": relax["time_s"], "steps": relax["steps"], "wall_s": relax["wall_s"],
                               "rms_speed_m_s": relax["rms_speed_m_s"], "target_rms_m_s": ai.RELAX_SPEED,
                               "projectile_position_m": [float(v) for v in c_end], "max_time_s": a.relax_max},
        "wall_total_s": st["wall_s"] + wall_imp + relax["wall_s"],
        "ke_series": {"t_s": t_s[::every].tolist(), "ke_J": ke_s[::every].tolist(),
                      "note": "translational kinetic energy of the projectile's centre of mass, t from the first contact"},
        "surface": {"column_m": ai.COLUMN, "x_m": x.tolist(), "before_m": before.tolist(), "after_m": after.tolist()},
    }
    out["impact"]["crater"] = ai.craters(out)
    out["impact"]["ke_first_below_s"] = first_below(t_s, ke_s)
    lammps = RESULTS / f"appendix_i_lammps{suffix}.json"
    if lammps.exists():
        lj = json.loads(lammps.read_text())
        tl, kl = np.array(lj["ke_series"]["t_s"]), np.array(lj["ke_series"]["ke_J"])
        out["lammps"] = {"file": lammps.name, "ke_zero_time_s": lj["impact"]["ke_zero_time_s"], "ke_first_below_s": first_below(tl, kl),
                         "crater": lj["impact"]["crater"], "wall_total_s": lj["wall_total_s"],
                         "mass_ratio_to_grain": lj["projectile"].get("mass_ratio_to_grain")}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{stem}.json").write_text(json.dumps(out, indent=1) + "\n")
    with open(RESULTS / f"{stem}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "ke_J", "x_m", "y_m", "vx_m_s", "vy_m_s", "touching"])
        for row in rows[::every]:
            w.writerow([f"{v:.6g}" for v in row[:6]] + [int(row[6])])
    figure(out, json.loads(lammps.read_text()) if lammps.exists() else None, RESULTS / f"{stem}.png")
    print(f"\n{n} grains, dt {dt_settle:.3e} s settling, {sim.dt:.3e} s in the impact")
    print(f"settle: {st['time_s']:.3f} s simulated, {st['steps']} steps, {st['wall_s']:.0f} s wall ({ns_settle:.0f} ns per particle-step)")
    print(f"impact: {imp_steps} steps, {wall_imp:.0f} s wall ({ns_impact:.0f} ns per particle-step); {reason}")
    print(f"KE ~0 (below {ai.KE_ZERO:g} of the initial for good) at {t_zero} s after first contact (paper: 0.06-0.07 s); "
          f"first below 1e-3 / 1e-4 of it at {out['impact']['ke_first_below_s']}")
    ai.report_craters(out["impact"]["crater"])
    print(f"wrote {RESULTS / stem}.json/.csv/.png")
    return 0


def figure(out: dict, lammps: dict | None, path: Path) -> None:
    """Kinetic energy over time (linear and log) and the surfaces, with the LAMMPS run when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 8))
    a1, a3 = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)
    a2 = fig.add_subplot(2, 1, 2)
    runs = [("dfem", out, "k")] + ([("LAMMPS", lammps, "C1")] if lammps else [])
    for name, run, colour in runs:
        t, ke = np.array(run["ke_series"]["t_s"]), np.array(run["ke_series"]["ke_J"])
        tz = run["impact"]["ke_zero_time_s"]
        label = f"{name}: KE < 1e-3 KE0 from {tz:.3f} s" if tz is not None else f"{name}: KE never ~0"
        a1.plot(t, ke / ke[0], "-", color=colour, lw=1.2, label=label)
        a3.semilogy(t, np.maximum(ke / ke[0], 1e-12), "-", color=colour, lw=1.2, label=name)
        s = run["surface"]
        x = np.array(s["x_m"]) * 1e3
        a2.plot(x, np.array(s["before_m"]) * 1e3, ":", color=colour, lw=1, label=f"{name} before")
        a2.plot(x, np.array(s["after_m"]) * 1e3, "-", color=colour, lw=1.2, label=f"{name} after")
        fx, fy = run["relax_after_impact"]["projectile_position_m"]
        rr = 0.5 * run["projectile"]["diameter_m"]
        phi = np.linspace(0, 2 * np.pi, 100)
        a2.plot((fx + rr * np.cos(phi)) * 1e3, (fy + rr * np.sin(phi)) * 1e3, "--", color=colour, lw=1)
    for ax in (a1, a3):
        ax.axvspan(0.06, 0.07, color="C0", alpha=0.15, label="paper: KE reaches 0 (0.06-0.07 s)" if ax is a1 else None)
        ax.set_xlabel("time from first contact (s)")
    a1.set_ylabel("projectile KE / KE0")
    a3.set_ylabel("KE / KE0")
    a1.legend(fontsize=8)
    a3.legend(fontsize=8)
    b = out["bed"]
    c = out["impact"]["crater"]["grains_only"]
    text = f"dfem crater {c['depth_m'] * 1e3:.1f} mm deep, {c['width_m'] * 1e3:.0f} mm wide, mound {c['mound_height_m'] * 1e3:.1f} mm"
    if lammps:
        cl = lammps["impact"]["crater"]["grains_only"]
        text += f"; LAMMPS {cl['depth_m'] * 1e3:.1f} / {cl['width_m'] * 1e3:.0f} / {cl['mound_height_m'] * 1e3:.1f} mm"
    a2.set_title(text, fontsize=9)
    a2.set_xlabel("x (mm)")
    a2.set_ylabel("max grain top per 2 mm column (mm)")
    a2.legend(fontsize=7, ncol=2)
    walls = f"dfem {out['wall_total_s'] / 60:.1f} min" + (f", LAMMPS {lammps['wall_total_s'] / 60:.1f} min" if lammps else "")
    fig.suptitle(f"Appendix I: {b['grains']} grains ({b['grain_shape']}), {b['width_m']:g} x {b['depth_m']:g} m, "
                 f"{out['projectile']['angle_deg']:g} deg, {out['projectile']['speed_m_s']:g} m/s, projectile/grain mass "
                 f"{out['projectile']['mass_ratio_to_grain']:.0f} (wall: {walls})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
