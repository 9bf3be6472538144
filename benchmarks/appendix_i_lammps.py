"""The LAMMPS half of the reference study's Appendix I: an impact into a bed of disks.

Table (Appendix I): grain disks 2.394 mm (the disk of a 3 mm right triangle's area),
2600 kg/m^3, E 7 GPa, friction 0.84; the projectile a 16.15 mm disk at 541.7 kg/m^3;
impact at 60 deg from the horizontal, 4 m/s. Poisson ratio 0.2 and restitution 0.5
(not given there: dfem's defaults) for all contacts, walls included. The model is
that of benchmarks/lammps_bed.py (LAMMPS GRANULAR, Hertz-Mindlin, 2D).

The bed: the paper's bin (dfem.paper.BED_WIDTH x BED_DEPTH, 0.32 x 0.16 m) filled
with the number of disks that covers it at area fraction 0.82 (``--packing``),
poured and settled under gravity to an rms grain speed below ``--rest-speed``.
Then the projectile is placed just above the surface over the bin's centre
(0.2 mm back along its path from the touch point) with the velocity at contact,
and the run goes on until its translational kinetic energy is below 1e-6 of the
initial or 0.2 s after the first contact.

Writes benchmarks/results/appendix_i_lammps.{json,csv,png} (with ``--tag``,
appendix_i_lammps_<tag>.*): wall times, steps, dt, the projectile's kinetic energy
every 0.5 ms from the first contact, the time it reaches ~0, its final position,
the surface before and after (max grain top per 2 mm column), crater depth and
width and the mound height.

    python benchmarks/appendix_i_lammps.py [--width 0.32] [--depth 0.16] [--quick]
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
import lammps_bed as lb  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"

GRAIN_DIAMETER = 2.394e-3
GRAIN = lb.Material(2600.0, 7.0e9, 0.2)
PROJECTILE_DIAMETER = 16.15e-3
PROJECTILE = lb.Material(541.7, 7.0e9, 0.2)
FRICTION, RESTITUTION = 0.84, 0.5
ANGLE_DEG, SPEED = 60.0, 4.0
START_GAP = 2e-4  # m along the path before the touch point
KE_STOP = 1e-6  # of the initial kinetic energy
KE_ZERO = 1e-3  # "~0": the kinetic energy stays below this fraction of the initial from then on
MAX_IMPACT_TIME = 0.2  # s after the first contact
RELAX_SPEED, RELAX_MAX = 1e-2, 0.4  # m/s, s: the bed after the impact, before its surface is taken
SAMPLE = 1e-4  # s between projectile samples (every 5th written: 0.5 ms)
COLUMN = 2e-3  # m, surface profile columns


def crater(x: np.ndarray, before: np.ndarray, after: np.ndarray, aim_x: float, grain_d: float) -> dict:
    """Crater depth (the largest drop of the surface within 3 projectile diameters of the aim point),
    width (the span of adjacent columns around it that dropped by more than half a grain), and the mound
    (the largest rise of the surface, and of its downrange half x > aim), all in m, from profiles on columns x."""
    drop = before - after
    near = np.abs(x - aim_x) <= 3 * PROJECTILE_DIAMETER
    i = int(np.flatnonzero(near)[np.argmax(drop[near])])
    lo = hi = i
    while lo > 0 and drop[lo - 1] > 0.5 * grain_d:
        lo -= 1
    while hi < len(x) - 1 and drop[hi + 1] > 0.5 * grain_d:
        hi += 1
    dx = x[1] - x[0] if len(x) > 1 else 0.0
    rise = -drop
    down = x > aim_x
    return {"depth_m": float(drop[i]), "deepest_x_m": float(x[i]), "width_m": float(x[hi] - x[lo] + dx),
            "rim_left_x_m": float(x[lo] - 0.5 * dx), "rim_right_x_m": float(x[hi] + 0.5 * dx),
            "depth_below_mean_surface_m": float(np.mean(before) - after[i]),
            "mound_height_m": float(rise.max()), "mound_x_m": float(x[int(np.argmax(rise))]),
            "downrange_mound_height_m": float(rise[down].max()) if down.any() else None,
            "downrange_mound_x_m": float(x[down][int(np.argmax(rise[down]))]) if down.any() else None}


def surface_with_projectile(x: np.ndarray, after: np.ndarray, centre, radius: float, column: float = COLUMN) -> np.ndarray:
    """The grains' surface `after` on columns x with the projectile (a disk at `centre`) counted as part of it."""
    width = float(x[-1] + 0.5 * column)
    _, top = lb.surface_profile([centre[0]], [centre[1]], [radius], width, column)
    return np.maximum(after, top[: len(after)])


def craters(out: dict) -> dict:
    """The crater of the grains' surface and of the surface with the projectile in it, from the JSON's fields."""
    s = out["surface"]
    x, before, after = (np.asarray(s[k]) for k in ("x_m", "before_m", "after_m"))
    aim, d = out["projectile"]["aim_x_m"], out["bed"]["grain_diameter_m"]
    filled = surface_with_projectile(x, after, out["relax_after_impact"]["projectile_position_m"],
                                     0.5 * out["projectile"]["diameter_m"], s["column_m"])
    s["after_with_projectile_m"] = filled.tolist()
    return {"grains_only": crater(x, before, after, aim, d), "with_projectile": crater(x, before, filled, aim, d)}


def ke_zero_time(t: np.ndarray, ke: np.ndarray, fraction: float = KE_ZERO) -> float | None:
    """The first time after which the kinetic energy stays below `fraction` of ke[0] (None if it never does)."""
    above = np.flatnonzero(ke >= fraction * ke[0])
    if len(above) == 0:
        return float(t[0])
    j = int(above[-1]) + 1
    return float(t[j]) if j < len(t) else None


def bed_arguments(ap: argparse.ArgumentParser) -> None:
    """The bed options both Appendix I halves take."""
    from dfem import paper

    ap.add_argument("--width", type=float, default=paper.BED_WIDTH)
    ap.add_argument("--depth", type=float, default=paper.BED_DEPTH)
    ap.add_argument("--packing", type=float, default=lb.PACKING_2D)
    ap.add_argument("--rest-speed", type=float, default=1e-3, help="m/s, rms grain speed at which the bed is at rest")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="a 0.12 x 0.06 m bed (about 1,300 grains)")
    ap.add_argument("--tag", default=None, help="suffix of the output files (a bed not the paper's gets one anyway)")


def bed_size(a: argparse.Namespace) -> bool:
    """Applies --quick and names a bed that is not the paper's (`a.tag`); whether it is the paper's."""
    from dfem import paper

    if a.quick:
        a.width, a.depth = 0.12, 0.06
        a.tag = a.tag or "quick"
    full = abs(a.width - paper.BED_WIDTH) < 1e-9 and abs(a.depth - paper.BED_DEPTH) < 1e-9
    if not full and a.tag is None:
        a.tag = f"w{a.width:g}_d{a.depth:g}"
    return full


def main(argv=None) -> int:
    from dfem import paper

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    bed_arguments(ap)
    ap.add_argument("--replot", action="store_true", help="only recompute the craters and the figure from the JSON")
    ap.add_argument("--inertia", choices=("sphere", "disc"), default="sphere",
                    help="rotational inertia of every particle: a sphere's 2/5 m r^2 (default) or a disc's 1/2 m r^2 "
                         "(dfem's disks; output tagged 'disc')")
    a = ap.parse_args(argv)
    full = bed_size(a)
    if a.inertia == "disc":
        a.tag = f"{a.tag}_disc" if a.tag else "disc"
    if a.replot:
        return replot("appendix_i_lammps" + (f"_{a.tag}" if a.tag else ""))
    try:
        lb.lammps_class()
    except ImportError as e:
        print(e, file=sys.stderr)
        return 2
    stem = "appendix_i_lammps" + (f"_{a.tag}" if a.tag else "")
    n = lb.grain_count(a.width, a.depth, GRAIN_DIAMETER, a.packing)
    print(f"bed {a.width:g} x {a.depth:g} m, {n} grains of {GRAIN_DIAMETER * 1e3:g} mm (area fraction {a.packing:g})", flush=True)
    lattice_h = n / max(1, int((a.width - GRAIN_DIAMETER) // (1.15 * GRAIN_DIAMETER)) + 1) * 1.15 * GRAIN_DIAMETER
    bed = lb.LammpsBed(a.width, GRAIN_DIAMETER, GRAIN, friction=FRICTION, restitution=RESTITUTION,
                       projectile=PROJECTILE, height=lattice_h + 4 * GRAIN_DIAMETER, inertia=a.inertia)
    print(f"dt {bed.dt:.3e} s (0.2 Rayleigh time); grain-projectile Hertz contact at {SPEED:g} m/s lasts "
          f"{lb.hertz_contact_time(GRAIN_DIAMETER, GRAIN, PROJECTILE_DIAMETER, PROJECTILE, SPEED) / bed.dt:.0f} steps", flush=True)
    bed.pour(n, GRAIN.density, seed=a.seed)
    st = bed.settle(rest_speed=a.rest_speed, max_time=3.0, log=lambda s: print(s, flush=True))
    print(f"settled: {st['time_s']:.3f} s simulated, {st['steps']} steps, {st['wall_s']:.0f} s wall, rms {st['rms_speed_m_s']:.2e} m/s", flush=True)
    x, before = bed.profile(COLUMN)

    # -- the impact
    r = 0.5 * PROJECTILE_DIAMETER
    aim = 0.5 * a.width
    th = math.radians(ANGLE_DEG)
    ux, uy = math.cos(th), -math.sin(th)
    y_touch = bed.touch_height(aim, r)
    start = (aim - START_GAP * ux, y_touch - START_GAP * uy)
    bed.add_projectile(start, (SPEED * ux, SPEED * uy), PROJECTILE_DIAMETER, PROJECTILE.density)
    p0 = bed.projectile_state()
    ke0 = 0.5 * p0["mass"] * SPEED ** 2
    sample = max(1, int(round(SAMPLE / bed.dt)))
    rows, t_contact, wall_imp, steps0 = [], None, 0.0, bed.steps
    while t_contact is None:  # to the first contact in steps of 5
        wall_imp += bed.run(5)
        p = bed.projectile_state()
        if p["touching"]:
            t_contact = bed.time
        if bed.time - steps0 * bed.dt > 0.01:
            raise RuntimeError("the projectile did not reach the bed")
    print(f"first contact {1e3 * (t_contact - steps0 * bed.dt):.3f} ms after placing it", flush=True)
    reason = None
    while reason is None:
        p = bed.projectile_state()
        t = bed.time - t_contact
        ke = 0.5 * p["mass"] * float(p["v"] @ p["v"])
        rows.append((t, ke, 0.5 * (bed.inertia_factor * p["mass"] * p["radius"] ** 2) * p["omega"] ** 2, *p["x"], *p["v"], p["touching"]))
        if ke < KE_STOP * ke0:
            reason = f"projectile kinetic energy below {KE_STOP:g} of the initial"
        elif t >= MAX_IMPACT_TIME:
            reason = f"{MAX_IMPACT_TIME:g} s after the first contact"
        else:
            wall_imp += bed.run(sample)
            if len(rows) % 200 == 0:
                print(f"  impact t = {t * 1e3:.1f} ms  KE/KE0 {ke / ke0:.2e}  ({wall_imp:.0f} s wall)", flush=True)
    imp_steps = bed.steps - steps0
    # Grains thrown up by the impact are still flying: the surface "after" is taken once they have
    # landed (grain rms speed below RELAX_SPEED, or RELAX_MAX s more), grains faster than 0.05 m/s left out.
    relax = bed.settle(rest_speed=RELAX_SPEED, min_time=0.0, max_time=RELAX_MAX, chunk_time=5e-3)
    print(f"relaxed {relax['time_s']:.3f} s more ({relax['wall_s']:.0f} s wall) to rms grain speed {relax['rms_speed_m_s']:.2e} m/s", flush=True)
    x, after = bed.profile(COLUMN, max_speed=0.05)
    p_end = bed.projectile_state()
    arr = np.array([row[:7] for row in rows])
    t_s, ke_s = arr[:, 0], arr[:, 1]
    t_zero = ke_zero_time(t_s, ke_s)
    grains = bed.natoms - 1
    ns_settle = st["wall_s"] * 1e9 / (grains * st["steps"])
    ns_impact = wall_imp * 1e9 / ((grains + 1) * imp_steps)
    every = max(1, int(round(5e-4 / (sample * bed.dt))))
    out = {
        "what": "Appendix I, LAMMPS side: impact of a disk into a settled 2D bed of disks (benchmarks/appendix_i_lammps.py)",
        "machine": {"cpu_count": os.cpu_count(), "processor": platform.processor(), "platform": platform.platform(),
                    "lammps": lb.lammps_version(), "threads": 1, "mpi_ranks": 1},
        "bed": {"width_m": a.width, "depth_m": a.depth, "full_size": full, "packing_area_fraction": a.packing,
                "grains": grains, "grain_diameter_m": GRAIN_DIAMETER, "grain": GRAIN.__dict__,
                "friction": FRICTION, "restitution": RESTITUTION, "seed": a.seed,
                "settled_surface_mean_m": float(np.mean(before)),
                "settled_area_fraction": float(grains * math.pi * GRAIN_DIAMETER ** 2 / 4 / (a.width * np.mean(before))),
                "masses": "spheres (4/3 pi r^3 rho), a monolayer in the plane",
                "rotational_inertia": f"{bed.inertia_factor:g} m r^2 ({a.inertia})"},
        "projectile": {"diameter_m": PROJECTILE_DIAMETER, **PROJECTILE.__dict__, "mass_kg": p0["mass"],
                       "mass_ratio_to_grain": p0["mass"] / lb.sphere_mass(GRAIN_DIAMETER, GRAIN.density),
                       "angle_deg": ANGLE_DEG, "speed_m_s": SPEED, "aim_x_m": aim, "start_m": list(start),
                       "initial_ke_J": ke0},
        "dt_s": bed.dt,
        "settle": {k: v for k, v in st.items() if k != "history"} | {"ns_per_particle_step": ns_settle},
        "impact": {"steps": imp_steps, "wall_s": wall_imp, "ns_per_particle_step": ns_impact, "stop_reason": reason,
                   "simulated_after_contact_s": float(t_s[-1]),
                   "ke_zero_time_s": t_zero, "ke_zero_fraction": KE_ZERO,
                   "ke_stop_time_s": float(t_s[-1]) if reason.startswith("projectile") else None,
                   "final_position_m": [float(arr[-1, 3]), float(arr[-1, 4])],
                   "final_velocity_m_s": [float(arr[-1, 5]), float(arr[-1, 6])],
                   "final_depth_of_bottom_below_mean_surface_m": float(np.mean(before) - (arr[-1, 4] - r)),
                   "crater": None},
        "relax_after_impact": {"time_s": relax["time_s"], "steps": relax["steps"], "wall_s": relax["wall_s"],
                               "rms_speed_m_s": relax["rms_speed_m_s"], "target_rms_m_s": RELAX_SPEED,
                               "projectile_position_m": [float(v) for v in p_end["x"]],
                               "note": "run on after the projectile stopped until the thrown grains landed; the surface 'after' is taken then"},
        "wall_total_s": st["wall_s"] + wall_imp + relax["wall_s"],
        "ke_series": {"t_s": t_s[::every].tolist(), "ke_J": ke_s[::every].tolist(),
                      "note": "translational kinetic energy of the projectile, t from the first contact"},
        "surface": {"column_m": COLUMN, "x_m": x.tolist(), "before_m": before.tolist(), "after_m": after.tolist()},
    }
    out["impact"]["crater"] = cr = craters(out)
    if not full:
        n_full = lb.grain_count(paper.BED_WIDTH, paper.BED_DEPTH, GRAIN_DIAMETER, a.packing)
        scale = n_full / grains
        out["full_size_projection"] = {
            "grains": n_full,
            "note": "same settle and impact steps (a deeper bed falls longer: the settle is a lower bound) at the measured ns per particle-step",
            "settle_s": st["steps"] * n_full * ns_settle * 1e-9, "impact_s": imp_steps * n_full * ns_impact * 1e-9,
            "relax_s": relax["steps"] * n_full * ns_impact * 1e-9, "grain_ratio": scale}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{stem}.json").write_text(json.dumps(out, indent=1) + "\n")
    with open(RESULTS / f"{stem}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "ke_J", "rot_ke_J", "x_m", "y_m", "vx_m_s", "vy_m_s", "touching"])
        for row in rows[::every]:
            w.writerow([f"{row[0]:.6g}", f"{row[1]:.6g}", f"{row[2]:.6g}", f"{row[3]:.6g}", f"{row[4]:.6g}",
                        f"{row[5]:.6g}", f"{row[6]:.6g}", int(row[7])])
    figure(out, RESULTS / f"{stem}.png")
    print(f"\n{grains} grains, dt {bed.dt:.3e} s")
    print(f"settle: {st['time_s']:.3f} s simulated, {st['steps']} steps, {st['wall_s']:.0f} s wall ({ns_settle:.0f} ns per particle-step)")
    print(f"impact: {imp_steps} steps, {wall_imp:.0f} s wall ({ns_impact:.0f} ns per particle-step); {reason}")
    print(f"relax after it: {relax['steps']} steps, {relax['wall_s']:.0f} s wall")
    print(f"KE ~0 (below {KE_ZERO:g} of the initial for good) at {t_zero} s after first contact (paper: 0.06-0.07 s)")
    print(f"final centre ({arr[-1, 3]:.4f}, {arr[-1, 4]:.4f}) m")
    report_craters(cr)
    if "full_size_projection" in out:
        fp = out["full_size_projection"]
        print(f"full size ({fp['grains']} grains) projected: settle >= {fp['settle_s'] / 60:.0f} min, impact {fp['impact_s'] / 60:.0f} min, "
              f"relaxing after it {fp['relax_s'] / 60:.0f} min")
    print(f"wrote {RESULTS / stem}.json/.csv/.png")
    bed.close()
    return 0


def report_craters(cr: dict) -> None:
    for k, c in cr.items():
        print(f"crater ({k.replace('_', ' ')}): depth {c['depth_m'] * 1e3:.1f} mm, width {c['width_m'] * 1e3:.0f} mm "
              f"(x {c['rim_left_x_m']:.3f}-{c['rim_right_x_m']:.3f} m); mound {c['mound_height_m'] * 1e3:.1f} mm at x = {c['mound_x_m']:.3f} m")


def replot(stem: str) -> int:
    """Crater fields and the figure again from an existing JSON (no simulation)."""
    path = RESULTS / f"{stem}.json"
    out = json.loads(path.read_text())
    out["impact"]["crater"] = craters(out)
    path.write_text(json.dumps(out, indent=1) + "\n")
    figure(out, RESULTS / f"{stem}.png")
    report_craters(out["impact"]["crater"])
    print(f"rewrote {path} and its .png")
    return 0


def figure(out: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 8))
    a1, a3 = fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)
    a2 = fig.add_subplot(2, 1, 2)
    t, ke = np.array(out["ke_series"]["t_s"]), np.array(out["ke_series"]["ke_J"])
    a1.plot(t, ke * 1e3, "k-", lw=1.2)
    tz = out["impact"]["ke_zero_time_s"]
    if tz is not None:
        a1.axvline(tz, color="C3", ls="--", lw=1, label=f"KE < {out['impact']['ke_zero_fraction']:g} KE0 from {tz:.3f} s")
    a1.axvspan(0.06, 0.07, color="C0", alpha=0.15, label="paper: KE reaches 0 (0.06-0.07 s)")
    a1.set_xlabel("time from first contact (s)")
    a1.set_ylabel("projectile kinetic energy (mJ)")
    b = out["bed"]
    fig.suptitle(f"LAMMPS GRANULAR: {b['grains']} disks, {b['width_m']:g} x {b['depth_m']:g} m bin, "
                 f"{out['projectile']['angle_deg']:g} deg, {out['projectile']['speed_m_s']:g} m/s")
    a1.legend(fontsize=8)
    a3.semilogy(t, np.maximum(ke / ke[0], 1e-12), "k-", lw=1.2)
    a3.axvspan(0.06, 0.07, color="C0", alpha=0.15)
    a3.set_xlabel("time from first contact (s)")
    a3.set_ylabel("KE / KE0")
    s = out["surface"]
    x = np.array(s["x_m"])
    a2.plot(x * 1e3, np.array(s["before_m"]) * 1e3, color="0.5", lw=1, label="before")
    a2.plot(x * 1e3, np.array(s["after_m"]) * 1e3, color="k", lw=1.2, label="after")
    fx, fy = out["relax_after_impact"]["projectile_position_m"]
    r = 0.5 * out["projectile"]["diameter_m"]
    phi = np.linspace(0, 2 * np.pi, 100)
    a2.plot((fx + r * np.cos(phi)) * 1e3, (fy + r * np.sin(phi)) * 1e3, color="C3", lw=1.2, label="projectile (final)")
    c, cp = out["impact"]["crater"]["grains_only"], out["impact"]["crater"]["with_projectile"]
    a2.set_xlabel("x (mm)")
    a2.set_ylabel("max grain top per 2 mm column (mm)\n(vertical scale exaggerated)")
    a2.set_title(f"crater depth {c['depth_m'] * 1e3:.1f} mm (grains; {cp['depth_m'] * 1e3:.1f} mm over the projectile), "
                 f"width {c['width_m'] * 1e3:.0f} mm; mound {c['mound_height_m'] * 1e3:.1f} mm", fontsize=10)
    lo = min(np.min(s["after_m"]), fy - r) * 1e3 - 5
    a2.set_ylim(lo, max(np.max(s["after_m"]), np.max(s["before_m"])) * 1e3 + 5)
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
