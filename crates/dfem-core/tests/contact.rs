//! Contact tests: restitution, friction thresholds and sliding, energy
//! conservation of elastic collisions, and the two narrow phases agreeing.
mod common;
use common::*;
use dfem_core::contact::Polygon;
use dfem_core::contact::narrow_phase::polygon_polygon;
use dfem_core::contact::parry_manifold::polygon_polygon_parry;
use dfem_core::prelude::*;

/// Drops a grain flat on the floor at `speed` (no gravity) and returns the
/// normal rebound ratio once the contact has ended.
fn rebound(restitution: f64, speed: f64, rigid: bool, penalty_scale: f64, contact_resolution: f64) -> f64 {
    let mut s = SceneBuilder::new();
    // Landing on the hypotenuse: the two contact points are symmetric about the centroid.
    let g = s.grain(right_triangle(Vec2::new(1e-3, 2.2e-3), 3e-3, -0.75 * std::f64::consts::PI), rigid);
    s.interaction(0.5, restitution);
    let mut cfg = Config::default();
    cfg.effects.gravity = false;
    cfg.penalty_scale = penalty_scale;
    cfg.contact_resolution = contact_resolution;
    let mut sim = s.build(cfg);
    sim.add_obstacle(floor(0.0)).unwrap();
    sim.set_body_velocity(g, Vec2::new(0.0, -speed), 0.0).unwrap();
    let mut touched = false;
    for _ in 0..100_000 {
        sim.step(1).unwrap();
        let n = sim.stats().contact_points;
        touched |= n > 0;
        if touched && n == 0 {
            sim.step(50).unwrap();
            return body_velocity(&sim, g).y / speed;
        }
    }
    panic!("the grain never left the floor");
}

/// The dashpot is chosen so that a spring-dashpot contact that never pulls
/// rebounds with the target e (closed form in `law`). That holds for a grain
/// that is rigid on the contact's time scale: a rigid grain, or a deformable
/// one under a contact much softer than itself (penalty 0.1). With the default
/// penalty (0.1 E) the grain's own compliance raises e=0.2 to about 0.22-0.24:
/// measured, and shown in the benchmarks, not asserted here. The contact is
/// resolved in 40 steps so that the onset phase (where in a step the contact
/// begins) scatters e by under 2 %.
#[test]
fn grain_rebounds_with_the_target_restitution() {
    let mut bad = vec![];
    for (rigid, penalty) in [(true, 1.0), (false, 0.1)] {
        for e in [0.2, 0.5, 0.9] {
            for speed in [0.1, 2.0] {
                let got = rebound(e, speed, rigid, penalty, 40.0);
                if (got - e).abs() >= 0.05 * e {
                    bad.push(format!("rigid={rigid}, penalty {penalty}: target e = {e} at {speed} m/s, rebound ratio {got:.4}"));
                }
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// A grain on the floor under gravity tilted by `theta` (an incline), friction `mu`.
/// Returns (down-slope acceleration fitted over the window, the energies at its ends, the distance slid).
fn incline(theta: f64, mu: f64) -> (f64, Energies, Energies, f64) {
    let mut s = SceneBuilder::new();
    let g = s.grain(right_triangle(Vec2::new(1e-3, 0.0), 3e-3, 0.0), false);
    s.interaction(mu, 0.5);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    sim.set_gravity(Schedule::constant(9.81 * Vec2::new(theta.sin(), -theta.cos())));
    // Let the contact transient (the grain settling onto its springs) die out.
    sim.run_until(0.01).unwrap();
    let e0 = sim.energies();
    let (mut ts, mut xs) = (vec![], vec![]);
    let x_start = sim.body_centroid(g).x;
    while sim.time() < 0.05 {
        sim.step(50).unwrap();
        ts.push(sim.time());
        xs.push(sim.body_centroid(g).x);
    }
    let e1 = sim.energies();
    // Least-squares fit x = c0 + c1 t + c2 t^2: the acceleration is 2 c2.
    let n = ts.len() as f64;
    let t0 = ts.iter().sum::<f64>() / n;
    let m = |p: i32, q: i32| ts.iter().zip(&xs).map(|(t, x)| (t - t0).powi(p) * x.powi(q)).sum::<f64>();
    let a = nalgebra::Matrix3::new(n, m(1, 0), m(2, 0), m(1, 0), m(2, 0), m(3, 0), m(2, 0), m(3, 0), m(4, 0));
    let b = nalgebra::Vector3::new(m(0, 1), m(1, 1), m(2, 1));
    let c = a.lu().solve(&b).unwrap();
    (2.0 * c[2], e0, e1, xs.last().unwrap() - x_start)
}

#[test]
fn grain_sticks_below_and_slides_above_the_friction_angle() {
    let mu: f64 = 0.5;
    // tan(20 deg) = 0.36 < mu: sticks.
    let (_, _, _, slid) = incline(20f64.to_radians(), mu);
    assert!(slid.abs() < 1e-7, "stuck grain slid {slid:e} m");
    // tan(35 deg) = 0.70 > mu: a = g (sin - mu cos).
    let theta = 35f64.to_radians();
    let (a, e0, e1, slid) = incline(theta, mu);
    let expected = 9.81 * (theta.sin() - mu * theta.cos());
    assert!((a - expected).abs() < 0.02 * expected, "sliding acceleration {a:.4} m/s², theory {expected:.4}");
    // The friction dissipation equals the mechanical energy lost (kinetic + potential + stored).
    let mech = |e: &Energies| e.kinetic + e.gravity_potential + e.strain + e.contact_elastic;
    let lost = mech(&e0) - mech(&e1) - (e1.contact_damping_dissipation - e0.contact_damping_dissipation)
        - (e1.bulk_viscous_dissipation - e0.bulk_viscous_dissipation);
    let dissipated = e1.friction_dissipation - e0.friction_dissipation;
    assert!((dissipated - lost).abs() < 0.01 * lost, "friction dissipated {dissipated:e} J, mechanical loss {lost:e} J");
    // And it is the Coulomb work mu N s, with N = m g cos(theta) (per metre).
    let m = 2600.0 * 0.5 * 3e-3 * 3e-3;
    let coulomb = mu * m * 9.81 * theta.cos() * slid;
    assert!((dissipated - coulomb).abs() < 0.01 * coulomb, "friction dissipated {dissipated:e} J, mu N s = {coulomb:e} J");
}

#[test]
fn elastic_frictionless_collisions_conserve_energy() {
    let mut s = SceneBuilder::new();
    s.interaction(0.0, 1.0);
    let grains = [
        s.grain(right_triangle(Vec2::new(4e-3, 4e-3), 3e-3, 0.2), false),
        s.grain(right_triangle(Vec2::new(14e-3, 5e-3), 3e-3, 1.9), false),
        s.grain(right_triangle(Vec2::new(9e-3, 14e-3), 3e-3, -0.7), false),
    ];
    let disk = s.disk(Vec2::new(25e-3, 20e-3), 5e-3, 0, false);
    let mut cfg = Config::default();
    cfg.effects = elastic_effects(false);
    cfg.hourglass_damping = 0.0;
    let mut sim = s.build(cfg);
    for w in box_walls(0.0, 40e-3, 0.0, 30e-3) {
        sim.add_obstacle(w).unwrap();
    }
    sim.set_body_velocity(grains[0], Vec2::new(0.8, 0.3), 50.0).unwrap();
    sim.set_body_velocity(grains[1], Vec2::new(-0.5, 0.6), -30.0).unwrap();
    sim.set_body_velocity(grains[2], Vec2::new(0.2, -0.9), 0.0).unwrap();
    sim.set_body_velocity(disk, Vec2::new(-0.6, -0.4), 10.0).unwrap();
    let mut worst = 0.0f64;
    let mut contacts = 0usize;
    for _ in 0..1000 {
        sim.step(100).unwrap();
        worst = worst.max(sim.energies().balance_relative);
        contacts += sim.stats().contact_points;
    }
    assert!(contacts > 0, "nothing collided");
    eprintln!("elastic collisions: worst balance error {:.4} % of the energy scale", 100.0 * worst);
    assert!(worst < 0.005, "energy balance error reached {:.3} % of the largest term", 100.0 * worst);
}

/// A reproducible pseudo-random sequence in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn separating_axis_and_parry_manifolds_agree() {
    let mut r = Lcg(7);
    let (mut both, mut agree) = (0, 0);
    for _ in 0..2000 {
        let a = Polygon::new(&right_triangle(Vec2::zeros(), 3e-3, 6.3 * r.next()));
        let shift = Vec2::new(5e-3 * (r.next() - 0.5), 5e-3 * (r.next() - 0.5));
        let b = Polygon::new(&right_triangle(shift, 3e-3, 6.3 * r.next()));
        let sat = polygon_polygon(&a, &b, 0.0);
        let parry = polygon_polygon_parry(&a, &b);
        // The separating axis's depth along its reference normal: a clip end's own is
        // below the incident edge, `sqrt(stiffness)` times less (see `narrow_phase`).
        let ds = sat.as_slice().iter().map(|p| p.depth * p.stiffness.sqrt()).fold(0.0, f64::max);
        let dp = parry.as_slice().iter().map(|p| p.depth).fold(0.0, f64::max);
        // Overlap (or not) must agree except for grazing cases.
        if !sat.is_empty() != !parry.is_empty() {
            assert!(ds.max(dp) < 1e-9, "one narrow phase sees an overlap of {:e} m, the other none", ds.max(dp));
            continue;
        }
        // Same minimum-penetration normal (from B to A) and depth, read on a point along
        // the reference normal (two clip ends carry none).
        let Some(p) = sat.as_slice().iter().find(|p| p.stiffness == 1.0) else {
            continue;
        };
        both += 1;
        if p.normal.dot(&parry.as_slice()[0].normal) > 1.0 - 1e-9 && (ds - dp).abs() < 1e-9 * 3e-3 {
            agree += 1;
        }
    }
    assert!(both > 200, "too few overlapping cases ({both})");
    // Deep, nearly symmetric overlaps can pick different but equally deep faces.
    assert!(agree as f64 > 0.97 * both as f64, "agreement in {agree} of {both} overlapping cases");
}

/// Where corners meet, the reference face is the shallow one even when the other face's
/// depth is within the pipeline's tolerance of it: the apex of a grain 0.03 µm into the
/// bottom face of its neighbour, whose corner lies 0.66 µm past the apex's vertical side
/// (the event that stored 30 times a pile's contact energy in one step).
#[test]
fn corner_past_corner_takes_the_shallow_face() {
    let leg = 3e-3;
    let a = Polygon::new(&right_triangle(Vec2::zeros(), leg, 0.0)); // apex at (0, leg)
    let corner = Vec2::new(0.66e-6, leg - 0.03e-6); // B's right-angle-side corner
    let b = Polygon::new(&right_triangle(corner - Vec2::new(leg, 0.0), leg, 0.0));
    let inradius = leg * leg / (2.0 * leg + leg * 2f64.sqrt());
    let m = polygon_polygon(&a, &b, 1e-3 * inradius);
    assert!(!m.is_empty(), "the apex overlaps the face");
    for p in m.as_slice() {
        assert!((p.depth - 0.03e-6).abs() < 1e-9, "depth {:e} m, the overlap is 3e-8 m", p.depth);
        assert!(p.normal.y.abs() > 1.0 - 1e-9, "normal {:?}: the bottom face's", p.normal);
    }
}
