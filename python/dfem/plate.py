"""The plate push (paper sec. 3.2.2): the model's own yield strain.

A rigid plate ``width`` wide (a box obstacle, 5 cm in the paper) is placed at
the bin centre with its bottom ``gap`` above the highest grain under it, and is
pushed straight down at ``rate`` (m/s) for ``distance`` (m) into the settled
bed, under constant gravity. Every ``sample`` metres of travel the vertical
reaction of the bed on the plate is recorded (its mean over the steps of the sample: contact
forces on a rigid plate chatter from step to step); every ``frame_step`` metres the
grains are stored. The yield point is read from the force curve by the
end of its elastic rise (:func:`dfem.analysis.yielding.yield_point`: the first
peak that carries the weight of the grain column under the plate, and where the
force falls 10 % below the rise's tangent); the model's yield strain is the
median von Mises distortion of the grains under the plate between the frame
before the push and the yield frame, as the paper does it
(:func:`dfem.analysis.yielding.yield_strain`), interpolated linearly in travel
between the two frames that bracket the yield. (The strain over the elastic rise
alone is reported too, as ``strain_over_rise``; it depends on where a noisy
rise starts: 2.4e-2, 7.6e-3 and 1.2e-2 at 5, 10 and 20 mm/s, against 3.5e-2,
2.8e-2 and 2.9e-2 for the strain from the start.)

Rate. The paper pushes at 0.25 mm/s: 40 s, 55 million steps of 0.73 us here.
What must stay small is the inertial number I = (v / w) d / sqrt(P / rho)
(strain rate v / w under a plate of width w, grain size d, confining pressure
P): I < 1e-3 is quasi-static in the usual sense. Mass scaling (density times s,
gravity over s so that the weight is unchanged) lengthens the step by sqrt(s)
but raises I by sqrt(s) at the same rate: for a given I it costs the same
number of steps as a slower push, so dfem raises the rate instead. Measured on
the small bed (benchmarks/bench_yield_rate.py, docs/yield-and-skin.md), the
threshold moved by 24 % between 5 and 10 mm/s and by more above: no rate above
the slowest measured, 5 mm/s, is shown safe, and that is the default. A push
that is not slow enough shows it: after each failure the grains under the
plate fall away from it and it travels about 2 v^2 / g with no force at all.

Outputs in ``out_dir``: ``yield.json`` (the threshold, the rule, the yield
point, the run), ``force_curve.csv`` (travel m, force N, time s),
``push_frames.h5`` (grain vertices at every frame) and
``force_displacement.png``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from . import paper
from .analysis import defaults
from .analysis.geometry import free_surface_profile, grain_areas
from .analysis.yielding import grains_under_plate, yield_point, yield_strain
from .io import RunFileError, open_run
from .progress import Progress
from .scene import from_toml
from .simulation import make_simulation

SCHEMA = "dfem.yield/1"
#: The slowest push rate measured on the shipped small bed, m/s: no faster rate kept the
#: threshold within 10 % of it (benchmarks/results/yield_rate.json; docs/yield-and-skin.md),
#: so there is no measured "safe" faster rate yet. 20x the paper's 0.25 mm/s.
DEFAULT_RATE = 0.005
PLATE_THICKNESS = 0.01  # m, the plate box's height (rigid: any thickness well above an overlap)
DEFAULT_GAP = 2.0e-4  # m, plate bottom above the highest grain under it at the start
DEFAULT_SAMPLE = 5.0e-6  # m of travel between force samples
DEFAULT_FRAME_STEP = 1.0e-5  # m of travel between stored frames (an elastic rise spans a few tens of um)


def _positive(name, value, unit):
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r}: must be a finite number > 0 ({unit})")
    return float(value)


def plate_vertices(x_centre, bottom, width, thickness=PLATE_THICKNESS):
    """Counter-clockwise corners (4, 2) of a plate `width` wide (m) whose bottom is at `bottom` (m)."""
    h = 0.5 * width
    return np.array([[x_centre - h, bottom], [x_centre + h, bottom], [x_centre + h, bottom + thickness],
                     [x_centre - h, bottom + thickness]])


class PlatePush:
    """A settled bed with a rigid plate above its centre, ready to push (the engine behind
    :func:`yield_test`; tests and studies drive it directly). SI units.

    bed : settled bed file. width : m. gap : m, plate bottom above the highest grain under it.
    rate : m/s, downward plate speed from the start. mass_scaling : grain density multiplier
    (gravity divided by it: the weight is unchanged; >= 1). threads : engine threads.

    Attributes: sim (the engine), index (the plate's obstacle index), x (plate centre, m),
    bottom0 (m), vertices_ref ((n_grains, 3, 2) m, the bed before the push), triangles (grain
    connectivity), column_weight (N per metre of thickness, grains under the plate), scene, model.
    """

    def __init__(self, bed, width=paper.PLATE_WIDTH, gap=DEFAULT_GAP, rate=DEFAULT_RATE, mass_scaling=1.0,
                 threads=None):
        width = _positive("width", width, "m")
        rate = _positive("rate", rate, "m/s")
        if not (isinstance(gap, (int, float)) and math.isfinite(gap) and gap >= 0):
            raise ValueError(f"gap = {gap!r}: must be a finite number >= 0 (m)")
        if not (isinstance(mass_scaling, (int, float)) and math.isfinite(mass_scaling) and mass_scaling >= 1.0):
            raise ValueError(f"mass_scaling = {mass_scaling!r}: must be a finite number >= 1")
        with open_run(bed) as b:
            if b.kind != "bed":
                raise RunFileError(f"{bed}: is a {b.kind!r} file, expected a settled bed (dfem settle)")
            if b.checkpoint is None or not str(b.attrs.get("status", "")).startswith("complete"):
                raise ValueError(f"{bed}: the bed is not settled (status {b.attrs.get('status')!r}); "
                                 "run `dfem settle` to the end")
            scene = from_toml(b.scene_text)
            state, _ = b.checkpoint
            model = b.model
            v_ref = b.grain_vertices(-1)
        if width >= model.bin_width:
            raise ValueError(f"width = {width} m: the plate must be narrower than the bin ({model.bin_width} m)")
        if threads is not None:
            scene.numerics.threads = int(threads)
        self.scene, self.model, self.width, self.rate, self.gap = scene, model, width, rate, float(gap)
        self.mass_scaling = float(mass_scaling)
        self.vertices_ref = v_ref
        self.triangles = model.triangles[model.grain_elements]
        self.x = 0.5 * model.bin_width
        half = 0.5 * width
        self.bottom0 = float(free_surface_profile(v_ref, self.x - half, self.x + half).y.max()) + gap
        g = scene.gravity.g
        self.column_weight = column_weight(v_ref, self.x, width, scene.materials.grain.density, g, model.thickness)
        self.grain_weight = float(scene.materials.grain.density * g * model.thickness
                                  * grain_areas(v_ref).sum())
        sim = make_simulation(model, scene, mass_scaling=mass_scaling, ledger_interval=10**9)
        sim.set_gravity([0.0], [[0.0, -g / mass_scaling]])
        sim.load_state(state)
        self.index = sim.add_polygon("plate", plate_vertices(self.x, self.bottom0, width))
        self.sim = sim
        self.t0, self.step0 = sim.time, sim.step_count
        # The engine integrates an obstacle's velocity table from t = 0: at rest until the bed's
        # time t0, then ramped to -rate over a small part of the gap (before any contact).
        self.ramp = max(0.1 * self.gap / rate, 10 * sim.dt)
        self._table = ([0.0, self.t0, self.t0 + self.ramp], [[0.0, 0.0], [0.0, 0.0], [0.0, -rate]])
        sim.set_obstacle_velocity(self.index, *self._table)
        self.y0 = float(sim.obstacle_positions[self.index][1])

    def travel(self):
        """How far the plate has moved down since the start, m."""
        return self.y0 - float(self.sim.obstacle_positions[self.index][1])

    def advance(self, steps):
        """Runs `steps` steps; returns the mean vertical force of the bed on the plate over them, N
        (contact forces on a rigid plate chatter from step to step: the mean is the impulse over the time)."""
        impulse = 0.0
        k = self.index
        for _ in range(int(steps)):
            self.sim.step(1)
            impulse += float(self.sim.reactions[k][1])
        return impulse / max(1, int(steps))

    def hold(self, ramp=None):
        """Stops the plate from now on (its speed ramped to zero over `ramp` s, default 10 steps)."""
        t = self.sim.time
        ramp = 10 * self.sim.dt if ramp is None else float(ramp)
        times, vel = self._table
        self._table = (times + [t, t + ramp], vel + [[0.0, -self.rate], [0.0, 0.0]])
        self.sim.set_obstacle_velocity(self.index, *self._table)

    def grains(self):
        """Current grain vertices, (n_grains, 3, 2) m."""
        return self.sim.positions[self.triangles]


def yield_test(bed, out_dir, *, rate=DEFAULT_RATE, distance=paper.PLATE_PUSH_DISTANCE, width=paper.PLATE_WIDTH,
               gap=DEFAULT_GAP, sample=DEFAULT_SAMPLE, frame_step=DEFAULT_FRAME_STEP, mass_scaling=1.0,
               threads=None, quiet=False):
    """Pushes a rigid plate into the settled bed file `bed` and measures the model's yield strain.

    rate : m/s, plate speed. distance : m of travel after the start (the gap included).
    width : m, plate width (paper: 0.05). gap : m, plate bottom above the highest grain
    under it at the start. sample, frame_step : m of travel between force samples and
    between stored frames. mass_scaling : grain density multiplier (gravity divided by
    it, so the weight is unchanged; >= 1). threads : engine threads (default the scene's).
    Writes yield.json, force_curve.csv, push_frames.h5 and force_displacement.png into
    `out_dir`; returns the yield.json dict (threshold under ``threshold``).
    """
    distance = _positive("distance", distance, "m")
    sample = _positive("sample", sample, "m")
    frame_step = _positive("frame_step", frame_step, "m")
    if isinstance(gap, (int, float)) and gap >= distance:
        raise ValueError(f"gap = {gap} m: must be below the travel distance = {distance} m")
    wall0, cpu0 = time.monotonic(), time.process_time()
    push = PlatePush(bed, width=width, gap=gap, rate=rate, mass_scaling=mass_scaling, threads=threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sim = push.sim
    t_end = push.t0 + distance / push.rate + 0.5 * push.ramp
    steps_per_sample = max(1, round(sample / push.rate / sim.dt))
    frame_every = max(1, round(frame_step / sample))
    travel, force, times = [0.0], [0.0], [push.t0]
    frames, frame_travel = [push.vertices_ref], [0.0]
    progress = Progress(f"yield push {1e3 * push.rate:g} mm/s", t_end, quiet)
    n = 0
    stopped = None
    try:
        while sim.time < t_end:
            f = push.advance(steps_per_sample)
            progress.update(sim.step_count, sim.time, sim.dt)
            n += 1
            d = push.travel()
            travel.append(d)
            force.append(f)
            times.append(sim.time)
            if n % frame_every == 0:
                frames.append(push.grains())
                frame_travel.append(d)
    except (Exception, KeyboardInterrupt) as e:
        # A failed or interrupted push keeps what it measured: the outputs below are
        # written for the travel so far (yield.json says where and why it stopped).
        stopped = e
    progress.done(f"{travel[-1] * 1e3:.2f} mm pushed" + (" (stopped)" if stopped else ""))
    if stopped is not None and len(travel) < 3:
        raise stopped  # nothing measured yet worth keeping
    d, f = np.asarray(travel), np.asarray(force)
    frames_arr, ft = np.asarray(frames), np.asarray(frame_travel)
    plate = {"width_m": push.width, "x_m": push.x, "rate_m_s": push.rate, "distance_m": distance, "gap_m": push.gap,
             "thickness_m": PLATE_THICKNESS}
    run = {"dt_s": sim.dt, "mass_scaling": push.mass_scaling, "sample_m": sample, "n_samples": int(d.size),
           "n_frames": int(len(frames_arr)), "threads": push.scene.numerics.threads,
           "steps": int(sim.step_count - push.step0), "wall_time_s": time.monotonic() - wall0,
           "cpu_time_s": time.process_time() - cpu0, "complete": stopped is None,
           "stopped": None if stopped is None else f"{type(stopped).__name__}: {stopped} "
                                                   f"(at {1e3 * travel[-1]:.3f} mm of travel, t = {sim.time:.6f} s)"}
    result = _result(d, f, frames_arr, ft, push.x, push.width, bed, push.column_weight, plate, run)
    _write(out, result, d, f, np.asarray(times) - push.t0, frames_arr, ft)
    if stopped is not None:
        raise stopped
    return result


def _result(d, f, frames, ft, x_c, width, bed, weight, plate, run):
    """yield.json from the force curve (travel d m, force f N) and the frames (vertices at travel ft m)."""
    yp = yield_point(d, f, min_peak=weight)
    out = {
        "schema": SCHEMA,
        "bed": str(bed),
        "bed_abs": str(Path(bed).resolve()),
        "threshold": None,
        "threshold_source": None,
        "rule": {
            "yield": "end of the elastic rise: force smoothed over "
                     f"{defaults.YIELD_SMOOTHING:g} m; elastic tangent fitted between {defaults.YIELD_RISE_LOW:g} and "
                     f"{defaults.YIELD_RISE_HIGH:g} of the first peak that reaches the weight of the grain column "
                     f"under the plate; yield where the force falls {defaults.YIELD_DEPARTURE:.0%} below the tangent "
                     "(dfem.analysis.yielding.yield_point)",
            "strain": "median von Mises distortion (Almansi, centroid displacements) between the frame before the "
                      "push and the yield (the paper's procedure), over grains with centroid under the plate and "
                      "within half its width below the surface; interpolated linearly in travel between the frames "
                      "that bracket the yield (strain_over_rise: the same from the start of the elastic rise)",
        },
        "yield": {"found": yp.found, "reason": yp.reason, "travel_m": _f(yp.displacement), "force_n": _f(yp.force),
                  "rise_start_m": _f(yp.rise_start), "elastic_slope_n_per_m": _f(yp.elastic_slope),
                  "peak_travel_m": _f(yp.peak_displacement), "peak_force_n": _f(yp.peak_force)},
        "strain": None,
        "strain_over_rise": None,
        "plate": plate,
        "column_weight_n": weight,
        "max_force_n": float(f.max()),
        "paper_threshold": paper.YIELD_STRAIN,
        "run": run,
    }
    if yp.found and yp.displacement <= ft[-1]:
        k0 = int(np.clip(np.searchsorted(ft, yp.rise_start, side="right") - 1, 0, len(ft) - 2))
        out["strain"] = _strain_at(frames, ft, 0, yp.displacement, x_c, width)
        out["strain_over_rise"] = _strain_at(frames, ft, k0, yp.displacement, x_c, width)
        out["threshold"] = out["strain"]["median"]
        out["threshold_source"] = f"plate push on {Path(bed).name} at {plate['rate_m_s']:g} m/s (dfem yield)"
    elif yp.found:
        out["yield"]["reason"] = "the yield lies past the last stored frame"
    return out


def _strain_at(frames, ft, ref, travel, x_c, width):
    """Distortion statistics of the grains under the plate between frame `ref` and `travel` (m),
    interpolated linearly between the two frames that bracket it."""
    j = int(np.clip(np.searchsorted(ft, travel), max(ref, 0) + 1, len(ft) - 1))
    s0 = yield_strain(frames[ref], frames[j - 1], x_c, width) if j - 1 > ref else None
    s1 = yield_strain(frames[ref], frames[j], x_c, width)
    w = float(np.clip((travel - ft[j - 1]) / (ft[j] - ft[j - 1]), 0.0, 1.0))
    pick = lambda name: float((1 - w) * (getattr(s0, name) if s0 else 0.0) + w * getattr(s1, name))  # noqa: E731
    return {"median": pick("median"), "q25": pick("q25"), "q75": pick("q75"), "q90": pick("q90"),
            "n_grains": s1.n_grains, "reference_frame": ref, "frames": [j - 1, j],
            "frame_travel_m": [float(ft[j - 1]), float(ft[j])]}


def reanalyse(out_dir):
    """Reads the push written in `out_dir` (force_curve.csv, push_frames.h5, yield.json) and
    rewrites yield.json with the current yield rule; returns it."""
    import h5py

    out = Path(out_dir)
    old = json.loads((out / "yield.json").read_text())
    c = np.loadtxt(out / "force_curve.csv", delimiter=",", skiprows=1, ndmin=2)
    with h5py.File(out / "push_frames.h5", "r") as h:
        frames, ft = h["vertices"][()], h["travel_m"][()]
    plate = old["plate"]
    result = _result(c[:, 0], c[:, 1], frames, ft, plate["x_m"], plate["width_m"], old["bed"], old["column_weight_n"],
                     plate, old["run"])
    _write(out, result, c[:, 0], c[:, 1], c[:, 2], frames, ft, frames_too=False)
    return result


def column_weight(vertices, plate_x, width, density, g, thickness=1.0):
    """Weight (N per `thickness` m) of the grains whose centroids lie under the plate's
    footprint, floor to surface: density x g x their area.

    vertices : (n_grains, 3, 2) m. plate_x, width : m. density : kg/m^3. g : m/s^2."""
    mask = grains_under_plate(vertices, plate_x, width, depth=np.inf)
    return float(density * g * thickness * grain_areas(vertices)[mask].sum())


def _f(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _write(out, result, d, f, t, frames, ft, frames_too=True):
    import h5py

    (out / "yield.json").write_text(json.dumps(result, indent=2))
    np.savetxt(out / "force_curve.csv", np.column_stack([d, f, t]), delimiter=",", header="travel_m,force_n,time_s",
               comments="")
    if frames_too:
        with h5py.File(out / "push_frames.h5", "w") as h:
            h["vertices"] = frames
            h["travel_m"] = ft
            h.attrs["units"] = "m"
    fig = _figure(result, d, f)
    fig.savefig(out / "force_displacement.png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)


def _figure(result, d, f):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    yp = yield_point(d, f, min_peak=result["column_weight_n"])
    ax.plot(1e3 * d, f, lw=0.4, color="0.7", label="reaction on the plate (sample means)")
    ax.plot(1e3 * d, yp.smoothed, lw=0.9, color="C0", label="smoothed")
    y = result["yield"]
    if y["found"]:
        x = np.array([y["rise_start_m"], y["travel_m"]])
        ax.plot(1e3 * x, y["elastic_slope_n_per_m"] * (x - y["rise_start_m"]), "k--", lw=0.8, label="elastic tangent")
        thr = result["threshold"]
        ax.plot(1e3 * y["travel_m"], y["force_n"], "ro",
                label=f"yield: {1e3 * y['travel_m']:.3f} mm" + (f", threshold {thr:.2e}" if thr is not None else ""))
    else:
        ax.set_title(f"no yield point: {y['reason']}", fontsize=8)
    ax.axhline(result["column_weight_n"], color="grey", lw=0.8, ls=":", label="weight of the column under the plate")
    ax.set_xlabel("plate travel (mm)")
    ax.set_ylabel("force on the plate (N per m)")
    ax.set_title(f"plate push at {1e3 * result['plate']['rate_m_s']:g} mm/s", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def read_threshold(path):
    """(threshold, source text) from a yield.json written by :func:`yield_test`; ValueError if it has none."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"--threshold-from {path}: cannot read a yield.json ({e})") from None
    if data.get("schema") != SCHEMA:
        raise ValueError(f"--threshold-from {path}: schema {data.get('schema')!r}, expected {SCHEMA!r} (a dfem yield output)")
    thr = data.get("threshold")
    if not (isinstance(thr, (int, float)) and math.isfinite(thr) and thr > 0):
        reason = (data.get("yield") or {}).get("reason") or "no threshold in the file"
        raise ValueError(f"--threshold-from {path}: the push found no yield threshold ({reason})")
    return float(thr), f"{p} ({data.get('threshold_source')})"
