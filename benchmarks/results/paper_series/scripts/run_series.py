"""Part of the study's sub-surface series on bed AA, one sweep per run so the order is ours:
stress frames, on after the class is decided until the bed's rms grain speed is below 1e-3 m/s,
at most 0.25 s (the study's defaults are 1e-4 m/s and 0.5 s: too long for this session)."""
import sys
from pathlib import Path
from dfem.scene import load
from dfem.sweep import sweep

if __name__ == "__main__":  # the Dask workers are spawned processes that import this file
    scene = load("paper")
    scene.effects.stress_output = True
    scene.run.bed_rest_speed = 1e-3
    scene.run.duration = 0.25
    for item in sys.argv[1:]:
        angle, speed = item.split(":")
        out = Path("series") / f"a{angle}_v{speed}"
        sweep(["beds/AA.h5"], angle, speed, out, replicates=1, scene=scene, n_workers=1)
