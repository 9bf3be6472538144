"""The ``dfem`` command: demo, scene, settle, impact, yield, sweep, analyze, export, info.

Every long run shows a progress line (``--quiet`` for scripts). Every failure
goes through :func:`main`: one line on stderr naming the file, field or value
and what is allowed, the output file left readable, and the exit status 2 for
bad input, 3 for a run failure (a write that failed included), 130 when
interrupted; ``--debug`` (anywhere on the line) adds the traceback.
"""

from __future__ import annotations

import os

# numpy's OpenBLAS threads busy-wait between calls and steal the engine's cores;
# nothing here needs threaded BLAS (set before numpy is first imported).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from importlib import resources  # noqa: E402
from pathlib import Path  # noqa: E402

from . import __version__, paper  # noqa: E402

#: Exit statuses: bad input, run failure, Ctrl-C (128 + SIGINT), SIGTERM (128 + SIGTERM).
EXIT_INPUT, EXIT_RUN, EXIT_INTERRUPT, EXIT_TERMINATED = 2, 3, 130, 143


class UsageError(ValueError):
    """A command line that cannot be run as given (exit 2)."""


def _scene_with(args, base):
    """`base` with the command-line overrides of the impact options applied."""
    from .scene import from_dict, load

    scene = load(args.scene) if getattr(args, "scene", None) else base
    over: dict = {"projectile": {}, "run": {}, "numerics": {}}
    for key, section, name in [
        ("angle", "projectile", "angle_deg"), ("speed", "projectile", "speed"),
        ("launch", "projectile", "launch"), ("launch_at", "projectile", "launch_at"), ("duration", "run", "duration"),
        ("threads", "numerics", "threads"), ("rigid_grains", "run", "grains_rigid"),
    ]:
        value = getattr(args, key, None)
        if value is not None:
            over[section][name] = value
    scene = from_dict({k: v for k, v in over.items() if v}, base=scene)
    # An aim point and a fixed start exclude each other: the one given replaces the scene's.
    aim_x, start_x = getattr(args, "aim_x", None), getattr(args, "start_x", None)
    if aim_x is not None or start_x is not None:
        scene.projectile.aim_x, scene.projectile.start_x = aim_x, start_x
        scene.validate()
    return scene


def cmd_scene(args) -> int:
    from .scene import load, to_toml

    sys.stdout.write(to_toml(load(args.preset)))
    return 0


def _settle_scene(args):
    from .scene import from_dict, load

    over: dict = {}
    if args.seed is not None:
        over.setdefault("bed", {})["seed"] = args.seed
    if args.mass_scaling is not None:
        over.setdefault("settle", {})["mass_scaling"] = args.mass_scaling
    if args.frame_interval is not None:
        over.setdefault("settle", {})["frame_interval"] = args.frame_interval
    if args.no_stress:
        over.setdefault("effects", {})["stress_output"] = False
    if args.rigid_phases is not None:
        phases = [p for p in args.rigid_phases.split(",") if p]
        over.setdefault("settle", {})["rigid_phases"] = phases
    if args.rigid_resolution is not None:
        over.setdefault("settle", {})["rigid_contact_resolution"] = args.rigid_resolution
    if args.rigid_penalty is not None:
        over.setdefault("settle", {})["rigid_penalty_scale"] = args.rigid_penalty
    if args.rigid_grains:
        over.setdefault("bed", {})["grains_rigid"] = True
    if args.threads is not None:
        over.setdefault("numerics", {})["threads"] = args.threads
    return from_dict(over, base=load(args.scene))


def cmd_settle(args) -> int:
    from .settle import settle

    summary = settle(_settle_scene(args), args.output, quiet=args.quiet, resume=args.resume)
    _print_summary(args, summary, ["grains", "stop_reason", "bulk_packing", "simulated_time_s", "steps", "wall_time_s"])
    return 0


def cmd_impact(args) -> int:
    from .impact import impact
    from .io import open_run, repair_truncated
    from .scene import from_toml

    _distinct(args.output, args.bed, "the input bed file")
    if getattr(args, "scene", None):
        _distinct(args.output, args.scene, "the --scene file")
    if args.resume:
        repair_truncated(args.output)
        with open_run(args.output) as old:
            base = from_toml(old.scene_text)
            source = old.attrs.get("bed_source_abs")
        if not Path(args.bed).exists():
            raise UsageError(f"--resume: bed {args.bed}: no such file" + (f" (this run started from {source})" if source else ""))
        if source and Path(source).exists() and not os.path.samefile(source, args.bed):
            raise UsageError(f"--resume: bed {args.bed} is not the bed {args.output} started from ({source})")
        summary = impact(args.bed, args.output, _scene_with(args, base), quiet=args.quiet, resume=True)
    else:
        with open_run(args.bed) as bed:
            base = from_toml(bed.scene_text)
        summary = impact(args.bed, args.output, _scene_with(args, base), quiet=args.quiet)
    _print_summary(args, summary, ["stop_reason", "class", "class_reason", "angle_at_contact_deg", "speed_at_contact_m_s",
                                   "final_velocity_m_s", "crater_depth_m", "steps", "wall_time_s"])
    return 0


def cmd_sweep(args) -> int:
    from .sweep import sweep

    report = sweep(args.beds, args.angles, args.speeds, args.output, replicates=args.replicates,
                   aim_spacing=args.aim_spacing, scene=args.scene, scheduler=args.scheduler, n_workers=args.workers,
                   retries=args.retries, site_packing=not args.no_site_packing, quiet=args.quiet)
    if not args.quiet:
        print(f"{report.total} runs: {report.skipped} already complete, {report.ran} run now ({report.ok} ok, "
              f"{report.failed} failed) in {report.wall_time_s:.0f} s; results: {report.results}")
    return EXIT_RUN if report.failed else 0


def cmd_study(args) -> int:
    from .study import StudyPlan, study
    from .sweep import parse_values

    seeds = [int(x) for x in parse_values(args.seeds, "seeds")]
    plan = StudyPlan(scene=args.scene, seeds=seeds, map_angles=args.map_angles, map_speeds=args.map_speeds,
                     replicates=args.replicates, series_angles=args.series_angles, series_speeds=args.series_speeds,
                     yield_options=None if args.no_yield else {},
                     series_bed_rest_speed=args.series_bed_rest if args.series_bed_rest > 0 else None,
                     start_x=None if args.start_x == "aim" else args.start_x)
    m = study(args.output, plan, scheduler=args.scheduler, n_workers=args.workers, quiet=args.quiet)
    st = m["stages"]
    if not args.quiet:
        print(f"study written to {args.output}: {len(st['beds']['beds'])} beds, map {st['map']['ok']}/{st['map']['runs']} ok, "
              f"series {st['series']['ok']}/{st['series']['runs']} ok, {len(st['analysis']['figures'])} figures in figures/; "
              f"skin threshold {st['yield']['threshold']:.3g} ({st['yield']['source']})")
    return EXIT_RUN if st["map"]["failed"] + st["series"]["failed"] else 0


def _distinct(output, other, what: str) -> None:
    """UsageError if the path ``output`` names the same file as ``other``."""
    a, b = Path(output), Path(other)
    same = a.exists() and b.exists() and os.path.samefile(a, b)
    if same or a.resolve() == b.resolve():
        raise UsageError(f"-o {output}: is {what} ({other}); choose another output path")


def _threshold(args) -> tuple[float | None, str | None]:
    """(threshold, source) from ``--threshold-from yield.json``, or (None, None): the paper's."""
    from .plate import read_threshold

    path = getattr(args, "threshold_from", None)
    return read_threshold(path) if path else (None, None)


def skin_summary(skin: dict | None) -> str:
    """One phrase on the skin zone of a metrics dict's ``skin`` section: its mean depth, or why there is none."""
    from .analysis.defaults import SKIN_SETTLEMENT_NOTE

    if not skin:
        return "skin zone not analysed"
    thr = f"threshold {skin['threshold']:.2g}, {'paper' if str(skin.get('threshold_source', '')).startswith('paper') else 'dfem yield'}"
    if skin.get("valid", True):
        return f"mean skin depth {_mm(skin.get('mean_depth_m'))} ({thr})"
    if skin.get("saturated"):
        settled = skin.get("bed_settlement") or {}
        why = (f"; away from the impact {settled['median_distortion']:.2g}, the bed compacted by {settled['strain']:.2g}"
               if settled.get("median_distortion") is not None and settled["median_distortion"] >= SKIN_SETTLEMENT_NOTE * skin["threshold"]
               else "")
        return (f"skin zone fills the bed ({thr}; {100 * (skin.get('strained_fraction') or 0):.1f} % of grains above it"
                f"{why}): no depth")
    return f"no skin zone ({thr}): no depth"


def cmd_analyze(args) -> int:
    from .analysis import analyze
    from .records import impact_record

    _distinct(args.output, args.run, "the run file")
    only = [s.strip() for s in args.only.split(",")] if args.only else None
    threshold, source = _threshold(args)
    metrics = analyze(impact_record(args.run), args.output, only=only, threshold=threshold, threshold_source=source)
    if not args.quiet:
        cls = (metrics.get("class") or {}).get("label")
        skin = f", {skin_summary(metrics['skin'])}" if metrics.get("skin") else ""
        print(f"analysis written to {args.output}: class {cls}{skin}, {len(metrics['figures'])} figures, metrics.json")
    return 0


def cmd_yield(args) -> int:
    from .plate import DEFAULT_RATE, yield_test

    _distinct(args.output, args.bed, "the input bed file")
    r = yield_test(args.bed, args.output, rate=args.rate or DEFAULT_RATE, distance=args.distance, width=args.width,
                   mass_scaling=args.mass_scaling, threads=args.threads, quiet=args.quiet)
    if not args.quiet:
        y = r["yield"]
        if r["threshold"] is not None:
            print(f"yield at {_mm(y['travel_m'])} of travel, {y['force_n']:.3g} N/m (column weight "
                  f"{r['column_weight_n']:.3g} N/m): threshold {r['threshold']:.3g} (paper {r['paper_threshold']:g})")
        else:
            print(f"no yield threshold: {y['reason']}")
        print(f"written: {args.output}/yield.json (use it: dfem analyze RUN -o DIR --threshold-from {args.output}/yield.json)")
    return 0 if r["threshold"] is not None else EXIT_RUN


def cmd_export(args) -> int:
    from .export import export_movie, export_vtk
    from .io import open_run

    if not (args.vtk or args.movie):
        raise UsageError("export: give --vtk DIR and/or --movie FILE")
    for out in (args.vtk, args.movie):
        if out:
            _distinct(out, args.run, "the run file")
    with open_run(args.run) as run:
        if args.vtk:
            pvd = export_vtk(run, args.vtk)
            if not args.quiet:
                print(f"ParaView collection: {pvd}")
        if args.movie:
            movie = export_movie(run, args.movie, field=args.field, fps=args.fps)
            if not args.quiet:
                print(f"movie: {movie}")
    return 0


def cmd_info(args) -> int:
    from .io import describe

    print(describe(args.file))
    return 0


def packaged_small_bed() -> Path:
    """The settled ``small`` bed shipped with the package."""
    return Path(str(resources.files("dfem") / "data" / "small_bed.h5"))


def cmd_demo(args) -> int:
    """Settled small bed (shipped, or settled now) -> one 30 deg, 5 m/s impact -> impact.mp4,
    snapshot, energy plot, analysis and a JSON summary in one folder."""
    from .analysis import analyze
    from .export import energy_figure, export_movie, snapshot_figure
    from .impact import impact
    from .io import open_run
    from .records import impact_record
    from .scene import from_dict, preset
    from .settle import settle

    wall0 = time.monotonic()
    out = Path(args.output or "dfem-demo")
    out.mkdir(parents=True, exist_ok=True)
    bed = packaged_small_bed()
    reused = bed.exists() and not args.resettle
    if reused:
        note = f"reused the shipped settled bed {bed} (regenerate: dfem settle small --frame-interval 10 --no-stress -o {bed})"
    else:
        bed = out / "bed.h5"
        settle(preset("small"), bed, quiet=args.quiet)
        note = f"settled the small bed now: {bed}"
    if not args.quiet:
        print(note, file=sys.stderr)
    over = {"projectile": {"angle_deg": 30.0, "speed": 5.0}, "effects": {"stress_output": True}}
    if args.duration is not None:
        over["run"] = {"duration": args.duration}
    scene = from_dict(over, base=preset("small"))
    if args.threads is not None:
        scene.numerics.threads = args.threads
    run_path = out / "impact.h5"
    summary = impact(bed, run_path, scene, quiet=args.quiet)
    threshold, source = _threshold(args)
    metrics = analyze(impact_record(run_path), out / "analysis", threshold=threshold, threshold_source=source)
    with open_run(run_path) as run:
        movie = export_movie(run, out / "impact.mp4", field="speed")
        snapshot_figure(run, -1, field="von_mises" if run.frame(-1).stress is not None else "speed").savefig(out / "snapshot.png", dpi=120)
        energy_figure(run).savefig(out / "energy.png", dpi=120)
    result = {
        "dfem_version": __version__,
        "bed": str(bed),
        "bed_reused": reused,
        "impact": summary,
        "class": (metrics.get("class") or {}).get("label"),
        "transient_crater_depth_m": (metrics.get("crater") or {}).get("transient_depth_m"),
        "mean_skin_depth_m": (metrics.get("skin") or {}).get("mean_depth_m"),
        "skin_valid": (metrics.get("skin") or {}).get("valid"),
        "skin": skin_summary(metrics.get("skin")),
        "files": sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()),
        "movie": str(movie),
        "wall_time_s": time.monotonic() - wall0,
    }
    (out / "summary.json").write_text(json.dumps(result, indent=2, default=float))
    if not args.quiet:
        print(
            f"demo done in {result['wall_time_s']:.0f} s -> {out}/ : class {result['class']}, "
            f"crater depth {_mm(result['transient_crater_depth_m'])}, {result['skin']}; "
            f"movie {Path(movie).name}, snapshot.png, energy.png, analysis/, summary.json"
        )
    return 0


def _mm(x) -> str:
    return "n/a" if x is None else f"{1e3 * x:.2f} mm"


def _print_summary(args, summary: dict, keys: list[str]) -> None:
    if args.quiet:
        return
    for k in keys:
        print(f"{k}: {summary.get(k)}")
    print(f"written: {args.output}")


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v}: must be an integer >= 1")
    return v


def _threads(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer in [0, 1024] (0: all cores)") from None
    if not 0 <= v <= 1024:
        raise argparse.ArgumentTypeError(f"{v}: must be an integer in [0, 1024] (0: all cores)")
    return v


def _start_x(text: str) -> float | str:
    """A study's --start-x: a finite x (m), 'paper' or 'aim'."""
    if text in ("paper", "aim"):
        return text
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r}: must be an x in m, 'paper' or 'aim'")
    return x


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer in [0, 2**63)") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"{v}: must be an integer in [0, 2**63)")
    return v


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2), like every other failure of the command."""

    def error(self, message):
        self.exit(EXIT_INPUT, f"dfem: {self.prog}: {message} (see {self.prog} --help)\n")


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``dfem`` command."""
    p = _Parser(prog="dfem", description="Discrete finite element impacts into beds of angular grains.")
    p.add_argument("--version", action="version", version=f"dfem {__version__}")
    p.add_argument("--debug", action="store_true", help="print the traceback of a failure (anywhere on the line)")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="settled small bed, one 30 deg 5 m/s impact, movie, figures and summary")
    d.add_argument("-o", "--output", help="output folder (default: dfem-demo)")
    d.add_argument("--resettle", action="store_true", help="settle the small bed instead of reusing the shipped one")
    d.add_argument("--duration", type=float, help="longest s of impact to simulate (default: the scene's, 0.5 s; it stops once the class is decided)")
    d.add_argument("--threads", type=_threads)
    d.add_argument("--threshold-from", dest="threshold_from", metavar="YIELD_JSON",
                   help="skin-zone threshold from a dfem yield output (default: the paper's 3e-4)")
    d.add_argument("--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("scene", help="print a preset scene as TOML (a starting point for a scene file)")
    s.add_argument("preset", choices=["paper", "small"])
    s.set_defaults(func=cmd_scene)

    st = sub.add_parser("settle", help="pour and settle a bed, write a bed file")
    st.add_argument("scene", help="scene TOML file or preset name (paper, small)")
    st.add_argument("-o", "--output", required=True)
    st.add_argument("--seed", type=_seed, help="seed of the pouring (a second seed gives the study's bed BB)")
    st.add_argument("--mass-scaling", type=float, help="grain density multiplier while settling (faster, less faithful)")
    st.add_argument("--frame-interval", type=float, help="s between frames")
    st.add_argument("--no-stress", action="store_true", help="do not write stress and strain with the frames")
    st.add_argument("--rigid-phases", dest="rigid_phases", metavar="PHASES",
                    help="settle these phases with rigid grains: fall, or fall,shake; the bed ends deformable and rests "
                         "again (faster; see docs/settling.md)")
    st.add_argument("--rigid-resolution", dest="rigid_resolution", type=float, metavar="STEPS",
                    help="steps per contact duration while the grains are rigid (default: numerics.contact_resolution)")
    st.add_argument("--rigid-penalty", dest="rigid_penalty", type=float, metavar="FRACTION",
                    help="contact penalty while the grains are rigid, a fraction in (0, 1] of the scene's (fewer steps; "
                         "raised back before the final rest; see docs/settling.md)")
    st.add_argument("--rigid-grains", dest="rigid_grains", action="store_true",
                    help="rigid grains throughout: settling, and impacts on this bed")
    st.add_argument("--threads", type=_threads)
    st.add_argument("--resume", action="store_true", help="continue an interrupted settling from its last checkpoint")
    st.add_argument("--quiet", action="store_true")
    st.set_defaults(func=cmd_settle)

    im = sub.add_parser("impact", help="fire the projectile into a settled bed, write an impact file")
    im.add_argument("bed", help="bed file from dfem settle")
    im.add_argument("-o", "--output", required=True)
    im.add_argument("--angle", type=float, help="degrees below the horizontal (at contact, or at launch: --launch-at)")
    im.add_argument("--speed", type=float, help="m/s (at contact, or at launch: --launch-at)")
    aim = im.add_mutually_exclusive_group()
    aim.add_argument("--aim-x", type=float, dest="aim_x", help="m, where the path meets the surface")
    aim.add_argument("--start-x", type=float, dest="start_x",
                     help="m, where the disk starts instead (the study's fixed start: the aim moves with the angle)")
    im.add_argument("--launch", choices=["velocity", "impulse"])
    im.add_argument("--launch-at", dest="launch_at", choices=["contact", "start"],
                    help="angle and speed at first contact (default) or at launch on the straight path (the study's)")
    im.add_argument("--duration", type=float, help="s, the longest the impact runs (it stops once its class is decided)")
    im.add_argument("--scene", help="scene file or preset whose projectile/run/numerics to use")
    im.add_argument("--rigid-grains", dest="rigid_grains", action=argparse.BooleanOptionalAction, default=None,
                    help="the bed's grains rigid (or deformable: --no-rigid-grains) during the impact (default: as the bed)")
    im.add_argument("--threads", type=_threads)
    im.add_argument("--resume", action="store_true", help="continue an interrupted impact from its last checkpoint")
    im.add_argument("--quiet", action="store_true")
    im.set_defaults(func=cmd_impact)

    sw = sub.add_parser("sweep", help="many impacts (beds x angles x speeds x replicates) on Dask, a results table")
    sw.add_argument("beds", nargs="+", metavar="BED", help="settled bed files (dfem settle)")
    sw.add_argument("--angles", required=True, help="degrees from the horizontal: start:stop:step (stop included) or a,b,c")
    sw.add_argument("--speeds", required=True, help="m/s: start:stop:step (stop included) or a,b,c")
    sw.add_argument("--replicates", type=_positive_int, default=1, help="runs per cell, aims moved by the aim spacing (default 1)")
    sw.add_argument("--aim-spacing", type=float, dest="aim_spacing",
                    help="m between replicate aims (0, +1, -1, +2, ... spacings from the scene's aim; default the projectile radius)")
    sw.add_argument("--scene", help="scene file or preset whose projectile/run/outputs/numerics to use (default: each bed's)")
    sw.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster, one worker per core)")
    sw.add_argument("--workers", type=_positive_int, help="worker processes of the local cluster (default: the cores)")
    sw.add_argument("--retries", type=int, default=1, help="extra tries of a task whose worker died (default 1)")
    sw.add_argument("--no-site-packing", action="store_true", help="skip the impact-site packing (one Set Voronoi per bed and worker)")
    sw.add_argument("-o", "--output", required=True, help="sweep directory: runs/, results.csv, results.jsonl, sweep.json")
    sw.add_argument("--quiet", action="store_true")
    sw.set_defaults(func=cmd_sweep)

    sd = sub.add_parser("study", help="the whole reference study: beds, yield test, maps, sub-surface series, figures "
                                      "(resumable: rerun the same command)")
    sd.add_argument("scene", help="scene TOML file or preset name of the beds and impacts (paper, small)")
    sd.add_argument("-o", "--output", required=True, help="study directory: beds/, yield/, map/, series/, analysis/, figures/, study.json")
    sd.add_argument("--seeds", default="1,2", help="one bed per seed, labelled AA, BB, ... (default 1,2)")
    sd.add_argument("--map-angles", dest="map_angles", default="20:70:5", help="degrees (default the paper's 20:70:5)")
    sd.add_argument("--map-speeds", dest="map_speeds", default="1:7:0.5", help="m/s (default the paper's 1:7:0.5)")
    sd.add_argument("--replicates", type=_positive_int, default=1, help="map runs per cell (default 1)")
    sd.add_argument("--series-angles", dest="series_angles", default="30,60", help="sub-surface series, degrees (default 30,60)")
    sd.add_argument("--series-speeds", dest="series_speeds", default="2:10:1", help="sub-surface series, m/s (default 2:10:1)")
    sd.add_argument("--series-bed-rest", dest="series_bed_rest", type=float, default=1e-4, metavar="M_S",
                    help="series runs go on until the bed's rms grain speed is below this (default 1e-4 m/s; 0: stop "
                         "when the class is decided)")
    sd.add_argument("--start-x", dest="start_x", type=_start_x, default="paper", metavar="M|paper|aim",
                    help="m, every impact starts at this x, so its site moves with the angle as in the paper (default "
                         f"'paper': {paper.START_X_FRACTION:g} of the bin's width, "
                         f"{paper.START_X_FRACTION * paper.BED_WIDTH:g} m on the paper's bin); 'aim': aim every shot at the "
                         "scene's aim point instead")
    sd.add_argument("--no-yield", dest="no_yield", action="store_true",
                    help="skip the plate push and use the paper's threshold 3e-4 (the study says so)")
    sd.add_argument("--scheduler", help="address of a running Dask scheduler for the sweeps (default: a local cluster)")
    sd.add_argument("--workers", type=_positive_int, help="worker processes of the local cluster (default: the cores)")
    sd.add_argument("--quiet", action="store_true")
    sd.set_defaults(func=cmd_study)

    an = sub.add_parser("analyze", help="figures and metrics.json of an impact")
    an.add_argument("run")
    an.add_argument("-o", "--output", required=True)
    an.add_argument("--only", help="comma-separated sections: packing,strain,crater,class,stress,energy")
    an.add_argument("--threshold-from", dest="threshold_from", metavar="YIELD_JSON",
                    help="skin-zone threshold from a dfem yield output (default: the paper's 3e-4, not calibrated on dfem)")
    an.add_argument("--quiet", action="store_true")
    an.set_defaults(func=cmd_analyze)

    y = sub.add_parser("yield", help="plate push into a settled bed: force curve, yield point, the model's strain threshold")
    y.add_argument("bed", help="bed file from dfem settle")
    y.add_argument("-o", "--output", required=True, help="folder: yield.json, force_curve.csv, push_frames.h5, figure")
    y.add_argument("--rate", type=float, help="m/s, plate speed (default: the highest measured safe, dfem.plate.DEFAULT_RATE)")
    y.add_argument("--distance", type=float, default=0.01, help="m of plate travel (default 0.01, the paper's)")
    y.add_argument("--width", type=float, default=0.05, help="m, plate width (default 0.05, the paper's)")
    y.add_argument("--mass-scaling", type=float, default=1.0, dest="mass_scaling",
                   help="grain density multiplier, gravity divided by it (>= 1; buys nothing over a faster push: see docs)")
    y.add_argument("--threads", type=_threads)
    y.add_argument("--quiet", action="store_true")
    y.set_defaults(func=cmd_yield)

    ex = sub.add_parser("export", help="ParaView files and/or a movie of a run")
    ex.add_argument("run")
    ex.add_argument("--vtk", help="folder for VTU frames and the PVD collection")
    ex.add_argument("--movie", help="movie file: MP4 (H.264), or a GIF when it ends in .gif")
    ex.add_argument("--field", default="speed", choices=["speed", "body", "von_mises", "displacement"])
    ex.add_argument("--fps", type=_positive_int, default=20, help="frames per second of the movie (>= 1)")
    ex.add_argument("--quiet", action="store_true")
    ex.set_defaults(func=cmd_export)

    inf = sub.add_parser("info", help="what is in a dfem file")
    inf.add_argument("file")
    inf.set_defaults(func=cmd_info)
    return p


def _one_line(text: str) -> str:
    """``text`` on one line (inner line breaks become "; ")."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _failure(e: BaseException, args) -> tuple[int, str]:
    """(exit status, message) of a failure: 2 input, 3 run failure, 130 Ctrl-C, 143 SIGTERM."""
    from . import _core
    from .io import RunWriteError
    from .progress import Terminated
    from .scene import SceneError

    out = getattr(args, "output", None)
    if isinstance(e, KeyboardInterrupt):
        status, how = (EXIT_TERMINATED, "terminated (SIGTERM)") if isinstance(e, Terminated) else (EXIT_INTERRUPT, "interrupted")
        command = getattr(args, "command", None)
        if command == "sweep":
            return status, f"{how}; the rows in {out}/results.csv are kept (run the same command again to continue)"
        if command == "study":
            return status, f"{how}; the finished stages and runs in {out} are kept (run the same command again to continue)"
        if command == "yield":
            return status, (f"{how}; the push so far is in {out} (yield.json, force_curve.csv, push_frames.h5; "
                            "a push does not resume: run it again, or dfem.plate.reanalyse on what was kept)")
        if command in ("settle", "impact"):
            return status, f"{how}; the output file is left readable (resume with --resume)"
        return status, how
    if isinstance(e, _core.SimulationError):
        kept = f" (the output {out} is left readable up to the failure)" if out else ""
        return EXIT_RUN, f"run failed: {_one_line(e)}{kept}"
    if isinstance(e, RunWriteError):
        return EXIT_RUN, _one_line(e)
    if isinstance(e, SceneError):
        return EXIT_INPUT, "invalid scene: " + "; ".join(e.problems)
    if isinstance(e, (ValueError, OSError, KeyError, UnicodeError)):
        return EXIT_INPUT, _one_line(e) if not isinstance(e, KeyError) else f"missing {e}"
    return EXIT_RUN, (f"internal error: {type(e).__name__}: {_one_line(e)} (run with --debug for the traceback, "
                      "and please report it)")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``dfem`` command; returns the exit status.

    Every failure ends here: one line on stderr naming the file, field or value, and
    the exit status 2 (bad input), 3 (run failure), 130 (Ctrl-C) or 143 (SIGTERM, as a
    batch scheduler sends at a job's time limit: a run stops on it as on Ctrl-C, with
    its checkpoint); ``--debug`` adds the traceback.
    """
    import signal

    from .progress import STOP_SIGNALS, stops_raise

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    warnings.formatwarning = lambda message, *_, **__: f"dfem: warning: {message}\n"
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    args = parser().parse_args([a for a in argv if a != "--debug"])
    args.debug = debug
    try:
        with stops_raise():
            return args.func(args)
    except BaseException as e:  # noqa: BLE001 (the one error path)
        if isinstance(e, (SystemExit, GeneratorExit)):
            raise
        if isinstance(e, KeyboardInterrupt) and threading_main():
            for sig in STOP_SIGNALS:  # a burst of signals ends here too
                signal.signal(sig, signal.SIG_IGN)
        status, message = _failure(e, args)
        if getattr(args, "debug", False):
            import traceback

            traceback.print_exception(e)
        print(("\n" if status in (EXIT_INTERRUPT, EXIT_TERMINATED) else "") + f"dfem: {message}", file=sys.stderr)
        from .io import broken_files

        if broken_files():  # HDF5 cannot close these without crashing: leave at once
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status)
        return status


def threading_main() -> bool:
    """Whether this is the main thread (where signal handlers can be set)."""
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
