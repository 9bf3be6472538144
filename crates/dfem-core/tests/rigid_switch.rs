//! Switching bodies between rigid and deformable during a run (`Simulation::set_rigid`):
//! motion continuous, strain dropped, checkpoints carry the rigid set.

mod common;

use common::*;
use dfem_core::prelude::*;

fn momentum(sim: &Simulation) -> Vec2 {
    let m = sim.model();
    sim.velocities().iter().zip(&m.mass).map(|(v, &mass)| mass * v).sum()
}

fn kinetic(sim: &Simulation) -> f64 {
    let m = sim.model();
    sim.velocities().iter().zip(&m.mass).map(|(v, &mass)| 0.5 * mass * v.norm_squared()).sum()
}

fn edges(sim: &Simulation, body: usize) -> [f64; 3] {
    let b = sim.model().body_nodes(body);
    let x = sim.positions();
    let p = [x[b[0] as usize], x[b[1] as usize], x[b[2] as usize]];
    [(p[1] - p[0]).norm(), (p[2] - p[1]).norm(), (p[0] - p[2]).norm()]
}

/// One grain spinning in free flight, no gravity: deformable, then rigid, then deformable.
fn spinning_grain() -> Simulation {
    let mut s = SceneBuilder::new();
    s.grain(right_triangle(Vec2::new(0.0, 0.0), 3e-3, 0.3), false);
    let cfg = Config { effects: elastic_effects(false), hourglass_damping: 0.0, ..Config::default() };
    let mut sim = s.build(cfg);
    sim.set_body_velocity(0, Vec2::new(1.0, 0.5), 40.0).unwrap();
    sim
}

#[test]
fn free_flight_is_continuous_across_switches() {
    let mut sim = spinning_grain();
    sim.step(200).unwrap();
    let (p0, l0, k0) = (momentum(&sim), angular_momentum(&sim), kinetic(&sim));
    let reference = [3e-3, 3e-3 * 2f64.sqrt(), 3e-3];
    for rigid in [true, false, true, false] {
        let before = sim.positions().to_vec();
        sim.set_rigid(&[0], rigid).unwrap();
        assert_eq!(sim.rigid_flags(), vec![rigid]);
        // The switch moves a node by its elastic stretch only: spinning at 40 rad/s the
        // grain is stretched by about rho w^2 r^2 / E = 2.4e-9, 5e-12 m.
        let jump = sim.positions().iter().zip(&before).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(jump < 2e-11, "switch to rigid = {rigid} moved a node by {jump:e} m");
        sim.step(300).unwrap();
        let (p, l, k) = (momentum(&sim), angular_momentum(&sim), kinetic(&sim));
        assert!((p - p0).norm() < 1e-12 * p0.norm(), "momentum {p:?} vs {p0:?} after rigid = {rigid}");
        assert!((l - l0).abs() < 1e-9 * l0.abs(), "angular momentum {l:e} vs {l0:e} after rigid = {rigid}");
        assert!((k - k0).abs() < 1e-9 * k0, "kinetic energy {k:e} vs {k0:e} after rigid = {rigid}");
        // Rigid: the reference shape to round-off; deformable: stretched by the spin only.
        let (e, tol) = (edges(&sim, 0), if rigid { 1e-17 } else { 2e-11 });
        for j in 0..3 {
            assert!((e[j] - reference[j]).abs() < tol, "edge {j}: {:e} vs {:e}", e[j], reference[j]);
        }
    }
}

#[test]
fn a_strained_grain_made_rigid_takes_its_reference_shape() {
    let mut sim = spinning_grain();
    let m = sim.model().clone();
    let c = sim.body_centroid(0);
    // Squeezed by 1 % about its centroid, then rotated by 0.7 rad.
    let (co, si) = (0.7f64.cos(), 0.7f64.sin());
    let x: Vec<Vec2> = m.x0.iter().map(|p| {
        let r = 0.99 * (p - c);
        c + Vec2::new(co * r.x - si * r.y, si * r.x + co * r.y)
    }).collect();
    sim.set_positions(&x).unwrap();
    sim.set_rigid(&[0], true).unwrap();
    let e = edges(&sim, 0);
    let e0 = [3e-3, 3e-3 * 2f64.sqrt(), 3e-3];
    for j in 0..3 {
        assert!((e[j] - e0[j]).abs() < 1e-15, "edge {j} = {:e}, reference {:e}", e[j], e0[j]);
    }
    // Same centroid, and the rotation that maps the reference onto the squeezed shape.
    assert!((sim.body_centroid(0) - c).norm() < 1e-15);
    let angle = sim.rigid_states()[0].angle;
    assert!((angle - 0.7).abs() < 1e-12, "fitted angle {angle}");
}

#[test]
fn a_grain_resting_rigid_stays_at_rest_once_deformable() {
    let mut s = SceneBuilder::new();
    s.grain(right_triangle(Vec2::new(0.0, 1e-6), 3e-3, 0.0), true);
    s.interaction(0.84, 0.5);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    // Settle as a rigid body (the triangle lies on its leg).
    sim.run_until(0.05).unwrap();
    assert!(sim.stable_step().element.is_infinite());
    sim.set_rigid(&[0], false).unwrap();
    // The element limit is back in the stable step.
    let element = sim.stable_step().element;
    assert!(element > 1e-7 && element < 2e-6, "element limit {element:e} s");
    let c0 = sim.body_centroid(0);
    sim.run_until(0.07).unwrap();
    let moved = (sim.body_centroid(0) - c0).norm();
    // Under its weight a 3 mm grain compresses by ~1e-10 m (elastic and penalty).
    assert!(moved < 1e-8, "the grain moved {moved:e} m after the switch");
    let speed = common::body_velocity(&sim, 0).norm();
    assert!(speed < 1e-5, "grain speed {speed:e} m/s after the switch");
}

#[test]
fn a_checkpoint_carries_the_rigid_set() {
    let build = || {
        let mut s = SceneBuilder::new();
        let (x0, x1) = lattice_of_grains(&mut s, 4, 3, 0.001, 4.5e-3);
        s.interaction(0.84, 0.5);
        let mut sim = s.build(Config::default());
        for o in bin(x0, x1) {
            sim.add_obstacle(o).unwrap();
        }
        sim
    };
    let mut a = build();
    a.step(300).unwrap();
    a.set_rigid(&[0, 2, 5, 7, 11], true).unwrap();
    a.step(300).unwrap();
    let saved = a.save_state();
    let mut b = build();
    b.load_state(&saved, false).unwrap();
    assert_eq!(b.rigid_flags(), a.rigid_flags());
    assert_eq!(b.dt(), a.dt());
    a.step(500).unwrap();
    b.step(500).unwrap();
    assert_eq!(a.positions(), b.positions(), "the resumed run differs from the uninterrupted one");
    // And back: a state with no rigid grains makes them deformable again.
    let mut c = build();
    c.step(10).unwrap();
    let plain = c.save_state();
    a.load_state(&plain, false).unwrap();
    assert!(a.rigid_flags().iter().all(|r| !r));
}

#[test]
fn bad_switches_are_refused_by_name() {
    let mut sim = spinning_grain();
    let e = sim.set_rigid(&[3], true).unwrap_err();
    assert!(e.message.contains("rigid body index 3: must be in [0, 1)"), "{}", e.message);
    sim.add_constraint(NodeConstraint { node: 1, fix_x: true, fix_y: false, velocity: Vec2::zeros() }).unwrap();
    let e = sim.set_rigid(&[0], true).unwrap_err();
    assert!(e.message.contains("node 1 has a prescribed velocity"), "{}", e.message);
    assert_eq!(sim.rigid_flags(), vec![false]);
}
