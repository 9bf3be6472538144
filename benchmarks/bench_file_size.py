"""Disk use per impact file: frames, compression, and what a 300-run sweep needs.

One short impact (30 deg, 5 m/s) on the shipped small bed is written with each
frame compression (``outputs.compression`` none / lzf / gzip 1 / gzip 4) and a
frame every millisecond. Each file's bytes are split into the frame datasets
(per frame), the track and the energy ledger (rows per simulated second, stored in
chunks of 4096 rows allocated whole) and the rest (model, scene, checkpoint); the
size of a run of ``--target-duration`` at ``--target-interval`` between frames
follows from those (and with 5 frames: ``frame_interval = 0.05``), and for the
``paper`` bed (8,533 grains) by scaling frames, model and checkpoint with the number
of grains (an estimate, not a measurement). Writes
benchmarks/results/file_size.json and prints the table.

    python benchmarks/bench_file_size.py [--duration 0.01] [--threads 1]
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PAPER_GRAINS = 8533  # grains of the settled paper bed (README)
SPARSE_FRAMES = 5  # a 0.2 s run with outputs.frame_interval = 0.05
VARIANTS = [("none", {"compression": "none"}), ("lzf", {"compression": "lzf"}),
            ("gzip 1", {"compression": "gzip", "compression_level": 1}), ("gzip 4", {"compression": "gzip", "compression_level": 4})]


def _storage(group) -> int:
    total = 0

    def visit(_, obj):
        nonlocal total
        if isinstance(obj, h5py.Dataset):
            total += obj.id.get_storage_size()

    group.visititems(visit)
    return total


def _rows_bytes(group, scale: float) -> tuple[int, int]:
    """(stored bytes now, bytes once every dataset of `group` has `scale` times its rows),
    chunks allocated whole."""
    now = later = 0
    for ds in group.values():
        if not isinstance(ds, h5py.Dataset) or ds.chunks is None:
            continue
        row = ds.dtype.itemsize * max(1, int(np.prod(ds.shape[1:], dtype=np.int64)))
        c = ds.chunks[0]
        now += ds.id.get_storage_size()
        later += -(-int(round(ds.shape[0] * scale)) // c) * c * row
    return now, later


def main():
    from dfem.cli import packaged_small_bed
    from dfem.impact import impact
    from dfem.scene import from_dict, preset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.01, help="s of impact per file (default 0.01)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--target-duration", type=float, default=0.2, help="s, the run length to extrapolate to (the default run.duration)")
    ap.add_argument("--target-interval", type=float, default=0.005, help="s between frames to extrapolate to (the default)")
    ap.add_argument("--variants", default=",".join(n for n, _ in VARIANTS), help="comma list of " + ", ".join(n for n, _ in VARIANTS))
    args = ap.parse_args()
    bed = packaged_small_bed()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        chosen = [v.strip() for v in args.variants.split(",")]
        for name, outputs in [v for v in VARIANTS if v[0] in chosen]:
            over = {"projectile": {"angle_deg": 30.0, "speed": 5.0}, "run": {"duration": args.duration},
                    "outputs": {"frame_interval": 0.001, **outputs}, "numerics": {"threads": args.threads}}
            scene = from_dict(over, base=preset("small"))
            path = Path(tmp) / f"{name.replace(' ', '')}.h5"
            t = time.monotonic()
            s = impact(bed, path, scene, quiet=True)
            wall = time.monotonic() - t
            with h5py.File(path, "r") as f:
                n = int(f["frames"].attrs["n_frames"])
                frames = _storage(f["frames"])
                grains = int(len(f["model/triangles"]))
                scale = args.target_duration / s["simulated_time_s"]
                t_now, t_later = _rows_bytes(f["track"], scale)
                e_now, e_later = _rows_bytes(f["energies"], scale)
            size = path.stat().st_size
            rest = size - frames - t_now - e_now
            n_target = int(round(args.target_duration / args.target_interval)) + 1
            target = rest + n_target * frames / n + t_later + e_later
            # The paper bed: frames, model and checkpoint scale with the grains; track and ledger do not.
            paper = (rest + n_target * frames / n) * PAPER_GRAINS / grains + t_later + e_later
            sparse = rest + SPARSE_FRAMES * frames / n + t_later + e_later
            rows.append({"compression": name, "file_bytes": size, "frames": n, "frame_bytes": frames / n,
                         "track_energy_bytes": t_now + e_now, "track_energy_bytes_target": t_later + e_later,
                         "other_bytes": rest, "wall_s": wall, "target_frames": n_target,
                         "target_run_mb": target / 1e6, "target_300_runs_gb": 300 * target / 1e9,
                         "sparse_frames": SPARSE_FRAMES, "sparse_run_mb": sparse / 1e6,
                         "paper_bed_sparse_run_mb_estimate": ((rest + SPARSE_FRAMES * frames / n) * PAPER_GRAINS / grains + t_later + e_later) / 1e6,
                         "paper_bed_run_mb_estimate": paper / 1e6, "paper_bed_300_runs_gb_estimate": 300 * paper / 1e9})
    out = {"bed": "small (shipped)", "duration_s": args.duration, "threads": args.threads,
           "target_duration_s": args.target_duration, "target_frame_interval_s": args.target_interval, "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "file_size.json").write_text(json.dumps(out, indent=2))
    print(f"small bed, frames every 1 ms of a {args.duration:g} s impact; extrapolated to {args.target_duration:g} s "
          f"with a frame every {args.target_interval:g} s")
    print(f"{'compression':12s} {'kB/frame':>9s} {'other kB':>9s} {'wall s':>7s} {'MB/run':>7s} {'GB/300':>7s} "
          f"{'MB/run, 5 frames':>17s} {'paper MB/run (est.)':>20s} {'paper, 5 frames':>16s}")
    for r in rows:
        print(f"{r['compression']:12s} {r['frame_bytes'] / 1e3:9.1f} {r['other_bytes'] / 1e3:9.1f} {r['wall_s']:7.1f} "
              f"{r['target_run_mb']:7.2f} {r['target_300_runs_gb']:7.2f} {r['sparse_run_mb']:17.2f} "
              f"{r['paper_bed_run_mb_estimate']:20.1f} {r['paper_bed_sparse_run_mb_estimate']:16.1f}")


if __name__ == "__main__":
    main()
