"""Every bad input to ``dfem._core`` raises ``ValueError`` whose message names the
offending field or index and what is allowed.

The base model (``base()``) is valid: two grains (bodies 0, 1) and a square quad
(body 2, the disk material); each case breaks one thing. Cases the binding does
not yet reject cleanly are ``xfail(strict=True)`` with the reason, so they start
failing (and get cleaned up) once the binding is fixed.
"""

import copy
import re

import numpy as np
import pytest

import core_scenes as cs
import dfem._core as core

L = cs.LEG


def base():
    """Keyword arguments of a valid model: 10 nodes, 2 triangles, 1 quad, 3 bodies."""
    nodes = np.vstack(
        [
            cs.right_triangle((0.0, 0.0)),
            cs.right_triangle((2 * L, 0.0)),
            [[4 * L, 0.0], [5 * L, 0.0], [5 * L, L], [4 * L, L]],
        ]
    )
    return dict(
        nodes=nodes,
        materials=cs.MATERIALS.copy(),
        body_material=np.array([0, 0, 1]),
        triangles=np.array([[0, 1, 2], [3, 4, 5]]),
        triangle_body=np.array([0, 1]),
        quads=np.array([[6, 7, 8, 9]]),
        quad_body=np.array([2]),
    )


def test_base_model_is_valid():
    sim = core.Simulation(**base())
    assert (sim.n_nodes, sim.n_elements, sim.n_bodies) == (10, 3, 3)


def modified(**changes):
    kw = copy.deepcopy(base())
    for k, v in changes.items():
        if v is None:
            kw.pop(k)
        else:
            kw[k] = v
    return kw


def with_row(name, index, row):
    kw = base()
    a = kw[name].astype(float if name in ("nodes", "materials") else kw[name].dtype)
    a[index] = row
    kw[name] = a
    return kw


def clockwise_second_triangle():
    kw = base()
    kw["triangles"][1] = [3, 5, 4]
    return kw


def collinear_second_triangle():
    kw = base()
    kw["nodes"][5] = [3 * L, 0.0]  # on the line through nodes 3 and 4
    return kw


def thin_quad(kind):
    kw = base()
    if kind == "clockwise":
        kw["quads"][0] = [6, 9, 8, 7]
    else:  # a dart: node 8 pulled inside the quad
        kw["nodes"][8] = [4.25 * L, 0.25 * L]
    return kw


def shared_node():
    kw = base()
    kw["triangles"][1] = [0, 4, 5]  # node 0 belongs to body 0 already
    return kw


def orphan_node():
    kw = base()
    kw["nodes"] = np.vstack([kw["nodes"], [[0.1, 0.1]]])
    return kw


# (case id, keyword arguments, substrings the message must contain)
MODEL_CASES = [
    ("nodes (n, 3)", modified(nodes=np.zeros((10, 3))), ["nodes", "(n, 2)"]),
    ("nodes 1-D", modified(nodes=np.zeros(20)), ["nodes", "(n, 2)"]),
    ("nodes strings", modified(nodes=np.full((10, 2), "a")), ["nodes", "dtype kind 'U'", "real"]),
    ("nodes complex", modified(nodes=base()["nodes"] + 0j), ["nodes", "dtype kind 'c'", "real"]),
    ("nodes ragged", modified(nodes=[[0.0, 0.0], [1.0]]), ["nodes", "array"]),
    ("node NaN", with_row("nodes", 4, [np.nan, 0.0]), ["nodes[4]", "finite"]),
    ("node inf", with_row("nodes", 7, [0.0, np.inf]), ["nodes[7]", "finite"]),
    ("triangles (t, 2)", modified(triangles=np.array([[0, 1], [3, 4]])), ["triangles", "(n, 3)"]),
    ("triangles float", modified(triangles=base()["triangles"].astype(float)), ["triangles", "dtype kind 'f'", "integer"]),
    ("triangles bool", modified(triangles=base()["triangles"] > 0), ["triangles", "dtype kind 'b'", "integer"]),
    ("quads (q, 3)", modified(quads=np.array([[6, 7, 8]])), ["quads", "(n, 4)"]),
    ("quads float", modified(quads=base()["quads"] * 1.0), ["quads", "dtype kind 'f'", "integer"]),
    ("materials (m, 2)", modified(materials=np.ones((2, 2))), ["materials", "(m, 3)"]),
    ("materials strings", modified(materials=np.full((2, 3), "x")), ["materials", "(m, 3)"]),
    ("no materials", modified(materials=np.zeros((0, 3))), ["materials", "at least one"]),
    ("poisson 0.5", with_row("materials", 1, [2500, 4.5e9, 0.5]), ["materials[1].poisson_ratio = 0.5", "(-1, 0.5)"]),
    ("poisson 0.7", with_row("materials", 0, [2600, 7e9, 0.7]), ["materials[0].poisson_ratio", "(-1, 0.5)"]),
    ("poisson -1", with_row("materials", 0, [2600, 7e9, -1.0]), ["materials[0].poisson_ratio = -1", "(-1, 0.5)"]),
    ("poisson -1.5", with_row("materials", 1, [2500, 4.5e9, -1.5]), ["materials[1].poisson_ratio", "(-1, 0.5)"]),
    ("poisson NaN", with_row("materials", 1, [2500, 4.5e9, np.nan]), ["materials[1].poisson_ratio", "(-1, 0.5)"]),
    ("modulus 0", with_row("materials", 0, [2600, 0.0, 0.2]), ["materials[0].youngs_modulus = 0", "> 0"]),
    ("modulus negative", with_row("materials", 1, [2500, -4.5e9, 0.2]), ["materials[1].youngs_modulus", "> 0"]),
    ("modulus inf", with_row("materials", 1, [2500, np.inf, 0.2]), ["materials[1].youngs_modulus", "finite"]),
    ("density 0", with_row("materials", 0, [0.0, 7e9, 0.2]), ["materials[0].density = 0", "> 0"]),
    ("density negative", with_row("materials", 1, [-2500, 4.5e9, 0.2]), ["materials[1].density", "> 0"]),
    ("clockwise triangle", clockwise_second_triangle(), ["triangles[1]", "clockwise", "counter-clockwise"]),
    ("collinear triangle", collinear_second_triangle(), ["triangles[1]", "degenerate", "collinear"]),
    ("repeated node", with_row("triangles", 0, [0, 1, 1]), ["triangles[0]", "repeats node 1", "distinct"]),
    ("clockwise quad", thin_quad("clockwise"), ["quads[0]", "counter-clockwise", "convex"]),
    ("non-convex quad", thin_quad("dart"), ["quads[0]", "non-convex", "convex"]),
    ("triangle node out of range", with_row("triangles", 1, [3, 4, 99]), ["triangles[1][2] = 99", "[0, 10)"]),
    ("triangle node negative", with_row("triangles", 0, [-1, 1, 2]), ["triangles[0][0] = -1", ">= 0"]),
    ("quad node out of range", with_row("quads", 0, [6, 7, 10, 9]), ["quads[0][2] = 10", "[0, 10)"]),
    ("unknown material", modified(body_material=np.array([0, 2, 1])), ["body_material[1] = 2", "[0, 2)"]),
    ("negative material", modified(body_material=np.array([-1, 0, 1])), ["body_material[0] = -1", ">= 0"]),
    ("float body_material", modified(body_material=np.array([0.0, 0.0, 1.0])), ["body_material", "dtype kind 'f'", "integer"]),
    ("2-D body_material", modified(body_material=np.array([[0, 0, 1]])), ["body_material", "(b,)"]),
    ("triangle_body length", modified(triangle_body=np.array([0, 1, 1])), ["triangle_body", "(2,)"]),
    ("triangle_body float", modified(triangle_body=np.array([0.0, 1.0])), ["triangle_body", "integer"]),
    ("triangle_body negative", modified(triangle_body=np.array([0, -1])), ["triangle_body[1] = -1", ">= 0"]),
    ("body_rigid length", modified(body_rigid=np.array([True, False])), ["body_rigid", "(3,)"]),
    ("body_contact strings", modified(body_contact=np.array(["y", "n", "y"])), ["body_contact", "boolean", "(3,)"]),
    ("node shared by two bodies", shared_node(), ["triangles[1]", "node 0", "body 0", "one body"]),
    ("node in no element", orphan_node(), ["nodes[10]", "no element"]),
    ("body without elements", modified(body_material=np.array([0, 0, 1, 0])), ["bodies[3]", "no elements"]),
    ("no elements", modified(triangles=None, triangle_body=None, quads=None, quad_body=None), ["no elements"]),
    ("interaction material out of range", modified(interactions=np.array([[0, 3, 0.5, 0.5]])), ["interactions[0]", "[0, 2]"]),
    ("interaction material not integer", modified(interactions=np.array([[0.5, 1, 0.5, 0.5]])), ["interactions[0]", "non-negative integers"]),
    ("interaction friction negative", modified(interactions=np.array([[0, 1, -0.1, 0.5]])), ["interactions[0].friction = -0.1", ">= 0"]),
    ("interaction restitution 0", modified(interactions=np.array([[0, 2, 0.5, 0.0]])), ["interactions[0].restitution = 0", "(0, 1]"]),
    ("interaction restitution > 1", modified(interactions=np.array([[1, 1, 0.5, 1.5]])), ["interactions[0].restitution = 1.5", "(0, 1]"]),
    ("interactions (k, 3)", modified(interactions=np.array([[0, 1, 0.5]])), ["interactions", "rows"]),
    ("default friction negative", modified(friction=-0.2), ["friction = -0.2", ">= 0"]),
    ("default restitution 0", modified(restitution=0.0), ["restitution = 0", "(0, 1]"]),
]


def check_message(excinfo, expected):
    msg = str(excinfo.value)
    for part in expected:
        assert part in msg, f"{part!r} not in {msg!r}"


@pytest.mark.parametrize("kw, expected", [c[1:] for c in MODEL_CASES], ids=[c[0] for c in MODEL_CASES])
def test_bad_model_input_is_refused_with_its_name(kw, expected):
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw)
    check_message(e, expected)


# Element-to-body maps: the message names the field as ``triangles_body``/``quads_body``,
# which is not the argument's name.
@pytest.mark.parametrize(
    "kw, expected",
    [
        (modified(triangle_body=np.array([0, 5])), ["triangle_body[1] = 5", "[0, 3)"]),
        (modified(quad_body=np.array([3])), ["quad_body[0] = 3", "[0, 3)"]),
    ],
    ids=["triangle_body", "quad_body"],
)
def test_body_index_out_of_range_names_the_argument(kw, expected):
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw)
    check_message(e, expected)


@pytest.mark.parametrize("field", ["triangle_body", "quad_body"])
def test_body_index_out_of_range_states_the_range(field):
    kw = modified(**{field: np.array([0, 5]) if field == "triangle_body" else np.array([3])})
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw)
    check_message(e, ["body index", "[0, 3)", "= 5" if field == "triangle_body" else "= 3"])


# ----- config -----------------------------------------------------------------

CONFIG_CASES = [
    ("unknown key", {"dt_safty": 0.5}, ["config.dt_safty", "unknown key", "allowed keys"]),
    ("non-string key", {1: 2}, ["config keys must be strings"]),
    ("dt_safety > 1", {"dt_safety": 1.5}, ["config.dt_safety = 1.5", "(0, 1]"]),
    ("dt_safety 0", {"dt_safety": 0.0}, ["config.dt_safety = 0", "(0, 1]"]),
    ("dt_safety string", {"dt_safety": "fast"}, ["config.dt_safety", "a number"]),
    ("threads 0", {"threads": 0}, ["config.threads = 0", "[1, 1024]"]),
    ("threads negative", {"threads": -1}, ["config.threads = -1", "non-negative integer"]),
    ("threads fraction", {"threads": 1.5}, ["config.threads = 1.5", "integer"]),
    ("dt negative", {"dt": -1e-7}, ["config.dt = -0.0000001", "> 0"]),
    ("dt NaN", {"dt": float("nan")}, ["config.dt", "> 0"]),
    ("thickness 0", {"thickness": 0.0}, ["config.thickness = 0", "> 0"]),
    ("ledger_interval 0", {"ledger_interval": 0}, ["config.ledger_interval = 0", ">= 1"]),
    ("dt_update_interval 0", {"dt_update_interval": 0}, ["config.dt_update_interval = 0", ">= 1"]),
    ("min_jacobian 1", {"min_jacobian": 1.0}, ["config.min_jacobian = 1", "(0, 1)"]),
    ("dt_floor_fraction 1", {"dt_floor_fraction": 1.0}, ["config.dt_floor_fraction = 1", "[0, 1)"]),
    ("penalty_scale 0", {"penalty_scale": 0.0}, ["config.penalty_scale = 0", "> 0"]),
    ("skin negative", {"skin": -1e-4}, ["config.skin", "> 0"]),
    ("bulk viscosity negative", {"bulk_viscosity_linear": -0.06}, ["config.bulk_viscosity_linear", ">= 0"]),
    ("narrow_phase", {"narrow_phase": "gjk"}, ["config.narrow_phase = gjk", "'sat', 'node_to_face', 'slab' or 'parry'"]),
    ("element_law", {"element_law": "neo_hooke"}, ["config.element_law", "'svk' or 'corotational'"]),
    ("effect not boolean", {"friction": "yes"}, ["config.friction = yes", "boolean"]),
]


@pytest.mark.parametrize("config, expected", [c[1:] for c in CONFIG_CASES], ids=[c[0] for c in CONFIG_CASES])
def test_bad_config_is_refused_with_its_name(config, expected):
    with pytest.raises(ValueError) as e:
        core.Simulation(**base(), config=config)
    check_message(e, expected)


def test_unknown_config_key_lists_every_allowed_key():
    with pytest.raises(ValueError) as e:
        core.Simulation(**base(), config={"gravty": False})
    msg = str(e.value)
    for key in core.CONFIG_KEYS:
        assert key in msg


def test_fixed_dt_above_critical_is_refused_with_the_limit():
    critical = cs.grain_on_floor().stable_step["critical"]
    with pytest.raises(ValueError) as e:
        cs.one_grain().build({"dt": 1.5 * critical})
    msg = str(e.value)
    assert "config.dt" in msg and "critical" in msg and "dt_force" in msg
    limit = float(re.search(r"use dt <= ([0-9.eE+-]+) s", msg).group(1))
    assert limit == pytest.approx(critical, rel=1e-4)  # printed with 5 significant digits
    # Forced, it is accepted as given.
    assert cs.one_grain().build({"dt": 1.5 * critical, "dt_force": True}).dt == 1.5 * critical


# ----- obstacles, schedules, loads, state -------------------------------------


def sim():
    return core.Simulation(**base())


OBSTACLE_CASES = [
    ("polygon with 5 vertices", lambda s: s.add_polygon("pentagon", np.array([[0, 0], [1, 0], [1.5, 1], [0.5, 1.5], [-0.5, 1]]) * 0.01), ["'pentagon'", "5 vertices", "3 or 4"]),
    ("polygon with 2 vertices", lambda s: s.add_polygon("segment", np.array([[0, 0], [1, 0]])), ["'segment'", "2 vertices", "3 or 4"]),
    ("non-convex polygon", lambda s: s.add_polygon("dart", np.array([[0, 0], [1, 0], [0.25, 0.25], [0, 1]])), ["'dart'", "convex and counter-clockwise", "corner 2"]),
    ("clockwise polygon", lambda s: s.add_polygon("cw", np.array([[0, 0], [0, 1], [1, 0]])), ["'cw'", "counter-clockwise"]),
    ("polygon NaN vertex", lambda s: s.add_polygon("p", np.array([[0, 0], [np.nan, 0], [0, 1]])), ["vertices[1]", "finite"]),
    ("polygon vertices (k, 3)", lambda s: s.add_polygon("p", np.zeros((3, 3))), ["vertices", "(n, 2)"]),
    ("box max below min", lambda s: s.add_box("plate", (0.0, 0.0), (-1.0, 1.0)), ["'plate'", "max must exceed min"]),
    ("half-plane zero normal", lambda s: s.add_half_plane("floor", (0.0, 0.0), (0.0, 0.0)), ["'floor'", "normal non-zero"]),
    ("half-plane NaN point", lambda s: s.add_half_plane("floor", (np.nan, 0.0), (0.0, 1.0)), ["'floor'", "finite"]),
    ("obstacle friction negative", lambda s: s.add_half_plane("floor", (0, 0), (0, 1), friction=-1.0), ["'floor'", "friction = -1", ">= 0"]),
    ("obstacle restitution 0", lambda s: s.add_box("plate", (0, 0), (1, 1), restitution=0.0), ["'plate'", "restitution = 0", "(0, 1]"]),
    ("obstacle velocity index", lambda s: s.set_obstacle_velocity(0, np.array([0.0]), np.array([[1.0, 0.0]])), ["obstacle index = 0", "[0, 0)"]),
]

SCHEDULE_CASES = [
    ("times not increasing", lambda s: s.set_gravity(np.array([0.0, 0.3, 0.3]), np.zeros((3, 2))), ["gravity[2].time = 0.3", "strictly increasing"]),
    ("times decreasing", lambda s: s.set_gravity(np.array([0.0, 0.3, 0.1]), np.zeros((3, 2))), ["gravity[2].time = 0.1", "strictly increasing"]),
    ("lengths differ", lambda s: s.set_gravity(np.array([0.0, 1.0]), np.zeros((3, 2))), ["gravity", "2 times, 3 values"]),
    ("empty", lambda s: s.set_gravity(np.zeros(0), np.zeros((0, 2))), ["gravity", "at least one row"]),
    ("NaN acceleration", lambda s: s.set_gravity(np.array([0.0, 1.0]), np.array([[0, -9.81], [0, np.nan]])), ["accelerations[1]", "finite"]),
    ("accelerations (k, 3)", lambda s: s.set_gravity(np.array([0.0]), np.zeros((1, 3))), ["accelerations", "(n, 2)"]),
    ("times 2-D", lambda s: s.set_gravity(np.zeros((1, 1)), np.zeros((1, 2))), ["times", "1-D"]),
    ("times inf", lambda s: s.set_gravity(np.array([0.0, np.inf]), np.zeros((2, 2))), ["times[1]", "finite"]),
]

LOAD_CASES = [
    ("body load body out of range", lambda s: s.add_body_load(3, (1.0, 0.0), 0.0, 1e-3), ["body_load.body = 3", "[0, 3)"]),
    ("body load empty window", lambda s: s.add_body_load(0, (1.0, 0.0), 1e-3, 1e-3), ["body_load", "end > start"]),
    ("body load NaN", lambda s: s.add_body_load(0, (np.nan, 0.0), 0.0, 1e-3), ["body_load", "finite"]),
    ("body velocity body out of range", lambda s: s.set_body_velocity(3, (1.0, 0.0)), ["body = 3", "[0, 3)"]),
    ("body velocity NaN", lambda s: s.set_body_velocity(0, (1.0, 0.0), np.inf), ["body velocity", "finite"]),
    ("constraint node out of range", lambda s: s.add_constraint(10, True, True), ["constraint.node = 10", "[0, 10)"]),
    ("constraint NaN velocity", lambda s: s.add_constraint(0, True, True, (np.nan, 0.0)), ["constraint.velocity", "finite"]),
    ("positions rows", lambda s: s.set_positions(np.zeros((9, 2))), ["positions", "9 rows", "10 nodes"]),
    ("positions NaN", lambda s: s.set_positions(np.where(np.arange(20).reshape(10, 2) == 5, np.nan, 0.0)), ["positions[2]", "finite"]),
    ("velocities rows", lambda s: s.set_velocities(np.zeros((11, 2))), ["velocities", "11 rows", "10 nodes"]),
    ("velocities (n, 3)", lambda s: s.set_velocities(np.zeros((10, 3))), ["velocities", "(n, 2)"]),
    ("body_nodes out of range", lambda s: s.body_nodes(3), ["body = 3", "[0, 3)"]),
    ("body_properties out of range", lambda s: s.body_properties(7), ["body = 7", "[0, 3)"]),
    ("body_motion out of range", lambda s: s.body_motion(3), ["body = 3", "[0, 3)"]),
    ("body_contact_force out of range", lambda s: s.body_contact_force(4), ["body = 4", "[0, 3)"]),
    ("run_until NaN", lambda s: s.run_until(float("nan")), ["t = NaN", "finite"]),
    ("run_until inf", lambda s: s.run_until(float("inf")), ["t = inf", "finite"]),
]


@pytest.mark.parametrize(
    "call, expected",
    [c[1:] for c in OBSTACLE_CASES + SCHEDULE_CASES + LOAD_CASES],
    ids=[c[0] for c in OBSTACLE_CASES + SCHEDULE_CASES + LOAD_CASES],
)
def test_bad_call_is_refused_with_its_name(call, expected):
    s = sim()
    with pytest.raises(ValueError) as e:
        call(s)
    check_message(e, expected)


def test_schedule_of_an_obstacle_is_checked():
    s = sim()
    s.add_box("plate", (0.1, 0.0), (0.2, 0.01))
    with pytest.raises(ValueError) as e:
        s.set_obstacle_velocity(0, np.array([0.0, 0.0]), np.zeros((2, 2)))
    check_message(e, ["obstacle velocity[1].time = 0", "strictly increasing"])
    with pytest.raises(ValueError) as e:
        s.set_obstacle_velocity(1, np.array([0.0]), np.zeros((1, 2)))
    check_message(e, ["obstacle index = 1", "[0, 1)"])


def test_constraint_on_a_rigid_body_is_refused():
    s = core.Simulation(**base(), body_rigid=np.array([True, False, False]))
    with pytest.raises(ValueError) as e:
        s.add_constraint(1, True, False)
    check_message(e, ["constraint.node = 1", "rigid"])


@pytest.mark.parametrize(
    "call",
    [
        lambda s: s.set_body_velocity(-1, (1.0, 0.0)),
        lambda s: s.add_body_load(-1, (1.0, 0.0), 0.0, 1e-3),
        lambda s: s.add_constraint(-1, True, True),
        lambda s: s.body_nodes(-1),
        lambda s: s.step(-1),
    ],
    ids=["set_body_velocity", "add_body_load", "add_constraint", "body_nodes", "step"],
)
def test_negative_index_is_a_value_error(call):
    s = sim()
    with pytest.raises(ValueError) as e:
        call(s)
    assert "-1" in str(e.value)


def test_refused_obstacle_is_not_added():
    # An obstacle whose contact law is out of range is refused as a whole: nothing is
    # added and the simulation keeps its step (the dashpot no longer lowers the step, so
    # no valid law can make a fixed dt too large).
    critical = cs.one_grain().build().stable_step["critical"]
    s = cs.one_grain().build({"dt": 0.99 * critical})
    with pytest.raises(ValueError) as e:
        s.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0), restitution=1.5)
    assert "restitution" in str(e.value)
    assert s.obstacle_names == []
    assert s.stable_step["ratio"] <= 1.0
    s.step(10)


# ----- module functions ----------------------------------------------------------


@pytest.mark.parametrize(
    "call, expected",
    [
        (lambda: core.disk_mesh((0.0, 0.0), 0.0), ["radius = 0", "> 0", "[0, 6]"]),
        (lambda: core.disk_mesh((0.0, 0.0), -1.0), ["radius = -1", "> 0"]),
        (lambda: core.disk_mesh((0.0, 0.0), float("nan")), ["radius = NaN", "> 0"]),
        (lambda: core.disk_mesh((0.0, 0.0), 0.01, 7), ["level = 7", "[0, 6]"]),
        (lambda: core.damping_ratio_for_restitution(0.0), ["e = 0", "(0, 1]"]),
        (lambda: core.damping_ratio_for_restitution(1.5), ["e = 1.5", "(0, 1]"]),
        (lambda: core.damping_ratio_for_restitution(float("nan")), ["e = NaN", "(0, 1]"]),
    ],
    ids=["radius 0", "radius negative", "radius NaN", "level 7", "e 0", "e 1.5", "e NaN"],
)
def test_bad_module_function_input(call, expected):
    with pytest.raises(ValueError) as e:
        call()
    check_message(e, expected)


# ----- states from elsewhere ----------------------------------------------------


def test_state_from_another_model_is_refused():
    state = sim().save_state()
    other = cs.grain_on_floor()
    with pytest.raises(ValueError) as e:
        other.load_state(state)
    check_message(e, ["state holds 10 nodes", "the model has 3", "must match"])
    # Same sizes, other coordinates: caught by the fingerprint.
    kw = base()
    kw["nodes"] = kw["nodes"] + 1e-3
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw).load_state(state)
    check_message(e, ["different model"])
    # A larger saved model is not an extension of a smaller one.
    with pytest.raises(ValueError) as e:
        other.load_state(state, allow_extension=True)
    check_message(e, ["state holds 10 nodes", "must not be smaller"])


def test_damaged_state_is_refused():
    s = sim()
    s.step(10)
    state = s.save_state()
    with pytest.raises(ValueError) as e:
        s.load_state(state[: len(state) - 7])
    check_message(e, ["truncated", f"of {len(state) - 7}"])
    with pytest.raises(ValueError) as e:
        s.load_state(state[:12])
    check_message(e, ["truncated"])
    with pytest.raises(ValueError) as e:
        s.load_state(state + b"\0\0")
    check_message(e, ["2 trailing bytes"])
    with pytest.raises(ValueError) as e:
        s.load_state(b"not a state, just some bytes")
    check_message(e, ["not a dfem state"])
    with pytest.raises(ValueError) as e:
        s.load_state(b"")
    check_message(e, ["truncated"])
    # The failed loads left the simulation as it was.
    assert s.step_count == 10 and s.save_state() == state


def test_all_rigid_without_contact_needs_a_dt():
    kw = dict(base(), body_rigid=np.ones(3, bool), body_contact=np.zeros(3, bool))
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw)
    check_message(e, ["no stable increment", "config.dt"])
    assert core.Simulation(**kw, config={"dt": 1e-6}).dt == 1e-6


def test_huge_unsigned_index_is_reported_as_given():
    kw = base()
    kw["triangles"] = np.array([[0, 1, 2**63], [3, 4, 5]], dtype=np.uint64)
    with pytest.raises(ValueError) as e:
        core.Simulation(**kw)
    check_message(e, ["triangles", "exceeds 2^63 - 1"])


# ----- inputs that must be accepted as the same model ------------------------------


@pytest.mark.parametrize(
    "convert",
    [
        lambda k, v: v.tolist(),
        lambda k, v: v.astype(">f8") if v.dtype.kind == "f" else v.astype(">i4"),
        lambda k, v: np.asfortranarray(v),
        lambda k, v: np.repeat(v, 2, axis=0)[::2],  # a strided view
        lambda k, v: v.astype(np.uint16) if v.dtype.kind == "i" else v,
    ],
    ids=["lists", "big-endian", "fortran", "strided", "small ints"],
)
def test_equivalent_array_layouts_give_the_same_model(convert):
    ref = core.Simulation(**base())
    kw = {k: convert(k, v) for k, v in base().items()}
    s = core.Simulation(**kw)
    np.testing.assert_array_equal(s.positions, ref.positions)
    np.testing.assert_array_equal(s.node_masses, ref.node_masses)
    np.testing.assert_array_equal(s.element_body, ref.element_body)
