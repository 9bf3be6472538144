"""dfem against LAMMPS GRANULAR: engine cost per particle-step on the same bed, one thread.

dfem: the shipped settled small bed (python/dfem/data/small_bed.h5, 1,517 right
triangles of 3 mm legs in a 0.14 m bin), (a) at rest: a ``_core.Simulation`` made
from the bed's own model and last state (no projectile at all) under constant
gravity, stepped N times; (b) an impact at 30 deg, 5 m/s: ``dfem.impact.impact``
with the disk started 0.5 mm above the surface (``start_height``, so the run is
contact from its first tenth of a millisecond) for a fixed simulated time. Time:
the engine's own (summary / stats ``engine_time_s``, all phases) and the wall time.

LAMMPS (benchmarks/lammps_bed.py): the same number of disks, in the same bin width,
of the diameter whose area is the triangle's (2.394 mm), the grain and disk
materials, friction and restitution of the bed's scene, gravity 9.81 m/s^2; poured
and settled to an rms grain speed below 1e-3 m/s; then (a) the same N steps at rest
and (b) the disk (16.15 mm, the scene's disk density and modulus) placed just above
the surface at the scene's aim point with 5 m/s at 30 deg, run for the same
simulated time after its first contact as dfem's impact. Time: the wall time of
the LAMMPS ``run`` command (serial, one MPI rank).

With sphere masses (LAMMPS' atom_style sphere in 2D) a 2500 kg/m^3 disk weighs 295
grains, against dfem's 44 (per unit thickness), so that impact ploughs in where
dfem's ricochets; without --quick the LAMMPS impact is run a second time, on the
same bed poured again (serial LAMMPS is deterministic), with the disk's density
lowered to dfem's mass ratio (371 kg/m^3), as the reference study did for its
LAMMPS check (Appendix I).

ns per particle-step counts the grains (the projectile left out, as in
bench_engine.py); "per simulated us" divides it by the step in microseconds, the
cost of advancing one grain by one microsecond.

Writes benchmarks/results/vs_lammps.json and prints the table.

    python benchmarks/vs_lammps.py [--quick]
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lammps_bed as lb  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
START_GAP = 5e-4  # m, the disk's start above the surface (dfem start_height; LAMMPS along the path)


def bed_path():
    from importlib.resources import files

    return files("dfem") / "data" / "small_bed.h5"


def load_bed():
    from dfem.io import open_run
    from dfem.scene import from_toml

    with open_run(bed_path()) as b:
        scene = from_toml(b.scene_text)
        return scene, b.model, b.checkpoint[0], int(b.summary["grains"])


def dfem_rest(steps: int) -> dict:
    """The settled bed alone (its model and last state, no projectile) stepped `steps` times on 1 thread."""
    from dfem.simulation import make_simulation

    scene, model, state, grains = load_bed()
    scene.numerics.threads = 1
    sim = make_simulation(model, scene)
    sim.set_gravity([0.0], [[0.0, -scene.gravity.g]])
    sim.load_state(state)
    sim.step(10)  # warm-up: first contact search, allocations
    e0, w0, t0 = sum(sim.stats["times"].values()), time.perf_counter(), sim.time
    ke0 = float(sim.energies.get("kinetic", math.nan))
    sim.step(steps)
    wall, engine = time.perf_counter() - w0, sum(sim.stats["times"].values()) - e0
    # the engine re-derives its step from the contacts as they change: dt is the run's mean
    return {"code": "dfem", "scenario": "at rest", "particles": grains, "steps": steps, "dt_s": (sim.time - t0) / steps,
            "dt_end_s": sim.dt, "simulated_s": sim.time - t0, "engine_s": engine, "wall_s": wall,
            "kinetic_energy_J": [ke0, float(sim.energies.get("kinetic", math.nan))],
            "how": "_core.Simulation from the bed's model and last state, constant gravity, no projectile"}


def dfem_impact(duration: float) -> dict:
    """30 deg, 5 m/s into the shipped bed, the disk started START_GAP above the surface, `duration` s, 1 thread."""
    from dfem.impact import impact

    scene, _, _, grains = load_bed()
    scene.projectile.angle_deg, scene.projectile.speed = 30.0, 5.0
    scene.projectile.start_height = START_GAP
    scene.run.duration, scene.run.stop_at_rest, scene.run.stop_at_ricochet = duration, False, False
    scene.outputs.frame_interval = duration
    scene.numerics.threads = 1
    with tempfile.TemporaryDirectory() as tmp:
        s = impact(bed_path(), Path(tmp) / "impact.h5", scene, quiet=True)
    engine = sum(s["engine_time_s"].values())
    return {"code": "dfem", "scenario": "impact 30 deg 5 m/s", "particles": grains, "steps": s["steps"],
            "dt_s": s["simulated_time_s"] / s["steps"], "dt_end_s": s["dt_s"],
            "simulated_s": s["simulated_time_s"], "engine_s": engine, "wall_s": s["wall_time_s"],
            "first_contact_s": s["first_contact_s"], "contact_s": s["simulated_time_s"] - (s["first_contact_s"] or 0.0),
            "projectile_end_velocity_m_s": s["final_velocity_m_s"], "projectile_end_m": s["final_position_m"],
            "projectile_end_depth_of_bottom_m": s["surface_y_m"] - (s["final_position_m"][1] - 0.5 * scene.projectile.diameter),
            "deepest_bottom_below_surface_m": s["deepest_bottom_below_surface_m"], "class": s["class"],
            "projectile_to_grain_mass_ratio": dfem_mass_ratio(scene),
            "how": f"dfem.impact.impact, start_height {START_GAP} m, run.duration {duration} s (wall includes the file writing)"}


def lammps_bed(scene, grains: int, log) -> tuple[lb.LammpsBed, dict, float]:
    """The LAMMPS bed of `grains` equal-area disks in the scene's bin, poured and settled."""
    m = scene.materials
    d = lb.equal_area_diameter(lb.triangle_area(scene.bed.grain.size))
    grain = lb.Material(m.grain.density, m.grain.youngs_modulus, m.grain.poisson_ratio)
    disk = lb.Material(m.disk.density, m.disk.youngs_modulus, m.disk.poisson_ratio)
    nx = int((scene.bed.width - d) // (1.15 * d)) + 1
    height = (-(-grains // nx) + 4) * 1.15 * d
    bed = lb.LammpsBed(scene.bed.width, d, grain, friction=m.friction, restitution=m.restitution,
                       wall_friction=m.wall_friction, wall_restitution=m.wall_restitution, projectile=disk,
                       gravity=scene.gravity.g, height=height)
    bed.pour(grains, grain.density, seed=1)
    st = bed.settle(rest_speed=1e-3, log=log)
    log(f"  LAMMPS bed settled: {st['time_s']:.3f} s simulated, {st['steps']} steps, {st['wall_s']:.0f} s wall, "
        f"rms grain speed {st['rms_speed_m_s']:.1e} m/s")
    return bed, st, d


def lammps_rest(bed: lb.LammpsBed, grains: int, steps: int) -> dict:
    rms0 = bed.grain_rms_speed()
    wall = bed.run(steps)
    return {"code": "LAMMPS", "scenario": "at rest", "particles": grains, "steps": steps, "dt_s": bed.dt,
            "simulated_s": steps * bed.dt, "engine_s": wall, "wall_s": wall,
            "rms_grain_speed_m_s": [rms0, bed.grain_rms_speed()],
            "how": "the settled bed, one run command"}


def dfem_mass_ratio(scene) -> float:
    """dfem's projectile-to-grain mass ratio (per unit thickness: disk area x density over triangle area x density)."""
    m = scene.materials
    return (math.pi * scene.projectile.diameter ** 2 / 4 * m.disk.density) / (lb.triangle_area(scene.bed.grain.size) * m.grain.density)


def lammps_impact(bed: lb.LammpsBed, scene, grains: int, contact_time: float, density: float | None = None) -> dict:
    """The disk into the settled LAMMPS bed for `contact_time` s after its first contact; `density`
    (default the scene's disk density) sets its mass (a sphere's)."""
    p = scene.projectile
    density = scene.materials.disk.density if density is None else density
    r = 0.5 * p.diameter
    aim = p.aim_x if p.aim_x is not None else 0.5 * scene.bed.width
    th = math.radians(p.angle_deg)
    u = (math.cos(th), -math.sin(th))
    y = bed.touch_height(aim, r)
    bed.add_projectile((aim - START_GAP * u[0], y - START_GAP * u[1]), (p.speed * u[0], p.speed * u[1]),
                       p.diameter, density)
    t0, flight = bed.time, 0.0
    while not bed.projectile_state()["touching"]:
        flight += bed.run(5)
        if bed.time - t0 > 0.01:
            raise RuntimeError("the LAMMPS projectile did not reach the bed")
    steps = int(round(contact_time / bed.dt))
    wall = bed.run(steps)
    end = bed.projectile_state()
    return {"code": "LAMMPS", "scenario": "impact 30 deg 5 m/s", "particles": grains, "steps": steps, "dt_s": bed.dt,
            "simulated_s": steps * bed.dt, "engine_s": wall, "wall_s": wall,
            "first_contact_s": bed.time - steps * bed.dt - t0, "contact_s": steps * bed.dt,
            "projectile_density": density, "projectile_to_grain_mass_ratio": end["mass"] / lb.sphere_mass(bed.d, bed.grain.density),
            "projectile_end_velocity_m_s": [float(v) for v in end["v"]], "projectile_end_m": [float(v) for v in end["x"]],
            "projectile_end_depth_of_bottom_m": None,
            "how": "disk placed 0.5 mm back along its path from the touch point; timed from the first contact, one run command"}


def finish(row: dict) -> dict:
    row["ns_per_particle_step"] = row["engine_s"] * 1e9 / (row["particles"] * row["steps"])
    row["wall_ns_per_particle_step"] = row["wall_s"] * 1e9 / (row["particles"] * row["steps"])
    row["ns_per_particle_per_simulated_us"] = row["ns_per_particle_step"] / (row["dt_s"] * 1e6)
    return row


def main() -> int:
    quick = "--quick" in sys.argv
    try:
        lb.lammps_class()
    except ImportError:
        print(f"vs_lammps: the python module 'lammps' is not installed. Install it with\n    {lb.INSTALL_HINT}\n"
              "(from the repository root), then run this again.", file=sys.stderr)
        return 2
    import dfem

    log = lambda s: print(s, flush=True)  # noqa: E731
    steps = 2000 if quick else 20000
    duration = 0.005 if quick else 0.03
    load = os.getloadavg()
    log(f"dfem: shipped small bed at rest, {steps} steps, 1 thread")
    rows = [finish(dfem_rest(steps))]
    log(f"dfem: impact 30 deg 5 m/s, {duration * 1e3:g} ms, 1 thread")
    rows.append(finish(dfem_impact(duration)))
    scene, _, _, grains = load_bed()
    log(f"LAMMPS: pouring and settling {grains} disks in the {scene.bed.width:g} m bin")
    bed, st, d = lammps_bed(scene, grains, log)
    x, top = bed.profile()
    rows.append(finish(lammps_rest(bed, grains, steps)))
    log("LAMMPS: impact 30 deg 5 m/s")
    rows.append(finish(lammps_impact(bed, scene, grains, rows[1]["contact_s"])))
    rows[-1]["projectile_end_depth_of_bottom_m"] = float(np.mean(top)) - (rows[-1]["projectile_end_m"][1] - 0.5 * scene.projectile.diameter)
    bed.close()
    # With sphere masses a 2500 kg/m^3 disk is 295 grains heavy, dfem's (per unit thickness) 44: the same impact
    # again into the same bed (serial LAMMPS is deterministic: the same pour settles the same) with the disk's
    # density lowered to dfem's mass ratio, as the reference study did for its LAMMPS check.
    if not quick:
        ratio = dfem_mass_ratio(scene)
        rho = ratio * scene.materials.grain.density * (d / scene.projectile.diameter) ** 3
        log(f"LAMMPS: the same impact with the projectile at {rho:.0f} kg/m^3 (dfem's mass ratio {ratio:.1f}), re-poured bed")
        bed, _, _ = lammps_bed(scene, grains, log)
        row = finish(lammps_impact(bed, scene, grains, rows[1]["contact_s"], density=rho))
        row["scenario"] = "impact, dfem mass ratio"
        row["projectile_end_depth_of_bottom_m"] = float(np.mean(top)) - (row["projectile_end_m"][1] - 0.5 * scene.projectile.diameter)
        rows.append(row)
        bed.close()

    print(f"\n{'code':<7} {'scenario':<24} {'particles':>9} {'steps':>7} {'dt (s)':>9} {'ns/particle-step':>17} "
          f"{'(wall)':>7} {'ns/particle/sim us':>19}")
    for r in rows:
        print(f"{r['code']:<7} {r['scenario']:<24} {r['particles']:>9} {r['steps']:>7} {r['dt_s']:>9.3e} "
              f"{r['ns_per_particle_step']:>17.1f} {r['wall_ns_per_particle_step']:>7.1f} {r['ns_per_particle_per_simulated_us']:>19.1f}")
    for r in rows:
        if "projectile_end_velocity_m_s" in r:
            vx, vy = r["projectile_end_velocity_m_s"]
            print(f"  {r['code']} {r['scenario']}: after {r['contact_s'] * 1e3:.1f} ms of contact the disk moves at "
                  f"({vx:.2f}, {vy:.2f}) m/s, its bottom {r['projectile_end_depth_of_bottom_m'] * 1e3:.1f} mm below the surface (< 0: above it)"
                  + (f" ({r['class']})" if "class" in r else "") + (f"; mass ratio {r['projectile_to_grain_mass_ratio']:.0f}" if "projectile_to_grain_mass_ratio" in r else ""))
    ratios = {}
    pairs = [("at rest", "at rest"), ("impact 30 deg 5 m/s", "impact 30 deg 5 m/s"),
             ("impact 30 deg 5 m/s", "impact, dfem mass ratio")]
    for da, lb_sc in pairs:
        sc = lb_sc if da == lb_sc else f"{da} vs LAMMPS {lb_sc}"
        a = next(r for r in rows if r["code"] == "dfem" and r["scenario"] == da)
        b = next((r for r in rows if r["code"] == "LAMMPS" and r["scenario"] == lb_sc), None)
        if b is None:
            continue
        ratios[sc] = {"per_particle_step": a["ns_per_particle_step"] / b["ns_per_particle_step"],
                      "per_particle_step_wall": a["wall_ns_per_particle_step"] / b["wall_ns_per_particle_step"],
                      "per_simulated_time": a["ns_per_particle_per_simulated_us"] / b["ns_per_particle_per_simulated_us"]}
        print(f"dfem / LAMMPS, {sc}: {ratios[sc]['per_particle_step']:.2f}x per particle-step "
              f"({ratios[sc]['per_particle_step_wall']:.2f}x wall), {ratios[sc]['per_simulated_time']:.2f}x per simulated time")
    out = {
        "what": "dfem vs LAMMPS GRANULAR, engine cost per particle-step, 1 thread (benchmarks/vs_lammps.py)",
        "quick": quick,
        "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor(), "platform": platform.platform(),
                    "python": platform.python_version(), "dfem": dfem.__version__, "lammps": lb.lammps_version(),
                    "loadavg_at_start": load, "threads": 1, "lammps_mpi_ranks": 1},
        "lammps_bed": {"grain_diameter_m": d, "settle": {k: v for k, v in st.items() if k != "history"},
                       "surface_mean_m": float(np.mean(top)),
                       "area_fraction": grains * math.pi * d * d / 4 / (scene.bed.width * float(np.mean(top))),
                       "masses": "spheres (4/3 pi r^3 rho), a monolayer in the plane",
                       "dt_rule": "0.2 of the grain's Rayleigh time"},
        "dfem_projectile_to_grain_mass_ratio": dfem_mass_ratio(scene),
        "rows": rows,
        "ratio_dfem_over_lammps": ratios,
    }
    path = ROOT / "benchmarks" / "results" / ("vs_lammps_quick.json" if quick else "vs_lammps.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
