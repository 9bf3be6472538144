"""The contact stiffness an impact runs with (``dfem.simulation.contact_penalty_scale``,
applied by ``make_simulation``): the scene's own penalty at the study's speeds and for a
bed, raised for fast or soft impacts so that the point-mass overlap v sqrt(mu / k) of the
disk on one grain stays at ``numerics.impact_overlap`` of the grain's inradius."""

from pathlib import Path

import pytest

from dfem.impact import impact_model
from dfem.io import open_run
from dfem.scene import from_dict, from_toml
from dfem.simulation import contact_penalty_scale, make_simulation

SHIPPED = Path(__file__).resolve().parent.parent / "python" / "dfem" / "data" / "small_bed.h5"
pytestmark = pytest.mark.skipif(not SHIPPED.exists(), reason="the settled small bed is not shipped in this checkout")


@pytest.fixture(scope="module")
def bed():
    """The shipped bed's scene and the impact model on it (the disk above its middle)."""
    with open_run(SHIPPED) as b:
        scene, model = from_toml(b.scene_text), b.model
    return scene, impact_model(model, scene, (0.5 * scene.bed.width, 0.1), 0.09)


@pytest.fixture(scope="module")
def bed_only():
    with open_run(SHIPPED) as b:
        return from_toml(b.scene_text), b.model


def at(base, speed, grain_modulus_factor=1.0, **numerics):
    g = base.materials.grain
    return from_dict({"projectile": {"speed": speed}, "numerics": numerics,
                      "materials": {"grain": {"density": g.density, "youngs_modulus": grain_modulus_factor * g.youngs_modulus,
                                              "poisson_ratio": g.poisson_ratio}}}, base=base)


def test_the_study_speeds_keep_the_scenes_penalty(bed):
    base, model = bed
    for v in (1.0, 2.0, 5.0, 7.0, 10.0):
        assert contact_penalty_scale(at(base, v), model) == base.numerics.penalty_scale
        assert contact_penalty_scale(at(base, v, penalty_scale=2.5), model) == 2.5


def test_beyond_them_the_stiffness_grows_as_the_square_of_the_speed(bed):
    base, model = bed
    s20, s40 = contact_penalty_scale(at(base, 20.0), model), contact_penalty_scale(at(base, 40.0), model)
    assert s20 > 1.0
    assert s40 / s20 == pytest.approx(4.0, rel=1e-12)
    # a tighter overlap asks for the inverse square more
    s40_tight = contact_penalty_scale(at(base, 40.0, impact_overlap=0.05), model)
    assert s40_tight / s40 == pytest.approx(4.0, rel=1e-12)


def test_a_soft_bed_gets_the_same_absolute_stiffness(bed):
    # The needed k = mu (v / (f r))^2 does not depend on the modulus: a bed 100 times softer
    # runs with a penalty scale that restores the same stiffness.
    base, model = bed
    e_g, e_d = base.materials.grain.youngs_modulus, base.materials.disk.youngs_modulus
    pair = lambda a, b: 2 * a * b / (a + b)  # noqa: E731
    k_stiff = contact_penalty_scale(at(base, 30.0), model) * pair(e_g, e_d)
    k_soft = contact_penalty_scale(at(base, 30.0, 0.01), model) * pair(0.01 * e_g, e_d)
    assert k_soft == pytest.approx(k_stiff, rel=1e-12)


def test_zero_keeps_the_scenes_penalty_at_any_speed(bed):
    base, model = bed
    assert contact_penalty_scale(at(base, 50.0, impact_overlap=0.0), model) == 1.0


def test_a_negative_overlap_is_refused_by_name(bed):
    base, _ = bed
    with pytest.raises(ValueError, match="numerics.impact_overlap"):
        at(base, 5.0, impact_overlap=-0.1).validate()


def test_a_bed_without_the_projectile_keeps_the_scenes_penalty(bed_only):
    # Settling and the plate push never raise it, whatever the scene's launch speed.
    base, model = bed_only
    assert contact_penalty_scale(at(base, 50.0), model) == base.numerics.penalty_scale


def test_the_engine_runs_with_it(bed):
    # The contact limit of the stable step falls as 1 / sqrt(penalty): the engine got it.
    base, model = bed
    slow, fast = (make_simulation(model, at(base, v), config={"threads": 1}) for v in (5.0, 50.0))
    ratio = slow.stable_step["contact"] / fast.stable_step["contact"]
    assert ratio == pytest.approx(contact_penalty_scale(at(base, 50.0), model) ** 0.5, rel=1e-6)
