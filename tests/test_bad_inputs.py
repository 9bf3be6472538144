"""Named bad inputs: scenes, command-line options and files.

Each case is one bad input and the words its message must contain (the field,
option or file it names); none may end in another exception type, a traceback
or a crash. The engine face has its own list in ``test_core_inputs.py``.
"""

import re

import h5py
import numpy as np
import pytest

from dfem import cli
from dfem.scene import SceneError, from_toml, load

# ----- scene fields ----------------------------------------------------------------

POSITIVE = ["-1.0", "0.0", "nan", "inf", '"five"', "true", "[1.0]"]
NONNEG = ["-1.0", "-inf", "nan", '"five"', "true"]
INTEGER = ["1.5", '"two"', "true", "[1]"]
CHOICE = ['"bogus"', "1", "true"]
BOOL = ['"yes"', "1", "0.0"]
OPTIONAL_POSITIVE = ["-1.0", "0.0", "nan", '"x"']
UNIT = ["0.0", "-0.5", "1.5", "nan", '"x"']  # (0, 1] fields

FIELDS = {
    "materials.grain.density": POSITIVE,
    "materials.grain.youngs_modulus": POSITIVE,
    "materials.grain.poisson_ratio": ["0.5", "-1.0", "0.7", "nan", '"x"'],
    "materials.disk.density": POSITIVE,
    "materials.disk.youngs_modulus": POSITIVE,
    "materials.disk.poisson_ratio": ["0.5", "-1.5", "nan", "true"],
    "materials.friction": NONNEG,
    "materials.wall_friction": NONNEG,
    "materials.restitution": UNIT,
    "materials.wall_restitution": UNIT,
    "bed.width": POSITIVE,
    "bed.depth": POSITIVE,
    "bed.packing": ["0.0", "1.0", "-0.2", "nan", '"dense"'],
    "bed.lattice_spacing": OPTIONAL_POSITIVE,
    "bed.seed": ["-1", "1.5", '"one"', "true", "99999999999999999999"],
    "bed.wall_margin": NONNEG,
    "bed.grain.shape": CHOICE,
    "bed.grain.size": POSITIVE,
    "gravity.schedule": CHOICE,
    "gravity.g": NONNEG,
    "settle.max_time": POSITIVE,
    "settle.min_time": ["-1.0", "nan", '"soon"'],
    "settle.rest_speed": POSITIVE,
    "settle.final_rest_speed": POSITIVE,
    "settle.hold_time": NONNEG,
    "settle.mass_scaling": ["0.5", "0.0", "1e5", "nan", '"x"'],
    "settle.frame_interval": POSITIVE,
    "settle.ledger_interval": INTEGER + ["0", "-3"],
    "projectile.diameter": POSITIVE,
    "projectile.refinement": INTEGER + ["-1", "5"],
    "projectile.start_height": NONNEG,
    "projectile.angle_deg": ["0.0", "-10.0", "95.0", "nan", '"steep"'],
    "projectile.speed": NONNEG,
    "projectile.aim_x": ["nan", "inf", '"middle"', "-0.01", "1.0"],
    "projectile.start_x": ["nan", "inf", '"left"', "-0.01", "1.0"],
    "projectile.launch": CHOICE,
    "projectile.launch_at": CHOICE,
    "projectile.launch_duration": POSITIVE,
    "projectile.rigid": BOOL,
    "effects.friction": BOOL,
    "effects.gravity": BOOL,
    "effects.stress_output": BOOL,
    "effects.contact_output": BOOL,
    "outputs.frame_interval": POSITIVE,
    "outputs.track_interval": POSITIVE + ["1.0"],  # longer than the run
    "outputs.ledger_interval": INTEGER + ["0"],
    "run.duration": POSITIVE,
    "run.stop_at_rest": BOOL,
    "run.stop_at_ricochet": BOOL,
    "run.rest_time": NONNEG,
    "numerics.dt_safety": UNIT,
    "numerics.penalty_scale": POSITIVE,
    "numerics.contact_resolution": NONNEG,
    "numerics.element_law": CHOICE,
    "numerics.threads": INTEGER + ["-1", "5000"],
    "numerics.max_penetration_fraction": POSITIVE,
    "numerics.bulk_viscosity_linear": NONNEG,
    "numerics.hourglass_coefficient": NONNEG,
    "numerics.hourglass_damping": NONNEG,
    "numerics.narrow_phase": CHOICE,
}

FIELD_CASES = [pytest.param(path, value, id=f"{path}={value}") for path, values in FIELDS.items() for value in values]


def toml_setting(path, value):
    section, key = path.rsplit(".", 1)
    return f"[{section}]\n{key} = {value}\n"


@pytest.mark.parametrize("path, value", FIELD_CASES)
def test_a_bad_scene_field_is_named(path, value):
    with pytest.raises(SceneError) as e:
        from_toml(toml_setting(path, value))
    # The field is named, with what is allowed.
    assert any(p.startswith(path) and "must" in p for p in e.value.problems), e.value.problems


# ----- scene structure ---------------------------------------------------------------

STRUCTURE = [
    ("bed = 3", "bed = 3: must be a table"),
    ("[bed]\nwidht = 0.3", "bed.widht: unknown key"),
    ("[bed.grain]\nsize = {a = 1}", "bed.grain.size"),
    ("[projectile]\nspeed = [1, 2]", "projectile.speed"),
    ("[gravity]\nschedule = 'table'", "gravity.table"),
    ("[gravity]\nschedule = 'table'\ntable = []", "gravity.table"),
    ("[gravity]\nschedule = 'table'\ntable = [1, 2]", "gravity.table"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, -9.81, 3.0]]", "gravity.table"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, 'down']]", "gravity.table rows [0]"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, -9.81], [1.0, [2.0]]]", "gravity.table rows [1]"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, -9.81], [1.0, nan]]", "gravity.table rows [1]"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, true]]", "gravity.table rows [0]"),
    ("[gravity]\nschedule = 'table'\ntable = [[1.0, -9.81], [0.5, -9.81]]", "strictly increasing"),
    ("[gravity]\nschedule = 'table'\ntable = [[0.0, -9.81], [0.0, -9.81]]", "strictly increasing"),
    ("[gravity]\nschedule = 'table'\ntable = {a = 1}", "gravity.table"),
    ("[gravity]\nschedule = 'shake'\ntable = [[0.0, {a = 1}]]", "only used with gravity.schedule = 'table'"),
    ("[bed.grain]\nshape = 'custom'", "bed.grain.vertices"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.003, 0.0]]", "bed.grain.vertices"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.003, 0.0], [0.0]]", "bed.grain.vertices"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.003, 0.0], ['a', 0.003]]", "finite number"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.003, 0.0], [nan, 0.003]]", "finite number"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.003, 0.0], [0.0, inf]]", "finite number"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.0, 0.003], [0.003, 0.0]]", "counter-clockwise"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0.0, 0.0], [0.001, 0.001], [0.002, 0.002]]", "collinear"),
    ("[bed.grain]\nshape = 'custom'\nvertices = 'triangle'", "bed.grain.vertices"),
    ("[bed.grain]\nshape = 'right'\nvertices = [[0.0, 0.0], [0.003, 0.0], [0.0, 0.003]]", "only used with bed.grain.shape"),
    ("[bed.grain]\nshape = 'custom'\nvertices = [[0, 0], [0.003, 0], [true, 0.003]]", "finite number"),
    ("[bed]\nlattice_spacing = 0.001", "bed.lattice_spacing"),
    ("[bed]\nwidth = 0.005", "bed.width"),
    ("[bed]\ndepth = 0.002", "bed.depth"),
    ("[settle]\nmin_time = 5.0\nmax_time = 1.0", "settle.min_time"),
    ("[settle]\nmax_time = 0.0001", "settle.max_time = 0.0001: must be at least 0.001 s"),
    ("[projectile]\naim_x = 0.5", "projectile.aim_x"),
    ("[run]\nduration = 0.00005", "outputs.track_interval"),
    ("preset = 'huge'", "preset = 'huge'"),
    ("preset = 3", "preset"),
    ("[bed\nwidth = 1", "TOML syntax"),
    ("width = ", "TOML syntax"),
    ("[bed]\nwidth = 0.3\nwidth = 0.2", "TOML syntax"),
    ("import os", "TOML syntax"),
    ("[materials.grain]\ndensity = 2600\n[materials.grain]\ndensity = 1", "TOML syntax"),
    ("[materials]\ngrain = 'granite'", "materials.grain = 'granite': must be a table"),
    ("[materials.stone]\ndensity = 2600.0", "materials.stone: unknown key"),
    ("[numerics]\nthreads = 2.0", "numerics.threads"),
]


@pytest.mark.parametrize("text, expect", [pytest.param(t, m, id=m[:40]) for t, m in STRUCTURE])
def test_a_malformed_scene_is_named(text, expect):
    with pytest.raises(SceneError) as e:
        from_toml(text)
    assert expect in str(e.value), e.value.problems


@pytest.mark.parametrize("content, expect", [
    pytest.param(b"\xff\xfe[bed]\n", "not UTF-8 text (byte 0xff at offset 0)", id="bom-utf16"),
    pytest.param(b"[bed]\nwidth = 0.3\n# caf\xe9\n", "offset 23", id="latin1-comment"),
    pytest.param(b"[bed]\nwidth = -1.0\n", "bed.width = -1.0", id="file-field"),
    pytest.param(b"\x00\x01\x02", "TOML syntax", id="binary"),
])
def test_a_scene_file_is_named_with_its_problem(tmp_path, content, expect):
    path = tmp_path / "scene.toml"
    path.write_bytes(content)
    with pytest.raises(SceneError) as e:
        load(str(path))
    assert str(path) in str(e.value) and expect in str(e.value)


def test_a_missing_scene_file_is_named(tmp_path):
    with pytest.raises(SceneError, match="nowhere.toml.*not a preset"):
        load(str(tmp_path / "nowhere.toml"))


# ----- command-line options ---------------------------------------------------------

BED = "BED"  # replaced by a settled bed file


OPTIONS = [
    (["impact", BED, "-o", "OUT", "--angle", "abc"], "--angle"),
    (["impact", BED, "-o", "OUT", "--angle", "95"], "projectile.angle_deg = 95"),
    (["impact", BED, "-o", "OUT", "--angle", "0"], "projectile.angle_deg = 0"),
    (["impact", BED, "-o", "OUT", "--angle", "nan"], "projectile.angle_deg = nan"),
    (["impact", BED, "-o", "OUT", "--speed", "x"], "--speed"),
    (["impact", BED, "-o", "OUT", "--speed", "-3"], "projectile.speed = -3"),
    (["impact", BED, "-o", "OUT", "--speed", "inf"], "projectile.speed = inf"),
    (["impact", BED, "-o", "OUT", "--aim-x", "5"], "projectile.aim_x = 5"),
    (["impact", BED, "-o", "OUT", "--aim-x", "-0.01"], "projectile.aim_x = -0.01"),
    (["impact", BED, "-o", "OUT", "--start-x", "5"], "projectile.start_x = 5"),
    (["impact", BED, "-o", "OUT", "--start-x", "0.02", "--aim-x", "0.03"], "not allowed with argument"),
    (["study", "small", "-o", "OUT", "--start-x", "left"], "--start-x"),
    (["impact", BED, "-o", "OUT", "--launch", "catapult"], "--launch"),
    (["impact", BED, "-o", "OUT", "--duration", "0"], "run.duration = 0"),
    (["impact", BED, "-o", "OUT", "--duration", "-1"], "run.duration = -1"),
    (["impact", BED, "-o", "OUT", "--duration", "1e-6"], "outputs.track_interval"),
    (["impact", BED, "-o", "OUT", "--threads", "-1"], "--threads"),
    (["impact", BED, "-o", "OUT", "--threads", "2000"], "--threads"),
    (["impact", BED, "-o", "OUT", "--threads", "two"], "--threads"),
    (["impact", BED, "-o", "OUT", "--scene", "nowhere.toml"], "nowhere.toml"),
    (["impact", BED], "-o/--output"),
    (["impact", "-o", "OUT"], "bed"),
    (["impact", BED, "-o", "OUT", "--bogus"], "--bogus"),
    (["settle", "small", "-o", "OUT", "--seed", "-1"], "--seed"),
    (["settle", "small", "-o", "OUT", "--seed", "1e30"], "--seed"),
    (["settle", "small", "-o", "OUT", "--seed", "99999999999999999999"], "--seed"),
    (["settle", "small", "-o", "OUT", "--mass-scaling", "0.5"], "settle.mass_scaling = 0.5"),
    (["settle", "small", "-o", "OUT", "--mass-scaling", "x"], "--mass-scaling"),
    (["settle", "small", "-o", "OUT", "--frame-interval", "0"], "settle.frame_interval = 0"),
    (["settle", "small", "-o", "OUT", "--frame-interval", "-0.1"], "settle.frame_interval = -0.1"),
    (["settle", "small", "-o", "OUT", "--threads", "-2"], "--threads"),
    (["settle", "small", "-o", "OUT", "--rigid-phases", "fall,shake", "--rigid-penalty", "2"], "settle.rigid_penalty_scale = 2.0"),
    (["settle", "small", "-o", "OUT", "--rigid-penalty", "0.1"], "settle.rigid_penalty_scale = 0.1: applies during settle.rigid_phases"),
    (["settle", "small", "-o", "OUT", "--rigid-penalty", "soft"], "--rigid-penalty"),
    (["settle", "huge", "-o", "OUT"], "huge"),
    (["settle", "small"], "-o/--output"),
    (["scene", "huge"], "huge"),
    (["export", BED, "--fps", "0"], "--fps"),
    (["export", BED, "--fps", "-5"], "--fps"),
    (["export", BED, "--fps", "2.5"], "--fps"),
    (["export", BED, "--field", "colour"], "--field"),
    (["export", BED], "--vtk DIR and/or --movie FILE"),
    (["export", BED, "--movie", BED], "is the run file"),
    (["analyze", BED, "-o", BED], "is the run file"),
    (["analyze", BED, "-o", "OUT"], "analysis needs an impact file"),
    (["analyze", "nowhere.h5", "-o", "OUT"], "nowhere.h5: no such file"),
    (["impact", BED, "-o", BED], "is the input bed file"),
    (["demo", "--threads", "x"], "--threads"),
    (["demo", "--duration", "x"], "--duration"),
    (["bogus"], "bogus"),
    ([], "command"),
]


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    """A settled (tiny) bed file."""
    from dfem.settle import settle

    from test_workflow import TINY

    path = tmp_path_factory.mktemp("bed") / "bed.h5"
    settle(from_toml(TINY), path, quiet=True)
    return path


def run_cli(argv, capsys):
    try:
        status = cli.main(argv)
    except SystemExit as e:  # argparse
        status = e.code
    captured = capsys.readouterr()
    return status, captured.err


@pytest.mark.parametrize("argv, expect", [pytest.param(a, m, id=" ".join(a)[:60]) for a, m in OPTIONS])
def test_a_bad_option_exits_2_with_one_line_naming_it(argv, expect, bed, tmp_path, capsys):
    argv = [str(bed) if a == BED else str(tmp_path / "out") if a == "OUT" else a for a in argv]
    status, err = run_cli(argv, capsys)
    assert status == cli.EXIT_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("dfem: ") and expect in lines[0], err
    assert "Traceback" not in err


# ----- files ---------------------------------------------------------------------------


def _bed_copy(bed, tmp_path, edit):
    path = tmp_path / "edited.h5"
    path.write_bytes(bed.read_bytes())
    with h5py.File(path, "a") as f:
        edit(f)
    return path


def _set(key, value):
    def edit(f):
        f.attrs[key] = value
    return edit


def _delete(name):
    def edit(f):
        if name in f:
            del f[name]
        else:
            del f.attrs[name]
    return edit


def _overwrite(name, fn):
    def edit(f):
        data = fn(f[name][()])
        del f[name]
        f[name] = data
    return edit


FILE_EDITS = [
    ("format", _set("format", "something-else"), "not a dfem run file"),
    ("format_version", _set("format_version", 99), "format_version 99 is newer"),
    ("no format_version", _delete("format_version"), "without a 'format_version'"),
    ("no format", _delete("format"), "no 'format' attribute"),
    ("no kind", _delete("kind"), "missing kind"),
    ("no status", _delete("status"), "missing status"),
    ("bad kind", _set("kind", "movie"), "kind = 'movie'"),
    ("no scene", _delete("scene"), "missing scene"),
    ("no model", _delete("model"), "missing model"),
    ("no frames", _delete("frames"), "missing frames"),
    ("no frames/time", _delete("frames/time"), "frames/time"),
    ("no frames/positions", _delete("frames/positions"), "frames/positions"),
    ("no frames/velocities", _delete("frames/velocities"), "frames/velocities"),
    *[(f"no model/{n}", _delete(f"model/{n}"), n) for n in ("nodes0", "triangles", "quads", "triangle_body",
                                                            "quad_body", "body_material", "body_role", "materials",
                                                            "obstacle_names", "obstacle_vertices")],
    ("model nodes shape", _overwrite("model/nodes0", lambda a: a[:, :1]), "nodes0 must have shape"),
    ("model triangle index", _overwrite("model/triangles", lambda a: a + 10**6), "triangles: node indices"),
    ("model body index", _overwrite("model/triangle_body", lambda a: a + 10**6), "triangle_body"),
    ("model crc", _overwrite("model/materials", lambda a: a * 1.0000001), "/model does not match its checksum"),
    ("scene crc", lambda f: f["scene"].__setitem__((), f["scene"].asstr()[()].replace("0.04", "0.05")),
     "/scene does not match its checksum"),
    ("scene not utf-8", lambda f: f["scene"].__setitem__((), b"[bed]\xff"), "/scene"),
    ("not a bed: impact kind", _set("kind", "impact"), "expected a settled bed"),
    ("not settled", _set("status", "running"), "the bed is not settled"),
    ("no summary", _delete("summary"), "summary"),
]


@pytest.mark.parametrize("edit, expect", [pytest.param(e, m, id=n) for n, e, m in FILE_EDITS])
def test_a_broken_bed_file_is_named(edit, expect, bed, tmp_path, capsys):
    path = _bed_copy(bed, tmp_path, edit)
    status, err = run_cli(["impact", str(path), "-o", str(tmp_path / "out.h5"), "--quiet"], capsys)
    assert status == cli.EXIT_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in err, err


@pytest.mark.parametrize("make, expect", [
    pytest.param(lambda p: None, "no such file", id="missing"),
    pytest.param(lambda p: p.mkdir(), "", id="directory"),
    pytest.param(lambda p: p.write_text("hello"), "not an HDF5 file", id="text"),
    pytest.param(lambda p: p.write_bytes(b""), "not an HDF5 file", id="empty"),
    pytest.param(lambda p: h5py.File(p, "w").close(), "no 'format' attribute", id="empty-hdf5"),
])
@pytest.mark.parametrize("command", ["info", "impact", "analyze", "export"])
def test_a_file_that_is_no_run_file_is_named(tmp_path, capsys, make, expect, command):
    path = tmp_path / "input.h5"
    make(path)
    argv = {"info": ["info", str(path)],
            "impact": ["impact", str(path), "-o", str(tmp_path / "o.h5"), "--quiet"],
            "analyze": ["analyze", str(path), "-o", str(tmp_path / "a"), "--quiet"],
            "export": ["export", str(path), "--movie", str(tmp_path / "m.gif"), "--quiet"]}[command]
    status, err = run_cli(argv, capsys)
    assert status == cli.EXIT_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and expect in lines[0], err


def test_an_internal_error_is_one_line_and_a_traceback_only_with_debug(monkeypatch, capsys):
    def boom(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(cli, "cmd_scene", boom)
    args = ["scene", "small"]
    p = cli.parser()
    for sub in p._subparsers._group_actions[0].choices.values():
        if sub.prog.endswith("scene"):
            sub.set_defaults(func=boom)
    monkeypatch.setattr(cli, "parser", lambda: p)
    assert cli.main(args) == cli.EXIT_RUN
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError" in err and "--debug" in err
    assert cli.main(["--debug"] + args) == cli.EXIT_RUN
    assert "Traceback" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["scene", "small"], "dfem: interrupted"),
    (["impact", "bed.h5", "-o", "run.h5"], "dfem: interrupted; the output file is left readable (resume with --resume)"),
    (["yield", "bed.h5", "-o", "push"], "dfem: interrupted; the push so far is in push (yield.json, force_curve.csv, "
                                        "push_frames.h5; a push does not resume: run it again, or dfem.plate.reanalyse "
                                        "on what was kept)"),
    (["sweep", "bed.h5", "--angles", "30", "--speeds", "5", "-o", "sw"],
     "dfem: interrupted; the rows in sw/results.csv are kept (run the same command again to continue)"),
])
def test_interrupt_exits_130_with_one_line_saying_what_was_kept(argv, message, monkeypatch, capsys):
    p = cli.parser()

    def interrupted(args):
        raise KeyboardInterrupt

    for sub in p._subparsers._group_actions[0].choices.values():
        sub.set_defaults(func=interrupted)
    monkeypatch.setattr(cli, "parser", lambda: p)
    import signal

    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert cli.main(argv) == cli.EXIT_INTERRUPT
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    err = capsys.readouterr().err
    assert [line for line in err.splitlines() if line] == [message]


# ----- silent ones, now refused ----------------------------------------------------------


def _engine_model(**over):
    L = 3e-3
    kw = dict(nodes=np.array([[0, 0], [L, 0], [0, L], [2 * L, 0], [3 * L, 0], [2 * L, L]], dtype=float),
              materials=np.array([[2600.0, 7e9, 0.2], [2500.0, 4.5e9, 0.2]]), body_material=np.array([0, 1]),
              triangles=np.array([[0, 1, 2], [3, 4, 5]]), triangle_body=np.array([0, 1]))
    kw.update(over)
    return kw


@pytest.mark.parametrize("rows, expect", [
    pytest.param([[0, 1, 0.5, 0.5], [0, 1, 0.1, 0.5]], "interactions[1]: materials (0, 1) are already given by row 0",
                 id="same-order"),
    pytest.param([[0, 1, 0.5, 0.5], [1, 0, 0.1, 0.5]], "interactions[1]: materials (0, 1)", id="swapped"),
    pytest.param([[0, 0, 0.5, 0.5], [1, 1, 0.5, 0.5], [0, 0, 0.2, 0.5]], "interactions[2]: materials (0, 0)",
                 id="third-row"),
])
def test_duplicate_interaction_rows_are_refused(rows, expect):
    import dfem._core as core

    with pytest.raises(ValueError, match=re.escape(expect)):
        core.Simulation(**_engine_model(interactions=np.array(rows, dtype=float)))


@pytest.mark.parametrize("centre", [(float("nan"), 0.0), (0.0, float("inf")), (-float("inf"), float("nan"))])
def test_a_non_finite_disk_centre_is_refused(centre):
    import dfem._core as core

    with pytest.raises(ValueError, match="disk_mesh: centre"):
        core.disk_mesh(centre, 0.01)


@pytest.mark.parametrize("fps", [0, -1, float("nan"), float("inf"), True, "20"])
def test_a_movie_needs_a_positive_frame_rate(fps, tmp_path):
    from dfem.export import export_movie

    with pytest.raises(ValueError, match="fps"):
        export_movie(tmp_path / "no-such-run.h5", tmp_path / "m.gif", fps=fps)


@pytest.mark.parametrize("column, row", [("position", 3), ("velocity", 0), ("spin", 7), ("time", 9),
                                         ("contact_force", 5)])
def test_a_track_with_non_finite_rows_names_them(column, row):
    from dfem.analysis import Track

    n = 10
    cols = dict(time=np.linspace(0, 1e-3, n), position=np.zeros((n, 2)), velocity=np.ones((n, 2)), spin=np.zeros(n),
                in_contact=np.zeros(n, bool), contact_force=np.zeros((n, 2)))
    cols[column] = cols[column].copy()
    cols[column][row] = np.nan
    with pytest.raises(ValueError, match=rf"rows {row} \(of {n}\) hold non-finite values in {column}"):
        Track(**cols, radius=0.008)


def test_a_sliver_grain_is_warned_about():
    from dfem.scene import from_dict

    s = from_dict({"bed": {"grain": {"shape": "custom", "vertices": [[0.0, 0.0], [0.003, 0.0], [0.0015, 1e-5]]}}})
    with pytest.warns(RuntimeWarning, match="sliver"):
        s.validate()
    fine = from_dict({"bed": {"grain": {"shape": "custom", "vertices": [[0.0, 0.0], [0.003, 0.0], [0.0015, 1e-3]]}}})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fine.validate()


@pytest.mark.parametrize("modulus", ["1e200", "1e300"])
def test_a_material_that_leaves_no_time_step_is_named(bed, tmp_path, capsys, modulus):
    from test_workflow import TINY

    scene = tmp_path / "stiff.toml"
    scene.write_text(TINY + f"\n[materials.disk]\nyoungs_modulus = {modulus}\n")
    out = tmp_path / "out.h5"
    status, err = run_cli(["impact", str(bed), "-o", str(out), "--scene", str(scene), "--angle", "70", "--aim-x", "0.03",
                           "--quiet"], capsys)
    assert status == cli.EXIT_INPUT, err
    assert err.count("\n") == 1 and "stable time step" in err and "materials.disk.youngs_modulus" in err
    from dfem import io

    with io.open_run(out) as run:
        assert run.status.startswith("failed: stable time step")
