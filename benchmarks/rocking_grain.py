"""One grain rocking on two point supports: how much energy each change of support takes,
against Housner's rocking block (1963).

A CST grain of the small preset's material (base 4.24 mm, apex up, the size of the paper
bed's grain 1308, docs/settling.md) rests on the apexes of two fixed triangle obstacles at
+-s, comes to rest under gravity, and is set rocking by a spin. At every change of the set
of supports its mechanical energy above rest (kinetic, strain, the contacts' springs and
gravity's, J per metre of thickness) is recorded; the ratio after / before is the share a
change keeps (a handover from one support to the other is two changes, through both). Housner's share for a plastic handover of a rigid body from one support to
the other, angular momentum about the new one kept, is
``((J - m (s^2 - h^2)) / (J + m (s^2 + h^2)))^2`` with J the polar moment about the centroid
and h its height above the supports; a bouncing handover (restitution 0.5) keeps more. J is
the lumped nodal masses' (4 times the triangle's exact moment, see docs/settling.md), so
Housner's share is given for both.

    python benchmarks/rocking_grain.py [--supports 1.5 0.3 0.1] [--spin 0.05] [--rigid]

Writes benchmarks/results/rocking_grain.json and prints a table.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from dfem import _core
from dfem.scene import preset
from dfem.simulation import material_rows

RESULTS = Path(__file__).resolve().parent / "results" / "rocking_grain.json"
HALF, HEIGHT = 2.12e-3, 2.12e-3  # m, half base and height of the grain


def rock(s: float, spin: float, rigid: bool, duration: float = 0.02) -> dict:
    """Supports at +-`s` (m), spin `spin` (rad/s) after 20 k steps at rest; the energy at
    each change of supports over `duration` (s)."""
    scene = preset("small")
    nodes = np.array([[-HALF, 0.0], [HALF, 0.0], [0.0, HEIGHT]])
    sim = _core.Simulation(nodes, material_rows(scene)[:1], np.array([0]), triangles=np.array([[0, 1, 2]]),
                           body_rigid=np.array([rigid]), friction=scene.materials.friction,
                           restitution=scene.materials.restitution, config={"threads": 1})
    for x in (-s, s):
        sim.add_polygon(f"support at {x:+.4f} m", np.array([[x - 1e-3, -1e-3], [x + 1e-3, -1e-3], [x, 0.0]]))
    sim.set_gravity(np.array([0.0]), np.array([[0.0, -9.81]]))
    sim.step(20_000)

    def energy() -> float:
        # The grain's mechanical energy: kinetic, strain, the contacts' springs and gravity's.
        e = sim.energies
        return e["kinetic"] + e["strain"] + e["contact_elastic"] + e["gravity_potential"]

    rest = energy()
    sim.set_body_velocity(0, (0.0, 0.0), spin)
    sim.step(1)
    events, prev, t_end = [], None, sim.time + duration
    e0 = energy() - rest
    while sim.time < t_end:
        sim.step(20)
        on = tuple(sorted({int(b) for b in sim.contacts()["element_b"]}))
        if on != prev:
            events.append({"time_s": sim.time, "supports": len(on), "energy_J": energy() - rest})
            prev = on
    e = [ev["energy_J"] for ev in events]
    m = float(sim.node_masses.sum())
    h = HEIGHT / 3.0
    lumped = float((sim.node_masses * ((nodes - nodes.mean(axis=0)) ** 2).sum(axis=1)).sum())
    housner = lambda j: ((j - m * (s * s - h * h)) / (j + m * (s * s + h * h))) ** 2
    kept = [b / a for a, b in zip(e, e[1:]) if a > 0.0]  # the share each change of supports keeps
    return {"support_half_spacing_m": s, "spin_rad_s": spin, "rigid": rigid, "energy_at_kick_J": e0,
            "energy_end_J": energy() - rest, "changes": len(events) - 1, "kept_per_change": kept,
            "housner_plastic_lumped": housner(lumped), "housner_plastic_exact": housner(lumped / 4.0), "events": events}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--supports", type=float, nargs="+", default=[1.5, 0.3, 0.1], help="half spacing of the supports, mm")
    ap.add_argument("--spin", type=float, default=0.05, help="rad/s")
    ap.add_argument("--rigid", action="store_true", help="a rigid grain (its results replace the deformable one's)")
    a = ap.parse_args()
    rows = [rock(s * 1e-3, a.spin, a.rigid) for s in a.supports]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps({"rows": rows}, indent=1))
    print(f"{'supports mm':>12}{'energy at kick J':>18}{'changes':>10}  {'kept per change (first 6)':<34}"
          f"{'Housner, lumped / exact moment':>32}{'energy end J':>14}")
    for r in rows:
        kept = ", ".join(f"{k:.2f}" for k in r["kept_per_change"][:6])
        print(f"{'+-%g' % (1e3 * r['support_half_spacing_m']):>12}{r['energy_at_kick_J']:>18.2e}{r['changes']:>10}  {kept:<34}"
              f"{r['housner_plastic_lumped']:>20.3f} / {r['housner_plastic_exact']:.3f}{r['energy_end_J']:>14.1e}")


if __name__ == "__main__":
    main()
