"""Round trip through ``dfem._core``: build from numpy arrays, add obstacles and
loads, step, read everything back and compare with theory derived here.

Materials and sizes are the reference study's (see ``core_scenes``). Every
tolerance is derived from the time step or from rounding, never from a run.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import core_scenes as cs
import dfem
import dfem._core as core

G = cs.G
L = cs.LEG
RHO, E, NU = cs.GRAIN_MATERIAL


# ----- module level ----------------------------------------------------------


def test_module_constants():
    assert isinstance(core.__version__, str) and core.__version__ == dfem.__version__
    assert all(isinstance(k, str) for k in core.CONFIG_KEYS)
    for effect in ("friction", "contact_damping", "bulk_viscosity", "hourglass", "gravity", "energy_ledger"):
        assert effect in core.CONFIG_KEYS
    assert len(set(core.CONFIG_KEYS)) == len(core.CONFIG_KEYS)
    assert core.ENERGY_NAMES[-2:] == ["balance_error", "balance_relative"]
    assert issubclass(core.SimulationError, RuntimeError)


def test_disk_mesh_is_the_inscribed_polygon():
    r, centre = cs.DISK_RADIUS, (0.1, 0.2)
    nodes, quads = core.disk_mesh(centre, r)
    assert nodes.dtype == np.float64 and nodes.ndim == 2 and nodes.shape[1] == 2
    assert quads.dtype == np.int64 and quads.shape == (32, 4)  # level 0: 32 quads (the study's mesh)
    assert quads.min() >= 0 and quads.max() < len(nodes)
    areas = np.array([cs.polygon_area(nodes[q]) for q in quads])
    assert np.all(areas > 0.0)  # counter-clockwise
    dist = np.hypot(*(nodes - centre).T)
    assert dist.max() <= r * (1 + 1e-12)
    # The boundary is the regular k-gon inscribed in the circle, k = 16 at level 0:
    # area k r² sin(2π/k) / 2.
    k = 16
    assert np.isclose(np.sum(dist > r * (1 - 1e-12)), k)
    assert areas.sum() == pytest.approx(k * r * r * np.sin(2 * np.pi / k) / 2, rel=1e-12)
    # Each level quadruples the count.
    assert core.disk_mesh(centre, r, 1)[1].shape == (4 * 32, 4)


def test_shake_schedule_is_table_2():
    # Table 2 of the reference study: sim time (s) and vertical gravity (m/s²).
    t, a = core.shake_schedule()
    assert t.dtype == np.float64 and a.dtype == np.float64
    np.testing.assert_array_equal(t, [0, 0.3, 0.55, 0.8, 1.1, 1.4])
    np.testing.assert_array_equal(a[:, 0], 0.0)
    np.testing.assert_array_equal(a[:, 1], [-9.81, -9.81, 5.0, -12.0, -9.81, -9.81])


@pytest.mark.parametrize("e", [0.2, 0.5, 0.9])
def test_damping_ratio_gives_the_restitution(e):
    """Integrate the non-pulling spring–dashpot x'' = -x - 2ζx' (unit frequency) from
    x = 0, x' = 1 until the force x + 2ζx' vanishes; the rebound speed is e."""
    zeta = core.damping_ratio_for_restitution(e)
    assert 0.0 < zeta

    def force_zero(t, y):
        return y[0] + 2 * zeta * y[1]

    force_zero.terminal, force_zero.direction = True, -1
    sol = solve_ivp(lambda t, y: [y[1], -y[0] - 2 * zeta * y[1]], (0, 50), [0.0, 1.0], events=force_zero, rtol=1e-11, atol=1e-13)
    assert -sol.y_events[0][0][1] == pytest.approx(e, rel=1e-6)
    assert core.damping_ratio_for_restitution(1.0) == 0.0  # elastic: no dashpot


# ----- model read-back -------------------------------------------------------


def three_grains_and_disk():
    s = cs.Scene()
    for i in range(3):
        s.grain(cs.right_triangle((i * 2 * L, 0.0)))
    disk_centre = (0.05, 0.05)
    s.disk(disk_centre)
    return s, disk_centre


def test_model_read_back_shapes_dtypes_and_masses():
    s, centre = three_grains_and_disk()
    sim = s.build()
    n = s.n_nodes
    assert (sim.n_nodes, sim.n_elements, sim.n_bodies) == (n, 3 + 32, 4)
    for name in ("positions", "velocities", "reference_positions", "node_forces"):
        a = getattr(sim, name)
        assert a.shape == (n, 2) and a.dtype == np.float64, name
    np.testing.assert_array_equal(sim.positions, np.array(s.nodes))
    np.testing.assert_array_equal(sim.reference_positions, np.array(s.nodes))
    np.testing.assert_array_equal(sim.velocities, 0.0)
    assert sim.node_body.dtype == np.uint32 and sim.element_body.dtype == np.uint32
    np.testing.assert_array_equal(sim.node_body, [0, 0, 0, 1, 1, 1, 2, 2, 2] + [3] * (n - 9))
    np.testing.assert_array_equal(sim.element_body, [0, 1, 2] + [3] * 32)  # triangles first, then quads
    np.testing.assert_array_equal(sim.body_nodes(1), [3, 4, 5])
    assert sim.body_nodes(3).dtype == np.uint32
    assert (sim.time, sim.step_count) == (0.0, 0)

    # Lumped masses: a grain node carries ρ A / 3 (A = L²/2, thickness 1 m).
    m = sim.node_masses
    assert m.shape == (n,) and m.dtype == np.float64
    np.testing.assert_allclose(m[:9], RHO * L * L / 6, rtol=1e-12)
    # Grain: mass ρ L²/2, centroid at L/3; polar moment that of its three lumped node masses
    # ρ L²/6 at squared distances 2L²/9, 5L²/9, 5L²/9 from it: 2 ρ L⁴/9, four times the
    # triangle's exact ρ ∫r² dA = ρ L⁴/18 (what its nodes turn with when it deforms).
    mass, inertia, c = sim.body_properties(1)
    assert mass == pytest.approx(cs.grain_mass(), rel=1e-12)
    assert inertia == pytest.approx(4 * RHO * L**4 / 18, rel=1e-12)
    assert c == pytest.approx((2 * L + L / 3, L / 3), rel=1e-12)
    # Disk: the inscribed 16-gon of radius r: area k r² sin θ / 2; polar moment that of its
    # lumped node masses, a little above the polygon's exact k r⁴ sin θ (2 + cos θ) / 12, θ = 2π/k.
    k, r, theta = 16, cs.DISK_RADIUS, 2 * np.pi / 16
    rho_d = cs.DISK_MATERIAL[0]
    mass, inertia, c = sim.body_properties(3)
    assert mass == pytest.approx(rho_d * k * r * r * np.sin(theta) / 2, rel=1e-12)
    assert m[9:].sum() == pytest.approx(mass, rel=1e-12)
    offsets = sim.reference_positions[9:] - np.array(centre)
    assert inertia == pytest.approx(float((m[9:] * (offsets**2).sum(axis=1)).sum()), rel=1e-12)
    assert inertia > 1.01 * rho_d * k * r**4 * np.sin(theta) * (2 + np.cos(theta)) / 12
    assert c == pytest.approx(centre, rel=1e-12)

    stress, strain = sim.element_stress_strain()
    assert stress.shape == strain.shape == (35, 4) and stress.dtype == np.float64
    # Reference configuration: unstressed up to rounding of F = I (a few ulps times E).
    np.testing.assert_allclose(stress, 0.0, rtol=0, atol=1e-14 * E)
    assert sim.effects == {k: True for k in ("friction", "contact_damping", "bulk_viscosity", "hourglass", "gravity", "energy_ledger")}
    stats = sim.stats
    assert {"pairs", "contact_points", "builds", "max_depth", "max_depth_run", "max_depth_fraction_run", "skin", "times"} <= set(stats)
    assert set(stats["times"]) == {"elements", "broad_phase", "narrow_phase", "scatter", "integration", "ledger"}


def test_effects_follow_the_config():
    cfg = {"friction": False, "bulk_viscosity": False, "energy_ledger": False}
    sim = cs.one_grain().build(cfg)
    assert sim.effects["friction"] is False and sim.effects["bulk_viscosity"] is False
    assert sim.effects["gravity"] is True
    sim.step(10)
    assert len(sim.energy_history()["step"]) == 0  # the ledger is off: nothing recorded


def cst_critical_step(x, density, youngs_modulus, poisson_ratio):
    """2 / omega_max of a constant-strain triangle at corners `x` (3, 2) m from the dense
    eigenvalues of its lumped M^-1 K in plane strain (K = A B^T D B, M = rho A / 3 per node)."""
    lam = youngs_modulus * poisson_ratio / ((1 + poisson_ratio) * (1 - 2 * poisson_ratio))
    mu = youngs_modulus / (2 * (1 + poisson_ratio))
    d = np.array([[lam + 2 * mu, lam, 0], [lam, lam + 2 * mu, 0], [0, 0, mu]])
    a2 = (x[1, 0] - x[0, 0]) * (x[2, 1] - x[0, 1]) - (x[1, 1] - x[0, 1]) * (x[2, 0] - x[0, 0])
    b = np.zeros((3, 6))
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        bi, ci = (x[j, 1] - x[k, 1]) / a2, (x[k, 0] - x[j, 0]) / a2
        b[0, 2 * i], b[1, 2 * i + 1], b[2, 2 * i], b[2, 2 * i + 1] = bi, ci, ci, bi
    k = 0.5 * a2 * b.T @ d @ b
    return 2 / np.sqrt(np.linalg.eigvalsh(k / (density * 0.5 * a2 / 3)).max())


def test_stable_step_matches_its_formulas():
    """time_step.rs: the element limit is 2 / omega_max of the element's lumped M^-1 K
    (here from a dense eigen-solve) times sqrt(1+b1²) - b1 for bulk viscosity b1 = 0.06;
    contact estimate 2 sqrt(m_min/(2 kn)) (sqrt(1+z²) - z) with kn = 0.1 E t and the
    local dashpot's ratio z = 0.05; critical 1/dt² = 1/dt_e² + 1/dt_c²; resolution
    π / sqrt(2 kn / m_body) / 10; dt = 0.8 min."""
    sim = cs.grain_on_floor()
    s = sim.stable_step
    assert set(s) == {"element", "element_index", "contact", "critical", "resolution", "ratio"}
    b1 = 0.06
    x = np.asarray(sim.positions)[:3]
    dt_e = cst_critical_step(x, *cs.GRAIN_MATERIAL) * (np.sqrt(1 + b1 * b1) - b1)
    assert s["element"] == pytest.approx(dt_e, rel=1e-9)
    assert s["element_index"] == 0
    kn, z, m_node = 0.1 * E, 0.05, RHO * L * L / 6
    dt_c = 2 * np.sqrt(m_node / (2 * kn)) * (np.sqrt(1 + z * z) - z)
    assert s["contact"] == pytest.approx(dt_c, rel=1e-12)
    assert s["critical"] == pytest.approx(1 / np.sqrt(dt_e**-2 + dt_c**-2), rel=1e-9)
    assert s["resolution"] == pytest.approx(np.pi / np.sqrt(2 * kn / cs.grain_mass()) / 10, rel=1e-12)
    assert sim.dt == pytest.approx(0.8 * min(s["critical"], s["resolution"]), rel=1e-9)
    assert s["ratio"] == pytest.approx(sim.dt / s["critical"], rel=1e-12)


def test_fixed_dt_below_critical_is_used_and_forced_dt_reports_its_ratio():
    critical = cs.one_grain().build().stable_step["critical"]
    sim = cs.one_grain().build({"dt": 0.5 * critical})
    assert sim.dt == 0.5 * critical
    forced = cs.one_grain().build({"dt": 2 * critical, "dt_force": True})
    assert forced.stable_step["ratio"] == pytest.approx(2.0, rel=1e-12)


# ----- free fall, rest, obstacles ---------------------------------------------


@pytest.mark.parametrize("rigid", [False, True])
def test_free_fall_before_contact(rigid):
    """Central difference from rest under constant g: v_{k+1/2} = -(k+1) g dt and
    y_n = y0 - g dt² n(n+1)/2 = y0 - g t²/2 - g t dt/2, so |y - (y0 - g t²/2)| <= g t dt."""
    y0 = 0.01
    s = cs.Scene()
    s.grain(cs.right_triangle((0.0, y0)), rigid=rigid)
    sim = s.build()
    sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    n = 3000
    sim.step(n)
    t, dt = sim.time, sim.dt
    assert sim.step_count == n and t == pytest.approx(n * dt, rel=1e-9)
    assert y0 - G * t * t / 2 > 0.001  # still in the air
    x_ref = sim.reference_positions
    np.testing.assert_allclose(sim.positions[:, 0], x_ref[:, 0], rtol=0, atol=1e-12 * L)  # rounding of F = I
    np.testing.assert_allclose(sim.positions[:, 1], x_ref[:, 1] - G * t * t / 2, rtol=0, atol=G * t * dt)
    np.testing.assert_allclose(sim.velocities[:, 1], -G * t, rtol=0, atol=G * dt)

    c = sim.contacts()
    assert len(c["element_a"]) == 0 and c["point"].shape == (0, 2)
    np.testing.assert_array_equal(sim.reactions, [[0.0, 0.0]])

    # Ledger: K = -ΔU_gravity, and the balance is exact to rounding for a constant force.
    e = sim.energies
    assert set(e) == set(core.ENERGY_NAMES) | {"total"}
    m = cs.grain_mass()
    assert e["kinetic"] == pytest.approx(0.5 * m * (G * t) ** 2, rel=2 * dt / t)
    assert e["gravity_potential"] == pytest.approx(-e["kinetic"], rel=1e-9)
    assert abs(e["balance_relative"]) < 1e-9
    h = sim.energy_history()
    assert set(h) == {"step", "time"} | set(core.ENERGY_NAMES)
    for name, a in h.items():
        assert a.shape == (n,), name  # one record per step (ledger_interval = 1)
    np.testing.assert_array_equal(h["step"], np.arange(n))
    assert np.all(np.diff(h["time"]) > 0)
    assert np.max(np.abs(h["balance_relative"])) < 1e-9


def test_energy_history_interval_and_clear():
    sim = cs.one_grain().build({"ledger_interval": 10})
    sim.step(200)
    h = sim.energy_history(clear=True)
    assert len(h["step"]) == 200 // 10
    np.testing.assert_array_equal(h["step"] % 10, 0)
    assert len(sim.energy_history()["kinetic"]) == 0  # cleared
    sim.step(50)
    assert len(sim.energy_history()["kinetic"]) == 5


def resting_grain(support):
    sim = cs.one_grain(height=0.0).build()
    if support == "floor":
        sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0))
    else:
        sim.add_box("table", (-0.002, -0.004), (0.006, 0.0))
    sim.step(3000)  # contact vibrations (≈ 20 steps each, e = 0.5) die out
    return sim


@pytest.mark.parametrize("support", ["floor", "box"])
def test_grain_at_rest_carries_its_weight(support):
    sim = resting_grain(support)
    m = cs.grain_mass()
    weight = m * G  # N per metre of thickness
    c = sim.contacts()
    keys = {"element_a", "element_b", "point", "normal", "depth", "normal_force", "tangential_force", "tangential_vector"}
    assert set(c) == keys
    k = len(c["element_a"])
    assert k >= 2  # the base rests on its two corners
    for name in ("element_a", "element_b"):
        assert c[name].shape == (k,) and c[name].dtype == np.int64
    for name in ("depth", "normal_force", "tangential_force"):
        assert c[name].shape == (k,) and c[name].dtype == np.float64
    for name in ("point", "normal", "tangential_vector"):
        assert c[name].shape == (k, 2) and c[name].dtype == np.float64
    np.testing.assert_array_equal(c["element_a"], 0)
    np.testing.assert_array_equal(c["element_b"], -1)  # obstacle 0 is encoded as -1 - 0
    # From the support to the grain (the reference face may be the grain's own, tilted
    # by its elastic deformation, strain ~ m g / (L E) ~ 1e-8).
    np.testing.assert_allclose(c["normal"], [[0.0, 1.0]] * k, atol=1e-6)
    assert np.all(c["depth"] > 0)
    # Penalty law: the elastic force kn·depth per point (kn = 0.1 E t) carries the weight.
    assert 0.1 * E * c["depth"].sum() == pytest.approx(weight, rel=1e-3)
    # Equilibrium: Σ normal forces = m g, horizontal forces cancel, and the support
    # feels the weight downwards.
    assert c["normal_force"].sum() == pytest.approx(weight, rel=1e-6)
    assert abs(c["tangential_vector"][:, 0].sum()) < 1e-6 * weight
    np.testing.assert_allclose(c["tangential_vector"][:, 1], 0.0, atol=1e-9 * weight)
    np.testing.assert_allclose(c["tangential_force"], -c["tangential_vector"][:, 0], atol=1e-12)  # along (-n_y, n_x)
    np.testing.assert_allclose(sim.reactions, [[0.0, -weight]], rtol=0, atol=1e-6 * weight)
    # node_forces are internal + contact (no gravity): internal forces sum to zero.
    np.testing.assert_allclose(sim.node_forces.sum(axis=0), [0.0, weight], rtol=0, atol=1e-6 * weight)
    force, with_bodies, with_obstacles = sim.body_contact_force(0)
    assert (with_bodies, with_obstacles) == (0, k)
    assert force == pytest.approx((0.0, weight), abs=1e-6 * weight)


def test_grain_at_rest_stress_is_its_weight():
    """Mean-stress theorem on the one constant-strain element: A σ = Σ_a x_a ⊗ f_a, the
    external nodal forces being gravity -m g/3 at each node and the support at the
    base y = 0. Hence σ_yy = -(m g/3)(L)/A = -2 m g/(3 L): the order of the weight
    over the width, m g / L. Plane strain: σ_zz = ν (σ_xx + σ_yy), ε_zz = 0, and
    Hooke's law ε_yy = ((1-ν²) σ_yy - ν(1+ν) σ_xx) / E."""
    sim = resting_grain("floor")
    m = cs.grain_mass()
    stress, strain = sim.element_stress_strain()
    sxx, syy, sxy, szz = stress[0]
    assert syy == pytest.approx(-2 * m * G / (3 * L), rel=1e-3)
    assert szz == pytest.approx(NU * (sxx + syy), rel=1e-6)
    assert strain[0, 3] == 0.0
    assert strain[0, 1] == pytest.approx(((1 - NU**2) * syy - NU * (1 + NU) * sxx) / E, rel=1e-3)


def test_pile_in_bin_reactions_balance_the_weight():
    """Newton for the whole pile over one step: internal and grain–grain contact forces
    cancel, so M (v_{n+1/2} - v_{n-1/2}) / dt = M g - Σ reactions, exactly up to rounding.
    Once settled, the obstacles together carry the weight M g."""
    sim = cs.pile_sim(4, 3)
    assert sim.obstacle_names == ["floor", "left_wall", "right_wall"]
    m = sim.node_masses
    weight = m.sum() * G

    def momentum():
        return (m[:, None] * sim.velocities).sum(axis=0)

    for n in (3000, 40000):  # falling and landing, then settled
        sim.step(n - sim.step_count)
        p0 = momentum()
        sim.step(1)
        dp_dt = (momentum() - p0) / sim.dt
        total = sim.reactions.sum(axis=0)  # force of the pile on every obstacle together
        assert total == pytest.approx(np.array([0.0, -weight]) - dp_dt, abs=1e-9 * weight)
    assert total == pytest.approx([0.0, -weight], abs=1e-3 * weight)
    assert sim.reactions[0, 1] < -0.5 * weight  # mostly the floor
    e = sim.energies
    assert e["friction_dissipation"] > 0 and e["contact_damping_dissipation"] > 0
    # Settled: what is left moving is a vanishing fraction of the energy released.
    assert e["kinetic"] < 1e-3 * abs(e["gravity_potential"])
    # Balance within a few per cent: the only inexact terms are contact onsets
    # (a penalty force switching on mid-step), see energy.rs.
    assert abs(e["balance_error"]) < 0.02 * abs(e["gravity_potential"])


def test_obstacles_read_back_and_move_with_their_schedule():
    sim = cs.one_grain(height=0.01).build()
    assert sim.add_half_plane("floor", (0.0, 0.0), (0.0, 1.0)) == 0
    assert sim.add_half_plane("left_wall", (-0.01, 0.0), (1.0, 0.0), friction=0.3) == 1
    assert sim.add_half_plane("right_wall", (0.01, 0.0), (-1.0, 0.0), restitution=0.9) == 2
    assert sim.add_box("plate", (0.02, 0.0), (0.03, 0.002)) == 3
    assert sim.add_polygon("wedge", np.array([[-0.03, 0.0], [-0.02, 0.0], [-0.02, 0.01]])) == 4
    assert sim.obstacle_names == ["floor", "left_wall", "right_wall", "plate", "wedge"]
    p = sim.obstacle_positions
    assert p.shape == (5, 2) and p.dtype == np.float64
    np.testing.assert_array_equal(p, [[0, 0], [-0.01, 0], [0.01, 0], [0.02, 0.0], [-0.03, 0.0]])
    assert sim.reactions.shape == (5, 2)
    # Velocity ramping from 0 to V over T: x(t) = x0 + V t² / (2T) for t <= T.
    V, T = 0.5, 1e-3
    sim.set_obstacle_velocity(3, np.array([0.0, T]), np.array([[0.0, 0.0], [V, 0.0]]))
    sim.run_until(0.5e-3)
    t = sim.time
    assert sim.obstacle_positions[3] == pytest.approx([0.02 + V * t * t / (2 * T), 0.0], rel=1e-12)
    np.testing.assert_array_equal(sim.obstacle_positions[0], [0.0, 0.0])


# ----- loads -------------------------------------------------------------------


def test_gravity_schedule_compressed_shake_table():
    """A free grain under a piecewise-linear g(t) has v(t) = ∫0^t g dτ. Central difference
    sums dt g(t_k) (left Riemann sum): over each linear piece the error telescopes to
    dt Δg / 2, and the half-step velocity lags by dt/2: |error| <= 2 dt max|g|."""
    t_tab, a_tab = core.shake_schedule()
    t_tab = t_tab * 1e-3  # the paper's table compressed into 1.4 ms
    sim = cs.one_grain().build()
    sim.set_gravity(t_tab, a_tab)
    sim.run_until(1.2e-3)
    t, dt = sim.time, sim.dt
    knots = np.concatenate([t_tab[t_tab < t], [t]])
    gy = np.interp(knots, t_tab, a_tab[:, 1])
    v_exact = np.sum(np.diff(knots) * (gy[1:] + gy[:-1]) / 2)  # trapezoids: exact for linear pieces
    np.testing.assert_allclose(sim.velocities[:, 1], v_exact, rtol=0, atol=2 * dt * np.abs(a_tab[:, 1]).max())
    np.testing.assert_allclose(sim.velocities[:, 0], 0.0, atol=1e-9)  # rounding stresses only


def test_real_shake_table_starts_with_earth_gravity():
    sim = cs.one_grain().build()
    sim.set_gravity(*core.shake_schedule())
    sim.step(1000)
    np.testing.assert_allclose(sim.velocities[:, 1], -9.81 * sim.time, rtol=0, atol=9.81 * sim.dt)


@pytest.mark.parametrize("body", [1, 3], ids=["grain", "disk"])
def test_body_load_impulse_gives_a_times_duration(body):
    """A uniform acceleration a on every node over [start, end): Δv = a (end - start)
    exactly (steps straddling an end get the overlapping fraction); with nothing else
    acting the work of the load is the kinetic energy ½ M (aT)²."""
    s, _ = three_grains_and_disk()
    sim = s.build({"gravity": False})
    a, start, T = (1.0e3, -2.0e3), 1.234e-4, 1.0e-3  # the study's 1 ms launch impulse
    sim.add_body_load(body, a, start, start + T)
    sim.run_until(start + T + 20 * sim.dt)
    nodes = sim.body_nodes(body)
    v = sim.velocities
    np.testing.assert_allclose(v[nodes], np.broadcast_to(np.multiply(a, T), (len(nodes), 2)), rtol=1e-9)
    others = np.setdiff1d(np.arange(sim.n_nodes), nodes)
    np.testing.assert_allclose(v[others], 0.0, atol=1e-9 * np.hypot(*a) * T)  # rounding stresses only
    mass = sim.body_properties(body)[0]
    e = sim.energies
    expected = 0.5 * mass * (a[0] ** 2 + a[1] ** 2) * T * T
    assert e["external_work"] == pytest.approx(expected, rel=1e-9)
    assert e["kinetic"] == pytest.approx(expected, rel=1e-9)


def test_constraint_prescribes_the_node_velocity():
    sim = cs.one_grain().build()
    sim.add_constraint(0, True, True, velocity=(0.01, 0.0))
    sim.add_constraint(1, False, True)  # y held, x free
    sim.step(2000)
    v, x, x0 = sim.velocities, sim.positions, sim.reference_positions
    np.testing.assert_array_equal(v[0], [0.01, 0.0])
    assert x[0] == pytest.approx([x0[0, 0] + 0.01 * sim.time, x0[0, 1]], rel=1e-9)
    assert v[1, 1] == 0.0 and x[1, 1] == x0[1, 1]


def test_set_body_velocity_is_a_rigid_motion_and_spin_is_kept():
    """v_a = v + ω ẑ × (x_a - c). With gravity off and nothing touching: momentum M v
    and angular momentum ω Σ m_a |r_a|² (lumped masses) stay; a rotation stores no strain
    energy beyond the centrifugal stretch, ε ~ ρ ω² L² / E."""
    sim = cs.one_grain().build({"gravity": False})
    vel, omega = (0.2, -0.1), 100.0
    sim.set_body_velocity(0, vel, omega)
    x, m = sim.positions, sim.node_masses
    c = (m[:, None] * x).sum(0) / m.sum()
    r = x - c
    expected = np.array(vel) + omega * np.column_stack([-r[:, 1], r[:, 0]])
    np.testing.assert_allclose(sim.velocities, expected, rtol=1e-14, atol=1e-15)
    i_lumped = np.sum(m * np.sum(r * r, 1))
    v_body, w_body = sim.body_motion(0)
    assert v_body == pytest.approx(vel, rel=1e-12) and w_body == pytest.approx(omega, rel=1e-12)

    def momenta(sim):
        x, v = sim.positions, sim.velocities
        c = (m[:, None] * x).sum(0) / m.sum()
        r = x - c
        return (m[:, None] * v).sum(0), np.sum(m * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]))

    sim.step(2000)
    p, ang = momenta(sim)
    assert p == pytest.approx(m.sum() * np.array(vel), rel=1e-12)
    assert ang == pytest.approx(omega * i_lumped, rel=1e-6)
    e = sim.energies
    assert e["kinetic"] == pytest.approx(0.5 * m.sum() * np.dot(vel, vel) + 0.5 * i_lumped * omega**2, rel=1e-6)
    assert e["strain"] < 10 * RHO * omega**2 * L**2 / E * e["kinetic"]


def test_set_positions_and_velocities_round_trip():
    sim = cs.one_grain().build({"gravity": False})
    x = sim.positions + [0.001, 0.002]
    v = np.full((3, 2), 0.5)
    sim.set_positions(x)
    sim.set_velocities(v)
    np.testing.assert_array_equal(sim.positions, x)
    np.testing.assert_array_equal(sim.velocities, v)
    sim.step(100)
    # Uniform velocity, no forces: x(t) = x + v t.
    np.testing.assert_allclose(sim.positions, x + v * sim.time, rtol=1e-12)


# ----- stepping ------------------------------------------------------------------


def test_progress_callback_gets_step_time_dt():
    sim = cs.one_grain().build()
    calls = []
    sim.step(250, progress=lambda *a: calls.append(a), every=100)
    assert [c[0] for c in calls] == [100, 200, 250]
    step, time, dt = calls[-1]
    assert isinstance(step, int) and isinstance(time, float) and isinstance(dt, float)
    assert (step, time, dt) == (sim.step_count, sim.time, sim.dt)
    sim.step(10)  # no callback
    assert sim.step_count == 260


def test_exception_in_progress_callback_stops_at_the_chunk():
    sim = cs.one_grain().build()

    def progress(step, t, dt):
        if step >= 200:
            raise LookupError("stop here")

    with pytest.raises(LookupError, match="stop here"):
        sim.step(1000, progress=progress, every=100)
    assert sim.step_count == 200
    sim.step(5)  # still usable
    assert sim.step_count == 205


def test_run_until_ends_at_or_just_past_t():
    sim = cs.one_grain().build()
    calls = []
    t = 1.0e-4
    sim.run_until(t, progress=lambda *a: calls.append(a), every=37)
    assert t <= sim.time < t + sim.dt * (1 + 1e-9)
    assert calls[-1][0] == sim.step_count
    n = sim.step_count
    sim.run_until(0.5 * t)  # already past: nothing to do
    assert sim.step_count == n
