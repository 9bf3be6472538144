//! Changing the contact penalty during a run (`Simulation::set_penalty_scale`, the soft
//! settling penalty): the step moves as the penalty's inverse square root, the ledger
//! books the stored energy's change, and the contacts keep their overlaps.

mod common;

use common::*;
use dfem_core::prelude::*;

/// 8 x 4 rigid grains poured into a bin under gravity, with friction and damping, and
/// run for 0.15 s: a resting, frictional contact network.
fn rigid_pile() -> Simulation {
    let mut s = SceneBuilder::new();
    let (x0, x1) = lattice_of_grains(&mut s, 8, 4, 0.2e-3, 4.3e-3);
    s.interaction(0.5, 0.5);
    let mut sim = s.build(Config::default());
    for o in bin(x0, x1) {
        sim.add_obstacle(o).unwrap();
    }
    let all: Vec<usize> = (0..sim.model().bodies.len()).collect();
    sim.set_rigid(&all, true).unwrap();
    while sim.time() < 0.15 {
        sim.step(100).unwrap();
    }
    sim
}

#[test]
fn the_step_follows_the_penalty_and_comes_back_exactly() {
    let mut sim = rigid_pile();
    let dt0 = sim.dt();
    sim.set_penalty_scale(0.1).unwrap();
    // Rigid grains: no element limit, so both the contact's stability and its resolution
    // limit scale as 1 / sqrt(k).
    let ratio = sim.dt() / dt0;
    assert!((ratio - 10f64.sqrt()).abs() < 1e-12 * ratio, "step ratio {ratio} for a penalty 10 times softer");
    sim.set_penalty_scale(1.0).unwrap();
    assert_eq!(sim.dt(), dt0, "the step with the penalty restored");
    // Bad input is refused and changes nothing.
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = sim.set_penalty_scale(bad).unwrap_err().to_string();
        assert!(e.contains("penalty_scale") && e.contains("must be finite and > 0"), "{e}");
    }
    assert_eq!(sim.dt(), dt0);
}

/// One grain, rigid or deformable, resting on a leg on a floor tilted by `tilt` (rad, held
/// by friction 0.5) after 20 ms.
fn grain_on_floor(rigid: bool, tilt: f64) -> Simulation {
    let mut s = SceneBuilder::new();
    s.grain(right_triangle(Vec2::new(0.0, 0.0), 3e-3, tilt), rigid);
    s.interaction(0.5, 0.5);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(Obstacle::half_plane("floor", Vec2::zeros(), Vec2::new(-tilt.sin(), tilt.cos())).unwrap()).unwrap();
    while sim.time() < 0.02 {
        sim.step(100).unwrap();
    }
    sim
}

#[test]
fn the_ledger_books_the_penalty_change_and_the_overlaps_follow_the_law() {
    for (rigid, tilt) in [(true, 0.0), (false, 0.0), (true, 0.2), (false, 0.2)] {
        let mut sim = grain_on_floor(rigid, tilt);
        sim.step(1).unwrap();
        let before = sim.energies();
        assert!(before.kinetic < 1e-3 * before.contact_elastic, "rigid = {rigid}, tilt {tilt}: the grain is not at rest ({:e} J moving)", before.kinetic);
        let depth_before = sim.stats().max_depth;
        sim.set_penalty_scale(0.1).unwrap();
        sim.step(1).unwrap();
        let after = sim.energies();
        // At the kept overlaps the stored energy drops to a tenth; unbooked, the balance
        // would move by all of that drop. The step's trapezoid across the change (old forces
        // at its start, new at its end) adds nothing measurable for a grain at rest.
        let jump = before.contact_elastic - after.contact_elastic;
        assert!((jump / before.contact_elastic - 0.9).abs() < 0.02, "rigid = {rigid}, tilt {tilt}: stored energy {:e} -> {:e} J", before.contact_elastic, after.contact_elastic);
        let moved = (after.balance_error - before.balance_error).abs();
        assert!(moved < 1e-3 * jump, "rigid = {rigid}, tilt {tilt}: the balance moved by {moved:e} J at a change of {jump:e} J in the contacts");
        // On the slope the friction springs hold the grain and share the drop: the friction
        // dissipation stays where it was (without the springs' booking the balance moves by
        // 8 % of the drop here).
        let friction_moved = (after.friction_dissipation - before.friction_dissipation).abs();
        assert!(friction_moved < 1e-3 * jump, "rigid = {rigid}, tilt {tilt}: friction dissipation moved by {friction_moved:e} J");
        // At rest again under the soft law, the contacts carry the same weight at 10 times
        // the depth, and the balance has held.
        while sim.time() < 0.04 {
            sim.step(100).unwrap();
        }
        let r = sim.stats().max_depth / depth_before;
        assert!((r - 10.0).abs() < 0.5, "rigid = {rigid}, tilt {tilt}: deepest overlap {r:.3} times deeper under a 10 times softer law");
        let e = sim.energies();
        assert!((e.balance_error - before.balance_error).abs() < 1e-3 * jump, "rigid = {rigid}, tilt {tilt}: balance moved by {:e} J by 40 ms", e.balance_error - before.balance_error);
    }
}
