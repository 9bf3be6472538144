"""What accuracy costs in time: every numerical knob of an impact, measured.

On the shipped settled `small` bed, one 30 deg, 5 m/s impact of 40 ms is run
with the defaults and with each knob moved (time step factor, contact
stiffness, contact resolution, mesh refinement of the disk, bulk viscosity,
rigid vs deformable projectile and grains, element law, narrow phase). For each: wall
time, steps, largest energy balance error, deepest overlap, and the deviation
of the projectile's final velocity and deepest penetration from a reference
run with the most accurate settings (half the time step, four times the
contact resolution, refined disk). Writes benchmarks/results/tradeoff.json, a
plot benchmarks/results/tradeoff.png (penetration deviation and energy balance
error against wall time), and prints the table.

Granular impacts are chaotic: any perturbation (one knob, or the last bit of a
sum) moves the final velocity by about 0.1-0.2 m/s of 5 m/s after the projectile
has ploughed through the grains. Deviations at that level are the spread of the
ensemble, not an error a knob makes; the penetration depth is the steadier
measure, and the energy balance the direct witness of the integration error.

    python benchmarks/bench_tradeoff.py [--duration 0.04] [--rounds 3]
"""

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"

VARIANTS = [
    ("defaults", {}),
    ("dt_safety 0.5", {"numerics": {"dt_safety": 0.5}}),
    ("dt_safety 0.9", {"numerics": {"dt_safety": 0.9}}),
    ("dt_safety 0.95", {"numerics": {"dt_safety": 0.95}}),
    ("penalty x 0.3", {"numerics": {"penalty_scale": 0.3}}),
    ("penalty x 3", {"numerics": {"penalty_scale": 3.0}}),
    ("contact resolution 40", {"numerics": {"contact_resolution": 40.0}}),
    ("disk refinement 1 (128 quads)", {"projectile": {"refinement": 1}}),
    ("bulk viscosity off", {"effects": {"bulk_viscosity": False}}),
    ("rigid projectile", {"projectile": {"rigid": True}}),
    ("rigid grains", {"run": {"grains_rigid": True}}),
    ("rigid grains and projectile", {"run": {"grains_rigid": True}, "projectile": {"rigid": True}}),
    ("corotational elements", {"numerics": {"element_law": "corotational"}}),
    ("parry2d narrow phase", {"numerics": {"narrow_phase": "parry"}}),
    ("node-to-face narrow phase", {"numerics": {"narrow_phase": "node_to_face"}}),
    ("slab narrow phase", {"numerics": {"narrow_phase": "slab"}}),
    ("local dashpot off", {"numerics": {"local_damping": 0.0}}),
    ("contact damping off", {"effects": {"contact_damping": False}}),
]
REFERENCE = {"numerics": {"dt_safety": 0.45, "contact_resolution": 40.0}, "projectile": {"refinement": 1}}


def run(bed, scene, out):
    from dfem.impact import impact
    from dfem.io import open_run

    t = time.monotonic()
    s = impact(bed, out, scene, quiet=True)
    wall = time.monotonic() - t
    with open_run(out) as r:
        tr = r.track
        e = r.energies
        pos = np.asarray(tr["position"])
        surface = float(tr.attrs["surface_y"])
        radius = float(tr.attrs["radius"])
        depth = surface - (pos[:, 1].min() - radius)
        return {
            "wall_s": wall,
            "steps": s["steps"],
            "dt_s": s["dt_s"],
            "balance_max": float(np.nanmax(e["balance_relative"])),
            "max_overlap_fraction": s["max_overlap_fraction"],
            "final_velocity": [float(v) for v in tr["velocity"][-1]],
            "penetration_m": depth,
        }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=0.04)
    ap.add_argument("--rounds", type=int, default=1,
                    help="runs of every variant, interleaved; the wall time is their median (the runs are deterministic)")
    args = ap.parse_args()
    from dfem._core import SimulationError
    from dfem.cli import packaged_small_bed
    from dfem.scene import from_dict, preset

    bed = packaged_small_bed()
    base = {"projectile": {"angle_deg": 30.0, "speed": 5.0}, "run": {"duration": args.duration, "stop_at_rest": False, "stop_when_left": False},
            "effects": {"stress_output": False}, "outputs": {"frame_interval": 1.0}}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        def scene_of(over):
            merged = json.loads(json.dumps(base))
            for k, v in over.items():
                merged.setdefault(k, {}).update(v)
            return from_dict(merged, base=preset("small"))

        ref = run(bed, scene_of(REFERENCE), Path(tmp) / "ref.h5")
        walls: dict[str, list[float]] = {name: [] for name, _ in VARIANTS}
        for k in range(args.rounds):
            for name, over in VARIANTS:
                if k > 0 and not walls[name]:
                    continue  # it failed in the first round: the runs are deterministic
                t = time.monotonic()
                try:
                    r = run(bed, scene_of(over), Path(tmp) / "v.h5")
                except SimulationError as e:
                    # a knob that breaks the run is a result too: kept, with where it failed
                    rows.append({"name": name, "error": e.kind, "message": str(e), "wall_s": time.monotonic() - t})
                    print(f"  {name}: failed ({e.kind} at step {e.step})", file=sys.stderr)
                    continue
                walls[name].append(r["wall_s"])
                print(f"  {name}: {r['wall_s']:.1f} s", file=sys.stderr)
                if k == 0:
                    dv = math.hypot(*(np.subtract(r["final_velocity"], ref["final_velocity"])))
                    r.update(name=name, velocity_deviation_m_s=dv, penetration_deviation_m=abs(r["penetration_m"] - ref["penetration_m"]))
                    rows.append(r)
        for r in rows:
            if "error" not in r:
                r["wall_s_rounds"] = walls[r["name"]]
                r["wall_s"] = float(np.median(walls[r["name"]]))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "tradeoff.json").write_text(json.dumps({"duration_s": args.duration, "rounds": args.rounds, "reference": ref, "rows": rows},
                                                      indent=2))
    print(f"{'variant':<32} {'wall s':>7} {'steps':>7} {'dt us':>6} {'balance':>8} {'overlap':>8} {'dv m/s':>8} {'dpen mm':>8}")
    for r in rows:
        if "error" in r:
            print(f"{r['name']:<32} {r['wall_s']:7.1f} failed: {r['message']}")
            continue
        print(f"{r['name']:<32} {r['wall_s']:7.1f} {r['steps']:7d} {1e6 * r['dt_s']:6.3f} {r['balance_max']:8.2e} {r['max_overlap_fraction']:8.3f} "
              f"{r['velocity_deviation_m_s']:8.3f} {1e3 * r['penetration_deviation_m']:8.3f}")
    print(f"reference (dt_safety 0.45, contact resolution 40, refined disk): {ref['wall_s']:.1f} s, {ref['steps']} steps")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.8))
    ok = [r for r in rows if "error" not in r]
    # The steadier witnesses of a knob's error (the final velocity is mostly the chaotic spread):
    # the deepest penetration against the reference's, and the energy balance.
    panels = ((lambda r: max(1e3 * r["penetration_deviation_m"], 1e-3), "deepest penetration: deviation from the reference, mm"),
              (lambda r: r["balance_max"], "largest energy balance error (relative)"))
    for i, (value, label) in enumerate(panels):
        ax = fig.add_subplot(1, 2, i + 1)
        for r in ok:
            ax.scatter(r["wall_s"], value(r))
            ax.annotate(r["name"], (r["wall_s"], value(r)), fontsize=6, xytext=(3, 3), textcoords="offset points")
        ax.scatter(ref["wall_s"], 1e-3 if i == 0 else ref["balance_max"], marker="*", color="k")
        ax.annotate("reference" + (" (0)" if i == 0 else ""), (ref["wall_s"], 1e-3 if i == 0 else ref["balance_max"]), fontsize=6, xytext=(3, 3),
                    textcoords="offset points")
        ax.set_yscale("log")
        ax.set_xlabel(f"wall time of a {args.duration * 1e3:g} ms impact on the small bed (s)")
        ax.set_ylabel(label)
    fig.suptitle("what accuracy costs: one knob at a time (median wall time of the rounds)")
    fig.tight_layout()
    fig.savefig(RESULTS / "tradeoff.png", dpi=120)
    print(f"wrote {RESULTS / 'tradeoff.json'} and tradeoff.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
