//! Disk grains against theory: weight carried, momentum and restitution of a
//! collision, angular momentum with friction, rolling without slip on an incline.

mod common;

use common::*;
use dfem_core::prelude::*;

/// The study's Appendix I grain: 2.394 mm across.
const R: f64 = 1.197e-3;

fn config(gravity: bool) -> Config {
    let mut c = Config::default();
    c.effects.gravity = gravity;
    c
}

fn mass(sim: &Simulation, b: usize) -> f64 {
    sim.model().bodies[b].mass
}

#[test]
fn a_disk_grain_has_a_disks_mass_and_inertia() {
    let mut s = SceneBuilder::new();
    let d = s.disk_grain(Vec2::new(0.01, 0.02), R);
    let sim = s.build(config(false));
    let b = &sim.model().bodies[d];
    let m = grain_material().density * std::f64::consts::PI * R * R;
    assert!((b.mass - m).abs() < 1e-12 * m, "mass {} vs {m}", b.mass);
    assert!((b.inertia - 0.5 * m * R * R).abs() < 1e-12 * b.inertia);
    assert!((b.centroid0 - Vec2::new(0.01, 0.02)).norm() < 1e-15);
}

#[test]
fn a_disk_grain_must_be_rigid() {
    let mut s = SceneBuilder::new();
    s.disk_grain(Vec2::zeros(), R);
    s.desc.bodies[0].rigid = false;
    let err = Model::new(&s.desc, &config(false)).unwrap_err().to_string();
    assert!(err.contains("disk_radius[0]") && err.contains("rigid"), "{err}");
    let mut s = SceneBuilder::new();
    let d = s.disk_grain(Vec2::zeros(), R);
    let mut sim = s.build(config(false));
    let err = sim.set_rigid(&[d], false).unwrap_err().to_string();
    assert!(err.contains("disk grain"), "{err}");
}

#[test]
fn a_disk_on_a_disk_on_the_floor_carries_its_weight() {
    let mut s = SceneBuilder::new();
    let low = s.disk_grain(Vec2::new(0.0, R), R);
    let top = s.disk_grain(Vec2::new(0.0, 3.0 * R + 1e-6), R);
    s.interaction(0.5, 0.5);
    let mut sim = s.build(config(true));
    sim.add_obstacle(floor(0.0)).unwrap();
    sim.run_until(0.05).unwrap();
    let g = 9.81;
    let w_top = mass(&sim, top) * g;
    let w = w_top + mass(&sim, low) * g;
    let (f_top, with_bodies, _) = sim.body_contact_force(top);
    assert_eq!(with_bodies, 1);
    assert!((f_top.y - w_top).abs() < 0.01 * w_top, "the lower disk pushes {} N, the upper weighs {w_top} N", f_top.y);
    let floor = -sim.reactions()[0].y;
    assert!((floor - w).abs() < 0.01 * w, "floor reaction {floor} N, weight {w} N");
    let (v, _) = sim.body_motion(top);
    assert!(v.norm() < 1e-4, "top disk still moving at {v}");
}

#[test]
fn two_disks_collide_with_the_set_restitution_and_keep_momentum() {
    for e in [0.2, 0.5, 0.9] {
        let mut s = SceneBuilder::new();
        let a = s.disk_grain(Vec2::new(-R - 1e-5, 0.0), R);
        let b = s.disk_grain(Vec2::new(R + 1e-5, 0.0), 0.7 * R);
        s.interaction(0.0, e);
        let mut sim = s.build(config(false));
        let (ma, mb) = (mass(&sim, a), mass(&sim, b));
        sim.set_body_velocity(a, Vec2::new(1.0, 0.0), 0.0).unwrap();
        sim.set_body_velocity(b, Vec2::new(-1.0, 0.0), 0.0).unwrap();
        let p0 = ma * sim.body_motion(a).0 + mb * sim.body_motion(b).0;
        let mut touched = false;
        for _ in 0..100_000 {
            sim.step(1).unwrap();
            touched |= sim.stats().contact_points > 0;
            if touched && sim.stats().contact_points == 0 {
                break;
            }
        }
        assert!(touched);
        let (va, vb) = (sim.body_motion(a).0, sim.body_motion(b).0);
        let p = ma * va + mb * vb;
        assert!((p - p0).norm() < 1e-12 * ma, "e {e}: momentum {p} from {p0}");
        let got = (vb.x - va.x) / 2.0;
        let tol = if e < 0.3 { 0.10 } else { 0.05 };
        assert!((got - e).abs() < tol * e, "e {e}: rebound ratio {got}");
    }
}

#[test]
fn an_oblique_frictional_collision_keeps_angular_momentum() {
    let mut s = SceneBuilder::new();
    let a = s.disk_grain(Vec2::new(-R - 1e-5, 0.4 * R), R);
    let b = s.disk_grain(Vec2::new(R + 1e-5, -0.4 * R), R);
    // A triangle grain in the way as well: circle against polygon.
    let g = s.grain(right_triangle(Vec2::new(-1.5e-3, -4.0e-3), 3e-3, 0.3), false);
    s.interaction(0.84, 0.5);
    let mut sim = s.build(config(false));
    sim.set_body_velocity(a, Vec2::new(2.0, -0.3), 50.0).unwrap();
    sim.set_body_velocity(b, Vec2::new(-2.0, 0.0), -80.0).unwrap();
    sim.set_body_velocity(g, Vec2::new(0.0, 1.0), 0.0).unwrap();
    // A disk's own spin is its inertia's (its lumped nodes sit on the rim); the
    // deformable grain's is its nodes'.
    let l = |sim: &Simulation| {
        let m = sim.model();
        let (x, v) = (sim.positions(), sim.velocities());
        (0..m.bodies.len())
            .map(|k| {
                let body = &m.bodies[k];
                if body.radius > 0.0 {
                    let (u, w) = sim.body_motion(k);
                    let c = sim.body_centroid(k);
                    body.mass * (c.x * u.y - c.y * u.x) + body.inertia * w
                } else {
                    m.body_nodes(k).iter().map(|&n| m.mass[n as usize] * (x[n as usize].x * v[n as usize].y - x[n as usize].y * v[n as usize].x)).sum()
                }
            })
            .sum::<f64>()
    };
    let (l0, scale) = (l(&sim), mass(&sim, a) * 2.0 * R * 2.0);
    let mut contacts = 0;
    for _ in 0..20_000 {
        sim.step(1).unwrap();
        contacts += sim.stats().contact_points;
    }
    assert!(contacts > 0, "nothing touched");
    let dl = (l(&sim) - l0).abs();
    assert!(dl < 1e-10 * scale, "angular momentum changed by {dl:e} (scale {scale:e})");
}

#[test]
fn a_disk_rolls_down_an_incline_without_slipping() {
    // tan(theta) = 0.5 < 3 mu = 2.52: rolling without slip, a = (2/3) g sin(theta).
    let theta: f64 = 0.5f64.atan();
    let n = Vec2::new(-theta.sin(), theta.cos());
    let mut s = SceneBuilder::new();
    let d = s.disk_grain(n * (R - 1e-7), R);
    s.interaction(0.84, 0.5);
    let mut sim = s.build(config(true));
    sim.add_obstacle(Obstacle::half_plane("incline", Vec2::zeros(), n).unwrap()).unwrap();
    sim.run_until(0.01).unwrap();
    let down = Vec2::new(-theta.cos(), -theta.sin());
    let (v0, t0) = (sim.body_motion(d).0.dot(&down), sim.time());
    sim.run_until(0.05).unwrap();
    let (v1, w1, t1) = (sim.body_motion(d).0.dot(&down), sim.body_motion(d).1, sim.time());
    let a = (v1 - v0) / (t1 - t0);
    let want = 2.0 / 3.0 * 9.81 * theta.sin();
    assert!((a - want).abs() < 0.01 * want, "a = {a} m/s², rolling without slip gives {want}");
    // Rolling: the contact point at rest, v = -omega r (down-slope is -x, spin positive).
    let slip = v1 - w1 * R;
    assert!(slip.abs() < 0.01 * v1.abs(), "slip {slip} m/s at v {v1} m/s, omega r {}", w1 * R);
}

/// Disk grains of three sizes, triangle grains and the deformable quad projectile (its
/// boundary segments against circles) over a bin, undamped and frictionless, at `dt_safety`.
fn undamped_heap(dt_safety: f64) -> Simulation {
    let mut s = SceneBuilder::new();
    for j in 0..4 {
        for i in 0..6 {
            let c = Vec2::new(5.0e-3 + i as f64 * 4.5e-3 + (j % 2) as f64 * 1.2e-3, 4.0e-3 + j as f64 * 4.5e-3);
            if (i + j) % 3 == 2 {
                s.grain(right_triangle(c - Vec2::new(1e-3, 1e-3), 2.5e-3, 0.7 * (i + 2 * j) as f64), false);
            } else {
                s.disk_grain(c, R * (0.8 + 0.2 * ((i * 7 + j) % 3) as f64));
            }
        }
    }
    s.disk(Vec2::new(1.7e-2, 2.8e-2), 4.0e-3, 0, false);
    s.interaction(0.0, 0.5);
    let mut cfg = config(true);
    cfg.effects = elastic_effects(true);
    cfg.hourglass_damping = 0.0;
    cfg.dt_safety = dt_safety;
    let mut sim = s.build(cfg);
    for o in bin(0.0, 3.4e-2) {
        sim.add_obstacle(o).unwrap();
    }
    sim
}

#[test]
fn an_undamped_frictionless_heap_of_disks_keeps_its_energy() {
    let errors: Vec<f64> = [0.9, 0.45, 0.225]
        .iter()
        .map(|&safety| {
            let mut sim = undamped_heap(safety);
            let e = worst_relative_balance(&mut sim, 0.02, 20);
            assert!(sim.stats().max_depth_run > 0.0, "nothing touched");
            e
        })
        .collect();
    // The hard cases' limit (1 %) at the coarsest step, and an error of the scheme: it falls
    // with the step, to at most half over two halvings (onsets err by O(dt)).
    eprintln!("balance error / peak kinetic at dt_safety 0.9, 0.45, 0.225: {errors:?}");
    assert!(errors[0] < 0.01 && errors[1] < errors[0] && errors[2] < 0.5 * errors[0], "balance error / peak kinetic at dt_safety 0.9, 0.45, 0.225: {errors:?}");
}

#[test]
fn disks_placed_one_on_another_stop_the_run_by_name() {
    let mut s = SceneBuilder::new();
    s.disk_grain(Vec2::zeros(), R);
    s.disk_grain(Vec2::zeros(), R);
    let mut sim = s.build(config(false));
    let err = sim.step(1).unwrap_err();
    assert_eq!(err.kind, FailureKind::DeepPenetration, "{err}");
}

#[test]
fn a_fast_projectile_into_disk_grains_stays_bounded() {
    // The deformable projectile at 10 m/s into three layers of disks on the floor, default
    // damping and friction, held to the hard cases' limits: no failure, balance within 1 %,
    // overlaps within 5 % of a grain's size (a tenth of its radius), nothing through the floor,
    // and the projectile stopped by the layers.
    let mut s = SceneBuilder::new();
    let n = 14;
    for j in 0..3 {
        for i in 0..n {
            let x = 1.3 * R + 2.05 * R * i as f64 + if j % 2 == 1 { R } else { 0.0 };
            s.disk_grain(Vec2::new(x, 1.01 * R + 1.8 * R * j as f64), R);
        }
    }
    let p = s.disk(Vec2::new(15.0 * R, 8.0 * R + 4.0e-3 + 1e-5), 4.0e-3, 0, false);
    s.interaction(0.84, 0.5);
    let mut sim = s.build(config(false));
    for o in bin(0.0, 2.05 * R * n as f64 + 2.0 * R) {
        sim.add_obstacle(o).unwrap();
    }
    sim.set_body_velocity(p, Vec2::new(0.0, -10.0), 0.0).unwrap();
    let mut worst = 0.0f64;
    for _ in 0..40 {
        sim.run_until(sim.time() + 1e-4).unwrap();
        worst = worst.max(sim.energies().balance_relative.abs());
    }
    let lowest = (0..sim.model().bodies.len() - 1).map(|b| sim.body_centroid(b).y).fold(f64::INFINITY, f64::min);
    assert!(sim.body_motion(p).0.y > -5.0, "the projectile was not slowed");
    assert!(lowest > 0.5 * R, "a disk's centre at {lowest} m, radius {R} m: through the floor");
    assert!(sim.stats().max_depth_fraction_run < 0.1, "deepest overlap {} of a radius", sim.stats().max_depth_fraction_run);
    assert!(worst < 0.01, "balance error {worst}");
}
