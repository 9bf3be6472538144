"""Properties (hypothesis): any input to the scene loader, or to the engine face,
gives a result or the project's own error, never another exception or a crash.

Scene loader: any nested data, any TOML text and any file bytes give a valid
:class:`~dfem.scene.Scene` or a :class:`~dfem.scene.SceneError`; a valid scene
writes TOML that reads back to an equal scene. Engine face: any array in place
of one argument of ``Simulation`` and any state bytes give a model or a
``ValueError``/``TypeError``.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dfem._core as core
from dfem import scene as sc
from dfem.scene import SceneError, from_dict, from_toml, load, to_toml

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                           HealthCheck.function_scoped_fixture])


def _schema_paths(obj, prefix=""):
    out = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out += _schema_paths(v, prefix + f.name + ".")
        else:
            out.append(prefix + f.name)
    return out


PATHS = _schema_paths(sc.Scene())
SECTIONS = sorted({p.rsplit(".", 1)[0] for p in PATHS if "." in p})

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["right", "custom", "table", "shake", "impulse", "svk", "parry"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                      st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=10)


def _nest(path, value):
    d = value
    for key in reversed(path.split(".")):
        d = {key: d}
    return d


def _merge(a, b):
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


settings_of_fields = st.lists(st.tuples(st.sampled_from(PATHS + SECTIONS + ["bogus", "bed.bogus"]), values),
                              max_size=5)


def _own_result(call):
    """The result of ``call()``: a Scene, or None after a SceneError; anything else fails."""
    try:
        s = call()
    except SceneError as e:
        assert e.problems and all(isinstance(p, str) and p for p in e.problems)
        return None
    assert isinstance(s, sc.Scene)
    return s


@SETTINGS
@given(settings_of_fields)
def test_any_data_gives_a_scene_or_a_scene_error(items):
    data = {}
    for path, value in items:
        data = _merge(data, _nest(path, value))
    s = _own_result(lambda: from_dict(data))
    if s is not None:
        assert from_toml(to_toml(s)) == s


@SETTINGS
@given(st.sampled_from(PATHS), values)
def test_one_field_set_to_anything_is_named_or_accepted(path, value):
    s = _own_result(lambda: from_dict(_nest(path, value)))
    if s is None:
        with pytest.raises(SceneError) as e:
            from_dict(_nest(path, value))
        first = path.split(".")
        # The problem names the field, one of its parents or (for cross-field rules) a related field.
        assert any(p.split(" ")[0].rstrip(":").split(".")[0] in {first[0], "outputs", "bed", "projectile", "settle",
                                                                  "gravity", "run", "materials"}
                   for p in e.value.problems), e.value.problems
    else:
        assert from_toml(to_toml(s)) == s


@SETTINGS
@given(st.text(max_size=300))
def test_any_text_gives_a_scene_or_a_scene_error(text):
    _own_result(lambda: from_toml(text))


toml_lines = st.lists(st.one_of(
    st.builds(lambda s: f"[{s}]", st.sampled_from(SECTIONS + ["bed.grain", "nope"])),
    st.builds(lambda p, v: f"{p.rsplit('.', 1)[-1]} = {v}", st.sampled_from(PATHS),
              st.sampled_from(["1", "-1", "0.0", "1e308", "-1e-320", "nan", "inf", "-inf", "true", '"x"', "[]",
                               "[1, 2]", "[[0.0, -9.81]]", "[[0.0, 0.0], [0.003, 0.0], [0.0, 0.003]]", "{a = 1}",
                               "1979-05-27", "0x10", "99999999999999999999"])),
), max_size=12)


@SETTINGS
@given(toml_lines)
def test_any_toml_of_the_schema_gives_a_scene_or_a_scene_error(lines):
    _own_result(lambda: from_toml("\n".join(lines)))


@SETTINGS
@given(st.binary(max_size=200))
def test_any_file_bytes_give_a_scene_or_a_scene_error_naming_the_file(tmp_path, data):
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    try:
        load(str(path))
    except SceneError as e:
        assert all(str(path) in p for p in e.problems), e.problems


# ----- the engine face ---------------------------------------------------------------

L = 3e-3


def _base():
    nodes = np.array([[0, 0], [L, 0], [0, L], [2 * L, 0], [3 * L, 0], [2 * L, L],
                      [4 * L, 0], [5 * L, 0], [5 * L, L], [4 * L, L]], dtype=float)
    return dict(nodes=nodes, materials=np.array([[2600.0, 7e9, 0.2], [2500.0, 4.5e9, 0.2]]),
                body_material=np.array([0, 0, 1]), triangles=np.array([[0, 1, 2], [3, 4, 5]]),
                triangle_body=np.array([0, 1]), quads=np.array([[6, 7, 8, 9]]), quad_body=np.array([2]))


arrays = st.one_of(
    st.builds(lambda shape, fill: np.full(shape, fill),
              st.lists(st.integers(0, 5), min_size=0, max_size=3).map(tuple),
              st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6))),
    st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=4), max_size=6),
    st.lists(st.integers(-(2**63), 2**63 - 1), max_size=6).map(np.array),
    st.text(max_size=5), st.none(),
)


@SETTINGS
@given(st.sampled_from(sorted(_base())), arrays)
def test_any_array_in_place_of_one_model_argument_gives_a_model_or_a_value_error(name, value):
    kw = _base()
    kw[name] = value
    try:
        sim = core.Simulation(**kw)
    except (ValueError, TypeError, OverflowError) as e:
        assert str(e)
        return
    assert sim.n_nodes >= 0 and np.isfinite(sim.positions).all()


@SETTINGS
@given(st.binary(max_size=400), st.booleans())
def test_any_bytes_as_a_state_are_refused_with_a_value_error(data, extension):
    sim = core.Simulation(**_base())
    with pytest.raises(ValueError):
        sim.load_state(b"DFEMSTAT" + data if data[:1] != b"\x00" else data, allow_extension=extension)


@SETTINGS
@given(st.integers(0, 10**4), st.integers(0, 255))
def test_a_saved_state_with_one_byte_changed_is_refused(index, value):
    sim = core.Simulation(**_base())
    sim.step(5)
    state = bytearray(sim.save_state())
    i = index % len(state)
    if state[i] == value:
        value ^= 1
    state[i] = value
    with pytest.raises(ValueError):
        core.Simulation(**_base()).load_state(bytes(state))
    assert math.isfinite(sim.time)
