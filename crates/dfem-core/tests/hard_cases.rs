//! Hard cases: corner-on-corner contact, a point-down grain toppling, a tall stack,
//! a sliver, and impacts from the study's speeds to far beyond them. Each either
//! keeps the physics (momentum, energy, statics) or stops with the named error.
mod common;
use common::*;
use dfem_core::prelude::*;

const L: f64 = 3e-3;

/// Isosceles grain with its apex at `apex` pointing along `dir` (unit), length `L`, half-base `h`.
fn wedge(apex: Vec2, dir: Vec2, h: f64) -> [Vec2; 3] {
    let n = Vec2::new(-dir.y, dir.x);
    let back = apex - L * dir;
    [back - h * n, apex, back + h * n]
}

/// Kinetic energy from the nodal velocities, J.
fn kinetic(sim: &Simulation) -> f64 {
    let m = sim.model();
    sim.velocities().iter().enumerate().map(|(i, v)| 0.5 * m.mass[i] * v.norm_squared()).sum()
}

fn momentum(sim: &Simulation) -> Vec2 {
    let m = sim.model();
    sim.velocities().iter().enumerate().map(|(i, v)| m.mass[i] * v).sum()
}

/// Two wedges meeting apex to apex at 2 m/s, frictionless and undamped, with `offset` (m)
/// and `turn` (rad) between them: (kinetic energy at the start, kinetic + strain energy
/// at the end, J; what of their difference the ledger does not report, J).
fn apex_collision(offset: f64, turn: f64) -> (f64, f64, f64) {
    let mut s = SceneBuilder::new();
    let a = s.grain(wedge(Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 1e-3), false);
    let d = Vec2::new(-turn.cos(), turn.sin());
    let b = s.grain(wedge(Vec2::new(5e-5, offset), d, 1.2e-3), false);
    s.interaction(0.0, 1.0);
    let mut cfg = Config::default();
    cfg.effects = elastic_effects(false);
    let mut sim = s.build(cfg);
    sim.set_body_velocity(a, Vec2::new(1.0, 0.0), 0.0).unwrap();
    sim.set_body_velocity(b, Vec2::new(-1.0, 0.0), 0.0).unwrap();
    let (p0, e0) = (momentum(&sim), kinetic(&sim));
    let (mut touched, mut apart) = (false, false);
    for _ in 0..400 {
        sim.step(50).unwrap_or_else(|e| panic!("offset {offset:e}, turn {turn}: {e}"));
        touched |= sim.stats().max_depth_run > 0.0;
        if touched && sim.stats().contact_points == 0 && sim.stats().pairs == 0 {
            apart = true;
            break;
        }
    }
    assert!(touched, "offset {offset:e}, turn {turn}: the grains never met");
    // Contact forces are equal and opposite: momentum to round-off.
    let dp = (momentum(&sim) - p0).norm();
    let scale = 2600.0 * L * 1e-3 * 1.0; // grain a's mass times its speed
    assert!(dp < 1e-9 * scale, "offset {offset:e}, turn {turn}: momentum changed by {dp:e}");
    // Bounced back or deflected sideways, they end apart, beyond the list's skin.
    assert!(apart, "offset {offset:e}, turn {turn}: still together after {} steps", sim.step_count());
    let e1 = sim.energies().kinetic + sim.energies().strain;
    (e0, e1, (e1 - e0) - sim.energies().balance_error)
}

const OFFSETS: [f64; 5] = [0.0, 1e-12, 1e-7, 1e-5, 3e-4];
const TURNS: [f64; 4] = [0.0, 0.2, 0.785, 1.3];

#[test]
fn corner_on_corner_collisions_keep_momentum_and_energy() {
    // Apex against apex, exactly aligned and with offsets from round-off size to a
    // tenth of the grain, at several relative turns: the manifold's normal is
    // ambiguous there, and switches from step to step.
    for &offset in &OFFSETS {
        for &turn in &TURNS {
            let (e0, e1, unreported) = apex_collision(offset, turn);
            // Frictionless and undamped: kinetic plus strain energy is kept within 1 %
            // (measured 0.6 % at most, 0.04 % aligned). Aligned apexes were the hard part:
            // while clip ends were pushed along the reference face's normal, not along the
            // gradient of their depth, they lost 1.2-1.4 % at any step (see `narrow_phase`).
            // Whatever is not kept, the ledger reports as its balance error.
            assert!((e1 - e0).abs() < 0.01 * e0, "offset {offset:e}, turn {turn}: energy {e0:e} -> {e1:e} J");
            assert!(unreported.abs() < 1e-3 * e0, "offset {offset:e}, turn {turn}: {unreported:e} J not in the balance");
        }
    }
}

#[test]
fn a_grain_dropped_point_down_topples_and_rests_on_an_edge() {
    // Apex down, 0.5 mm above the floor, tilted by 1 degree: a position that can only
    // end lying on a side. Default friction, damping and restitution.
    let mut s = SceneBuilder::new();
    let tilt = 1f64.to_radians();
    let g = s.grain(wedge(Vec2::new(0.0, 5e-4), Vec2::new(tilt.sin(), -tilt.cos()), 1.5e-3), false);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    while sim.time() < 0.4 {
        sim.step(1000).unwrap();
    }
    let (v, w) = sim.body_motion(g);
    assert!(v.norm() < 1e-4 && w.abs() < 0.1, "still moving: v = {v:?}, w = {w}");
    // Two of the three corners on the floor (within the resting overlap, far below a micron).
    let mut heights: Vec<f64> = sim.positions().iter().map(|p| p.y).collect();
    heights.sort_by(f64::total_cmp);
    assert!(heights[0].abs() < 1e-6 && heights[1].abs() < 1e-6, "corner heights {heights:?}");
    assert!(heights[2] > 1e-3, "the third corner must stand up: {heights:?}");
    // At rest the floor carries the weight: 2600 kg/m^3 * area * g.
    let weight = 2600.0 * (L * 1.5e-3) * 9.81;
    let r = sim.reactions()[0];
    assert!((r.y.abs() - weight).abs() < 0.01 * weight && r.x.abs() < 0.01 * weight, "reaction {r:?}, weight {weight}");
}

#[test]
fn a_tall_stack_stands_and_its_floor_carries_the_weight() {
    // 40 squares of two right triangles (80 grains, 12 cm) in a frictionless channel
    // one square wide, touching with zero overlap.
    let n = 40;
    let mut s = SceneBuilder::new();
    for j in 0..n {
        let y = j as f64 * L;
        s.grain([Vec2::new(0.0, y), Vec2::new(L, y), Vec2::new(0.0, y + L)], false);
        s.grain([Vec2::new(L, y), Vec2::new(L, y + L), Vec2::new(0.0, y + L)], false);
    }
    let mut sim = s.build(Config::default());
    let smooth = Some(Interaction { friction: 0.0, restitution: 0.5 });
    for mut o in bin(0.0, L) {
        o.interaction = smooth;
        sim.add_obstacle(o).unwrap();
    }
    let top0 = sim.positions().iter().map(|p| p.y).fold(f64::MIN, f64::max);
    let mut mean = Vec2::zeros();
    let mut samples = 0;
    while sim.time() < 0.06 {
        sim.step(100).unwrap();
        if sim.time() > 0.05 {
            mean += sim.reactions()[0];
            samples += 1;
        }
    }
    mean /= samples as f64;
    let weight = 2600.0 * (n as f64 * L * L) * 9.81;
    assert!((mean.y.abs() - weight).abs() < 0.01 * weight, "floor carries {} N of {weight} N", mean.y.abs());
    // It compresses (self-weight in confined compression, rho g H^2 / (2 M), plus the
    // contact springs) by well under a micron, and does not drift sideways.
    let x = sim.positions();
    let top = x.iter().map(|p| p.y).fold(f64::MIN, f64::max);
    let drop = top0 - top;
    let m = 7e9 * 0.8 / (1.2 * 0.6);
    let elastic = 2600.0 * 9.81 * (n as f64 * L).powi(2) / (2.0 * m);
    assert!(drop > elastic && drop < 1e-6, "top moved down {drop:e} m (elastic part alone {elastic:e} m)");
    let sway = x.iter().map(|p| p.x).fold(f64::MIN, f64::max) - L;
    assert!(sway < 1e-6, "the stack leans {sway:e} m into the wall");
    // Still: the rms node speed (the grains' undamped shear modes ring at ~1 mm/s peak).
    let rms = (sim.velocities().iter().map(|v| v.norm_squared()).sum::<f64>() / sim.velocities().len() as f64).sqrt();
    assert!(rms < 1e-3, "nodes still move at {rms} m/s rms");
}

#[test]
fn a_sliver_sets_the_step_and_comes_to_rest_under_a_grain() {
    // A 1:30 sliver on the floor, and a normal grain released 0.1 mm above its apex
    // with its centroid over it: it balances, tips, and comes to rest on apex and floor.
    let (base, height) = (L, L / 30.0);
    let mut s = SceneBuilder::new();
    s.grain([Vec2::new(0.0, 0.0), Vec2::new(base, 0.0), Vec2::new(0.5 * base, height)], false);
    s.grain(right_triangle(Vec2::new(0.5 * base - L / 3.0, height + 1e-4), L, 0.0), false);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    // The element estimate is the sliver's own eigenvalue limit (the closed form of
    // `Tri3::stable_time_step`), shortened by the bulk viscosity factor sqrt(1 + b1^2) - b1.
    let c = dfem_core::element::ElasticConstants::from(&grain_material());
    let sliver = [Vec2::new(0.0, 0.0), Vec2::new(base, 0.0), Vec2::new(0.5 * base, height)];
    let expected = dfem_core::element::tri3::Tri3::stable_time_step(&sliver, &c) * ((1.0f64 + 0.06 * 0.06).sqrt() - 0.06);
    let st = sim.stable_step();
    assert_eq!(st.element_index, Some(0));
    assert!((st.element - expected).abs() < 1e-3 * expected, "element estimate {} vs {expected}", st.element);
    let mut worst = 0.0f64;
    while sim.time() < 0.3 {
        sim.step(2000).unwrap();
        worst = worst.max(sim.energies().balance_relative);
    }
    assert!(worst < 0.01, "balance error reached {:.3} %", 100.0 * worst);
    // Both at rest, nothing through the floor, and the floor carries both weights.
    for body in 0..2 {
        let (v, w) = sim.body_motion(body);
        assert!(v.norm() < 1e-3 && w.abs() < 1.0, "body {body} still moves: v = {v:?}, w = {w}");
    }
    let low = sim.positions().iter().map(|p| p.y).fold(f64::MAX, f64::min);
    assert!(low > -1e-6, "a node is {low:e} m below the floor");
    let weight = 2600.0 * (0.5 * base * height + 0.5 * L * L) * 9.81;
    let r = sim.reactions()[0];
    assert!((r.y.abs() - weight).abs() < 0.01 * weight, "floor carries {r:?} N of {weight} N");
}

/// A 12-row tiling of squares split into right triangles (720 grains) in a 0.09 m bin
/// and the 32-quad disk launched at `speed` (m/s), `angle` below the horizontal, from
/// just above the surface at mid-bin.
fn impact(speed: f64, angle_deg: f64, rigid_disk: bool) -> (Simulation, usize) {
    let (cols, rows) = (30, 12);
    let mut s = SceneBuilder::new();
    for j in 0..rows {
        for i in 0..cols {
            let (x, y) = (i as f64 * L, j as f64 * L);
            s.grain([Vec2::new(x, y), Vec2::new(x + L, y), Vec2::new(x, y + L)], false);
            s.grain([Vec2::new(x + L, y), Vec2::new(x + L, y + L), Vec2::new(x, y + L)], false);
        }
    }
    let r = 8.075e-3;
    let a = angle_deg.to_radians();
    let centre = Vec2::new(0.5 * cols as f64 * L - 1.5 * r * a.cos(), rows as f64 * L + r + 0.5 * r * a.sin());
    let disk = s.disk(centre, r, 0, rigid_disk);
    let mut sim = s.build(Config::default());
    for o in bin(0.0, cols as f64 * L) {
        sim.add_obstacle(o).unwrap();
    }
    sim.set_body_velocity(disk, Vec2::new(speed * a.cos(), -speed * a.sin()), 0.0).unwrap();
    (sim, disk)
}

#[test]
fn fast_steep_and_grazing_impacts_keep_the_balance() {
    // Beyond the study's 10 m/s, head-on, obliquely and at a graze; 3 ms covers the impact.
    for &(speed, angle) in &[(20.0, 90.0), (20.0, 60.0), (15.0, 90.0), (10.0, 10.0), (5.0, 30.0)] {
        let (mut sim, disk) = impact(speed, angle, false);
        let e0 = kinetic(&sim);
        let mut worst = 0.0f64;
        while sim.time() < 3e-3 {
            sim.step(200).unwrap_or_else(|e| panic!("{speed} m/s at {angle} deg: {e}"));
            worst = worst.max(sim.energies().balance_relative);
        }
        eprintln!("{speed} m/s at {angle} deg: worst balance {:.3} %, deepest overlap {:.3} of an inradius", 100.0 * worst, sim.stats().max_depth_fraction_run);
        assert!(worst < 0.01, "{speed} m/s at {angle} deg: balance error {:.3} %", 100.0 * worst);
        let (v, _) = sim.body_motion(disk);
        assert!(v.norm() < speed, "{speed} m/s at {angle} deg: the disk gained speed ({v:?})");
        assert!(kinetic(&sim) < e0, "{speed} m/s at {angle} deg: kinetic energy grew");
    }
}

#[test]
fn an_impact_too_fast_for_the_contact_stiffness_stops_with_deep_penetration() {
    // At 300 m/s a penalty of 0.1 E lets the disk's corner sink through a grain in a
    // few steps: the run must stop and say so, with everything before readable.
    let (mut sim, _) = impact(300.0, 90.0, true);
    let err = sim.run_until(2e-3).expect_err("a 300 m/s impact must not pass silently");
    assert_eq!(err.kind, FailureKind::DeepPenetration, "{err}");
    let text = err.to_string();
    eprintln!("{text}");
    assert!(text.contains("penalty_scale") && text.contains("element"), "{text}");
    assert!(sim.positions().iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    assert_eq!(sim.step_count(), err.step);
}
