//! Resource guards: a step below the floor (or zero) is refused with its name, the
//! engine's memory grows linearly with the bed, and
//! the in-memory energy history stays within its limit on any run length.
mod common;
use common::*;
use dfem_core::prelude::*;

/// A right-triangle grain of leg `leg` (m) with Young's modulus `e` (Pa), as a model.
fn one_grain(leg: f64, e: f64, config: &Config) -> Result<Simulation, InputError> {
    let mut s = SceneBuilder::new();
    s.desc.materials[0].youngs_modulus = e;
    s.grain(right_triangle(Vec2::new(0.0, 0.0), leg, 0.0), false);
    let model = Model::new(&s.desc, config)?;
    Simulation::new(model, config.clone())
}

#[test]
fn a_step_below_the_floor_is_refused_with_its_name() {
    // The element limit scales with the grain's size over its wave speed: 3 mm gives
    // about 1e-6 s, so a 1 nm grain (3 million times smaller) is below 1e-12 s, and a
    // modulus of 1e300 Pa (the wave 1e145 times faster) leaves a step of zero or nearly.
    let cfg = Config::default();
    assert!(one_grain(3e-3, 7e9, &cfg).is_ok());
    assert!(one_grain(1e-6, 7e9, &cfg).is_ok(), "a micron grain steps at about 3e-10 s");
    for (leg, e) in [(1e-9, 7e9), (3e-3, 1e300)] {
        let err = one_grain(leg, e, &cfg).err().unwrap_or_else(|| panic!("leg {leg} m, E {e} Pa: accepted"));
        let m = &err.message;
        assert!(m.starts_with("time_step_collapse") && m.contains("config.dt_min = 1.0e-12 s") && m.contains("element limit"), "{m}");
        if leg < 1e-6 {
            assert!(m.contains("set by element 0 (body 0)"), "{m}");
        }
    }
    // The floor is a knob: lowered, the nanometre grain is accepted.
    let low = Config { dt_min: 1e-15, ..Config::default() };
    assert!(one_grain(1e-9, 7e9, &low).is_ok());
    // A zero or negative floor, and a fixed step below the floor, are refused by name.
    for bad in [0.0, -1.0, f64::NAN] {
        let c = Config { dt_min: bad, ..Config::default() };
        assert!(c.validate().unwrap_err().message.contains("config.dt_min"), "dt_min = {bad}");
    }
    let c = Config { dt_fixed: Some(1e-13), ..Config::default() };
    let m = c.validate().unwrap_err().message;
    assert!(m.contains("config.dt = 1e-13") && m.contains("config.dt_min"), "{m}");
}

#[test]
fn the_energy_history_is_thinned_to_its_limit_and_spans_the_run() {
    let cfg = Config { history_limit: 16, ..Config::default() };
    let mut s = SceneBuilder::new();
    s.grain(right_triangle(Vec2::new(0.0, 1e-3), 3e-3, 0.0), false);
    let model = Model::new(&s.desc, &cfg).unwrap();
    let mut sim = Simulation::new(model, cfg).unwrap();
    sim.add_obstacle(floor(0.0)).unwrap();
    let n = 1000;
    sim.step(n).unwrap();
    let h = sim.energy_history();
    // Steps 0..n-1 recorded at a stride s (a power of two) with n / s <= 16: s = 64.
    assert!(h.len() <= 16, "{} records", h.len());
    let stride = sim.history_stride();
    assert!(stride.is_power_of_two() && n.div_ceil(stride) <= 16 && n.div_ceil(stride / 2) > 16, "stride {stride}");
    assert_eq!(h[0].step, 0);
    assert!(h.windows(2).all(|w| w[1].step - w[0].step == stride), "records are evenly spaced");
    assert!(h.last().unwrap().step + stride >= n, "the history reaches the end of the run");
    // Clearing restores the interval; a long run stays bounded.
    sim.clear_energy_history();
    assert_eq!(sim.history_stride(), 1);
    sim.step(5).unwrap();
    assert_eq!(sim.energy_history().len(), 5);
    sim.step(20_000).unwrap();
    assert!(sim.energy_history().len() <= 16);
    assert!(Config { history_limit: 1, ..Config::default() }.validate().unwrap_err().message.contains("config.history_limit"));
}

/// A resting pile of `nx x ny` lattice grains in a bin after `steps` steps, and its
/// grain count.
fn pile(nx: usize, ny: usize, steps: u64) -> (Simulation, usize) {
    let mut s = SceneBuilder::new();
    let (x0, x1) = lattice_of_grains(&mut s, nx, ny, 0.0, 4.3e-3);
    let config = Config::default();
    let mut sim = Simulation::new(Model::new(&s.desc, &config).unwrap(), config).unwrap();
    for o in bin(x0, x1) {
        sim.add_obstacle(o).unwrap();
    }
    sim.step(steps).unwrap();
    (sim, nx * ny)
}

#[test]
fn engine_memory_is_linear_in_the_grains_and_counts_what_it_holds() {
    let (small, n_small) = pile(40, 20, 200);
    let (large, n_large) = pile(80, 40, 200);
    let per_grain = |sim: &Simulation, n: usize| sim.memory().iter().map(|p| p.1).sum::<usize>() as f64 / n as f64;
    let (a, b) = (per_grain(&small, n_small), per_grain(&large, n_large));
    // Four times the grains, the same bytes per grain (walls and buffers of a fixed size
    // aside): nothing grows with the square of the bed.
    assert!((b - a).abs() < 0.1 * a, "bytes per grain: {a:.0} for {n_small} grains, {b:.0} for {n_large}");
    // The Verlet list's part holds at least its pairs, the contact points' at least the points.
    let parts: std::collections::HashMap<_, _> = large.memory().into_iter().collect();
    let pairs = large.stats().pairs;
    // The bottom row and the side columns are near the bin: pairs with its walls.
    assert!(pairs >= 40, "{pairs} pairs");
    assert!(parts["Verlet list"] >= pairs * std::mem::size_of::<dfem_core::contact::Pair>());
    assert!(parts["contact points"] >= large.contacts().count() * std::mem::size_of::<dfem_core::contact::ContactPoint>());
    assert!(parts["node state"] >= large.positions().len() * 4 * std::mem::size_of::<Vec2>());
}
