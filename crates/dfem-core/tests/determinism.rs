//! Reproducibility: thread count, checkpoints.
mod common;
use common::*;
use dfem_core::prelude::*;

fn scene(threads: usize) -> Simulation {
    let mut s = SceneBuilder::new();
    let (x0, x1) = lattice_of_grains(&mut s, 20, 10, 0.2e-3, 4.3e-3);
    s.disk(Vec2::new(0.045, 0.07), 8.075e-3, 0, false);
    // Disk grains on the lattice: their forces are spread over their nodes as rigid motions.
    for k in 0..4 {
        s.disk_grain(Vec2::new(0.012 + 0.02 * k as f64, 0.047), 1.2e-3);
    }
    let mut cfg = Config::default();
    cfg.threads = threads;
    let mut sim = s.build(cfg);
    for o in bin(x0, x1) {
        sim.add_obstacle(o).unwrap();
    }
    sim.set_body_velocity(200, Vec2::new(1.0, -3.0), 0.0).unwrap();
    // The lattice falls as a whole at first: the disk grains are thrown at it to meet it.
    for body in 201..205 {
        sim.set_body_velocity(body, Vec2::new(0.0, -3.0), 0.0).unwrap();
    }
    // Strong gravity packs the lattice within the short run.
    sim.set_gravity(Schedule::constant(Vec2::new(0.0, -2000.0)));
    sim
}

#[test]
fn one_two_and_three_threads_give_bitwise_identical_runs() {
    // Three threads: chunk counts that do not split evenly between the threads; seven:
    // more blocks of the scatter than chunks of pairs, some of them touching no point.
    let mut a = scene(1);
    a.step(6000).unwrap();
    assert!(a.stats().contact_points > 20, "the test must exercise contacts: {:?} t={}", a.stats(), a.time());
    // The disk grains must have met the lattice (their contact forces spread over their
    // nodes): untouched they would move at 3 m/s + g t by now (the lattice itself still falls).
    let free = 3.0 + 2000.0 * a.time();
    for body in 201..205 {
        let v = body_velocity(&a, body).norm();
        assert!(v < free - 1.0, "disk grain {body} at {v} m/s: never touched (untouched {free} m/s)");
    }
    for threads in [2, 3, 7] {
        let mut b = scene(threads);
        b.step(6000).unwrap();
        assert_eq!(a.positions(), b.positions(), "{threads} threads");
        assert_eq!(a.velocities(), b.velocities(), "{threads} threads");
        assert_eq!(a.energies(), b.energies(), "{threads} threads");
    }
}

#[test]
fn checkpoint_restore_continues_bit_for_bit() {
    let mut a = scene(2);
    a.step(1500).unwrap();
    let saved = a.save_state();
    a.step(1500).unwrap();
    let mut b = scene(1);
    b.load_state(&saved, false).unwrap();
    b.step(1500).unwrap();
    assert_eq!(a.positions(), b.positions());
    assert_eq!(a.velocities(), b.velocities());
    assert_eq!(a.energies(), b.energies());
    // A truncated or foreign state is refused with a message.
    assert!(b.load_state(&saved[..saved.len() - 3], false).unwrap_err().message.contains("truncated"));
    let mut other = SceneBuilder::new();
    other.grain(right_triangle(Vec2::zeros(), 3e-3, 0.0), false);
    let mut c = other.build(Config::default());
    assert!(c.load_state(&saved, false).is_err());
}
