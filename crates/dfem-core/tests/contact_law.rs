//! The contact law against theory, in the regime users run: the disk (rigid and
//! deformable) on the floor, on a grain face and on another disk; grains by a
//! vertex and by a face; sustained sliding; energy of frictionless drops; a grain
//! of two triangles; the element step against its eigenvalues; angular momentum.
mod common;
use common::*;
use dfem_core::prelude::*;

/// The study's disk radius, m.
const R: f64 = 8.075e-3;

/// Turns the nodes of the body added last (from node `first` on) by `angle` (rad) about
/// `centre` and shifts them by `shift` (m), before the model is built.
fn turn_nodes(s: &mut SceneBuilder, first: usize, centre: Vec2, angle: f64, shift: Vec2) {
    for p in &mut s.desc.nodes[first..] {
        *p = centre + nalgebra::Rotation2::new(angle) * (*p - centre) + shift;
    }
}

/// Runs until the contact that began has ended (no point for 50 steps); panics if none began.
fn through_one_contact(sim: &mut Simulation) {
    let mut touched = false;
    let mut quiet = 0;
    for _ in 0..200_000 {
        sim.step(1).unwrap();
        if sim.stats().contact_points > 0 {
            touched = true;
            quiet = 0;
        } else if touched {
            quiet += 1;
            if quiet == 50 {
                return;
            }
        }
    }
    panic!("the contact never began or never ended");
}

/// Centre velocity and spin of `body` (rigid or not), m/s and rad/s.
fn motion(sim: &Simulation, body: usize) -> (Vec2, f64) {
    sim.body_motion(body)
}

/// A disk (16-gon of 32 quads, a vertex pointing down) just above y = 0, moving at `v`.
fn disk_above_floor(rigid: bool, mu: f64, e: f64, fixed_grain: bool) -> (Simulation, usize) {
    let mut s = SceneBuilder::new();
    let disk = s.disk(Vec2::new(0.0, R + 2e-5), R, 0, rigid);
    let mut grain = None;
    if fixed_grain {
        // A large triangle whose top face is y = 0, held fixed: a grain face under the disk.
        grain = Some(s.desc.nodes.len());
        s.grain([Vec2::new(-0.05, 0.0), Vec2::new(0.0, -0.03), Vec2::new(0.05, 0.0)], false);
    }
    s.interaction(mu, e);
    let mut cfg = Config::default();
    cfg.effects.gravity = false;
    let mut sim = s.build(cfg);
    match grain {
        Some(base) => {
            for k in 0..3 {
                sim.add_constraint(NodeConstraint { node: (base + k) as u32, fix_x: true, fix_y: true, velocity: Vec2::zeros() }).unwrap();
            }
        }
        None => {
            sim.add_obstacle(floor(0.0)).unwrap();
        }
    }
    (sim, disk)
}

#[test]
fn a_sliding_disk_takes_the_coulomb_impulse() {
    // Oblique impact in gross slip (v_t = 3 m/s > 3 mu (1 + e) v_n): the tangential
    // impulse is mu times the normal one, and for a rigid disk
    // dv_t = -mu (1 + e) v_n and omega' = R mu (1 + e) v_n M / I (I: its polygon's own).
    let (vt, vn, e) = (3.0, 0.5, 0.5);
    let mut bad = vec![];
    for fixed_grain in [false, true] {
        for rigid in [true, false] {
            for mu in [0.3, 0.84] {
                let (mut sim, disk) = disk_above_floor(rigid, mu, e, fixed_grain);
                sim.set_body_velocity(disk, Vec2::new(vt, -vn), 0.0).unwrap();
                let (v0, _) = motion(&sim, disk);
                through_one_contact(&mut sim);
                let (v1, w1) = motion(&sim, disk);
                let body = &sim.model().bodies[disk];
                let j = body.mass * (v1 - v0);
                let ratio = -j.x / (mu * j.y);
                let case = format!("{} disk on {}, mu {mu}", if rigid { "rigid" } else { "deformable" }, if fixed_grain { "a grain face" } else { "the floor" });
                eprintln!("{case}: J_t / (mu J_n) = {ratio:.4}, dv_t = {:.4} (theory {:.4}), omega' = {:.2}", v1.x - v0.x, -mu * (1.0 + e) * vn, -w1);
                if (ratio - 1.0).abs() > 0.02 {
                    bad.push(format!("{case}: J_t / (mu J_n) = {ratio:.4}"));
                }
                if rigid {
                    let dvt = v1.x - v0.x;
                    let expected = -mu * (1.0 + e) * vn;
                    if (dvt - expected).abs() > 0.03 * expected.abs() {
                        bad.push(format!("{case}: dv_t = {dvt:.4}, theory {expected:.4}"));
                    }
                    let w_expected = R * mu * (1.0 + e) * vn * body.mass / body.inertia;
                    // Spin is clockwise (negative) for a disk sliding towards +x.
                    if (-w1 - w_expected).abs() > 0.03 * w_expected {
                        bad.push(format!("{case}: omega' = {:.3} rad/s, theory {w_expected:.3}", -w1));
                    }
                }
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Normal rebound ratio of body `b` moving at `speed` (m/s, along -y) into what is
/// below it, measured at node `probe` when given (a rigid body's node moves as its
/// material point), else at the centre.
fn rebound(sim: &mut Simulation, b: usize, speed: f64, probe: Option<usize>) -> f64 {
    sim.set_body_velocity(b, Vec2::new(0.0, -speed), 0.0).unwrap();
    through_one_contact(sim);
    let vy = match probe {
        Some(n) => sim.velocities()[n].y,
        None => motion(sim, b).0.y,
    };
    vy / speed
}

/// At the automatic step a contact spans about 10 steps (`contact_resolution`): the
/// scheme is second order there (see `contact::damping`'s unit test) and at e = 0.2
/// it rebounds 8-9 % low (0.18); e = 0.5 and 0.9 are within 5 %. The deformable disk
/// is reported, not held to the set value: its dashpot acts on a 13 g boundary node
/// while the disk's own elasticity stores and returns the impact (measured 0.49 /
/// 0.62 / 0.92 for 0.2 / 0.5 / 0.9).
fn tolerance(e: f64) -> f64 {
    if e < 0.3 { 0.10 } else { 0.05 }
}

#[test]
fn rebounds_have_the_set_restitution() {
    let mut bad = vec![];
    let mut report = vec![];
    for e in [0.2, 0.5, 0.9] {
        let cfg = || {
            let mut c = Config::default();
            c.effects.gravity = false;
            c
        };
        // Rigid disk on the floor, vertex down.
        let mut s = SceneBuilder::new();
        let d = s.disk(Vec2::new(0.0, R + 1e-5), R, 0, true);
        s.interaction(0.0, e);
        let mut sim = s.build(cfg());
        sim.add_obstacle(floor(0.0)).unwrap();
        let got = rebound(&mut sim, d, 1.0, None);
        report.push(format!("e {e}: rigid disk on the floor {got:.4}"));
        if (got - e).abs() > tolerance(e) * e {
            bad.push(format!("rigid disk on the floor: e {e} -> {got:.4}"));
        }
        // Rigid disk on a rigid disk (vertex on the other's edge), head on.
        let mut s = SceneBuilder::new();
        let top = s.disk(Vec2::new(0.0, 2.0 * R + 1e-5), R, 0, true);
        let first = s.desc.nodes.len();
        let low = s.disk(Vec2::zeros(), R, 0, true);
        // Turn the lower disk by half a segment so that its top is an edge midpoint.
        turn_nodes(&mut s, first, Vec2::zeros(), std::f64::consts::PI / 16.0, Vec2::zeros());
        s.interaction(0.0, e);
        let mut sim = s.build(cfg());
        sim.set_body_velocity(low, Vec2::new(0.0, 1.0), 0.0).unwrap();
        sim.set_body_velocity(top, Vec2::new(0.0, -1.0), 0.0).unwrap();
        through_one_contact(&mut sim);
        let got = (motion(&sim, top).0.y - motion(&sim, low).0.y) / 2.0;
        report.push(format!("e {e}: rigid disk on a rigid disk {got:.4}"));
        if (got - e).abs() > tolerance(e) * e {
            bad.push(format!("rigid disk on a rigid disk: e {e} -> {got:.4}"));
        }
        // Rigid triangle landing on its hypotenuse (two points) and on a vertex (one point,
        // measured at that vertex: its effective mass there is far below the grain's).
        for (what, angle) in [("face", -0.75 * std::f64::consts::PI), ("vertex", 0.4)] {
            let mut s = SceneBuilder::new();
            let v = right_triangle(Vec2::zeros(), 3e-3, angle);
            let low = v.iter().map(|p| p.y).fold(f64::MAX, f64::min);
            let shifted = v.map(|p| p - Vec2::new(0.0, low - 1e-6));
            let g = s.grain(shifted, true);
            s.interaction(0.0, e);
            let mut sim = s.build(cfg());
            sim.add_obstacle(floor(0.0)).unwrap();
            let lowest = (0..3).min_by(|&i, &j| shifted[i].y.total_cmp(&shifted[j].y)).unwrap();
            let probe = if what == "vertex" { Some(lowest) } else { None };
            let got = rebound(&mut sim, g, 1.0, probe);
            report.push(format!("e {e}: rigid triangle, {what} on the floor {got:.4}"));
            if (got - e).abs() > tolerance(e) * e {
                bad.push(format!("rigid triangle {what} on the floor: e {e} -> {got:.4}"));
            }
        }
        // Deformable disk on the floor: part of the energy stays as vibration.
        let mut s = SceneBuilder::new();
        let d = s.disk(Vec2::new(0.0, R + 1e-5), R, 0, false);
        s.interaction(0.0, e);
        let mut sim = s.build(cfg());
        sim.add_obstacle(floor(0.0)).unwrap();
        let k0 = 0.5 * sim.model().bodies[d].mass;
        let got = rebound(&mut sim, d, 1.0, None);
        let en = sim.energies();
        let (v, _) = motion(&sim, d);
        let vibration = en.kinetic + en.strain + en.artificial - 0.5 * sim.model().bodies[d].mass * v.norm_squared();
        report.push(format!("e {e}: deformable disk on the floor {got:.4}, vibration {:.2} % of the impact energy", 100.0 * vibration / k0));
        assert!(got > 0.0 && got < 1.0 && vibration >= 0.0, "deformable disk: e {e} -> {got}, vibration {vibration:e} J");
    }
    eprintln!("{report:#?}");
    assert!(bad.is_empty(), "{bad:#?}");
}

#[test]
fn a_sliding_disk_never_loses_its_normal_force() {
    // The disk rests on two vertices under gravity, then slides at 1 m/s for 10 ms:
    // at every step the floor pushes (no chatter) and friction is mu times it.
    for rigid in [false, true] {
        let mu = 0.3;
        let mut s = SceneBuilder::new();
        let d = s.disk(Vec2::zeros(), R, 0, rigid);
        // Turn by half a segment (an edge down) and rest it on the floor.
        let turn = std::f64::consts::PI / 16.0;
        turn_nodes(&mut s, 0, Vec2::zeros(), turn, Vec2::new(0.0, R * turn.cos()));
        s.interaction(mu, 0.5);
        let mut sim = s.build(Config::default());
        sim.add_obstacle(floor(0.0)).unwrap();
        sim.run_until(0.01).unwrap();
        sim.set_body_velocity(d, Vec2::new(1.0, 0.0), 0.0).unwrap();
        let t0 = sim.time();
        let mut steps = 0;
        while sim.time() < t0 + 0.01 {
            sim.step(1).unwrap();
            let f = sim.reactions()[0];
            assert!(f.y < 0.0, "rigid {rigid}: no normal force at step {} (t = {:.3e} s)", sim.step_count(), sim.time() - t0);
            if sim.time() > t0 + 5e-4 {
                assert!((f.x.abs() / f.y.abs() - mu).abs() < 0.01 * mu, "rigid {rigid}: friction {} of normal {} at step {}", f.x, f.y, sim.step_count());
            }
            steps += 1;
        }
        assert!(steps > 1000);
    }
}

#[test]
fn frictionless_drop_keeps_the_energy_and_converges_with_the_step() {
    // 54 elastic grains and the disk falling at 1 m/s into a bin, no dissipation: the
    // balance error (the energy the scheme makes or loses) is below 0.2 % of the peak
    // kinetic energy at the default step (measured 0.18 %) and falls as the step falls.
    let mut worst = vec![];
    let default = Config::default().dt_safety;
    for safety in [default, 0.5 * default, 0.25 * default] {
        let mut s = SceneBuilder::new();
        let (x0, x1) = lattice_of_grains(&mut s, 9, 6, 1e-3, 4.5e-3);
        let disk = s.disk(Vec2::new(0.5 * (x0 + x1), 6.0 * 4.5e-3 + R + 2e-3), R, 0, false);
        s.interaction(0.0, 1.0);
        let mut cfg = Config::default();
        cfg.effects = elastic_effects(true);
        cfg.hourglass_damping = 0.0;
        cfg.dt_safety = safety;
        let mut sim = s.build(cfg);
        for o in bin(x0, x1) {
            sim.add_obstacle(o).unwrap();
        }
        let v: Vec<Vec2> = vec![Vec2::new(0.0, -1.0); sim.positions().len()];
        sim.set_velocities(&v).unwrap();
        let _ = disk;
        let err = worst_relative_balance(&mut sim, 0.01, 20);
        assert!(sim.stats().max_depth_run > 0.0, "nothing collided");
        worst.push(err);
    }
    eprintln!("balance error / peak kinetic at dt_safety {default} and its half and quarter: {worst:?}");
    assert!(worst[0] < 2e-3, "{worst:?}");
    assert!(worst[1] < worst[0] && worst[2] < worst[1], "the error does not fall with the step: {worst:?}");
}

#[test]
fn a_grain_of_two_triangles_touches_only_through_its_boundary() {
    // A 3 mm square of two triangles (one body) on the floor, hit from above by a grain:
    // its diagonal is no collider and never carries a contact; the floor carries both.
    let l = 3e-3;
    let mut s = SceneBuilder::new();
    let base = s.desc.nodes.len();
    s.desc.nodes.extend([Vec2::new(0.0, 0.0), Vec2::new(l, 0.0), Vec2::new(l, l), Vec2::new(0.0, l)]);
    let square = s.desc.bodies.len();
    s.desc.bodies.push(BodyDesc { material: 0, rigid: false, contact: true });
    s.desc.triangles.push([base, base + 1, base + 2]);
    s.desc.triangles.push([base, base + 2, base + 3]);
    s.desc.triangle_body.extend([square, square]);
    s.grain(right_triangle(Vec2::new(0.5e-3, l + 0.3e-3), l, 0.0), false);
    s.interaction(0.5, 0.5);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    let diagonal = |a: u32, b: u32| (a.min(b), a.max(b)) == (base as u32, base as u32 + 2);
    let own: Vec<_> = sim.model().colliders.iter().filter(|c| c.body as usize == square).copied().collect();
    assert_eq!(own.len(), 4, "the square has four boundary segments");
    assert!(own.iter().all(|c| c.segment && !diagonal(c.nodes[0], c.nodes[1])));
    let mut contacts = 0;
    while sim.time() < 0.05 {
        sim.step(10).unwrap();
        for c in sim.contacts() {
            for w in [&c.on_a, &c.on_b] {
                if w.w[1] != 0.0 {
                    assert!(!diagonal(w.nodes[0], w.nodes[1]), "a contact on the diagonal at t = {}", sim.time());
                }
            }
            contacts += 1;
        }
    }
    assert!(contacts > 0);
    let weight = 2600.0 * (l * l + 0.5 * l * l) * 9.81;
    let r = sim.reactions()[0];
    assert!((r.y.abs() - weight).abs() < 0.01 * weight, "floor carries {} N of {weight} N", r.y.abs());
}

/// `2 / omega_max` of the single-element model `desc` from the numerical eigenvalues of
/// its lumped `M^-1 K`, `K` by central differences of the nodal forces.
fn numerical_critical_step(desc: &ModelDesc, x: &[Vec2]) -> f64 {
    let mut cfg = Config::default();
    cfg.effects = elastic_effects(false);
    cfg.effects.hourglass = true;
    let n = x.len();
    let h = 1e-10;
    let force = |xs: &[Vec2]| {
        let model = Model::new(desc, &cfg).unwrap();
        let mut sim = Simulation::new(model, cfg.clone()).unwrap();
        sim.set_positions(xs).unwrap();
        sim.step(1).unwrap();
        sim.node_forces().to_vec()
    };
    let mut k = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
    for j in 0..2 * n {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j / 2][j % 2] += h;
        xm[j / 2][j % 2] -= h;
        let (fp, fm) = (force(&xp), force(&xm));
        for i in 0..2 * n {
            k[(i, j)] = -(fp[i / 2][i % 2] - fm[i / 2][i % 2]) / (2.0 * h);
        }
    }
    let model = Model::new(desc, &cfg).unwrap();
    let s = nalgebra::DMatrix::from_fn(2 * n, 2 * n, |i, j| 0.5 * (k[(i, j)] + k[(j, i)]) / (model.mass[i / 2] * model.mass[j / 2]).sqrt());
    let w2 = s.symmetric_eigenvalues().max();
    2.0 / w2.sqrt()
}

#[test]
fn the_element_step_is_its_eigenvalue_limit() {
    let mut cfg = Config::default();
    cfg.effects = elastic_effects(false);
    let tri = [Vec2::new(0.0, 0.0), Vec2::new(3.1e-3, 0.4e-3), Vec2::new(0.7e-3, 2.6e-3)];
    let quad = [Vec2::new(0.0, 0.0), Vec2::new(2.2e-3, 0.3e-3), Vec2::new(2.5e-3, 1.9e-3), Vec2::new(-0.2e-3, 1.6e-3)];
    let mut descs = vec![];
    let mut d = ModelDesc { materials: vec![grain_material()], nodes: tri.to_vec(), ..Default::default() };
    d.bodies.push(BodyDesc { material: 0, rigid: false, contact: false });
    d.triangles.push([0, 1, 2]);
    d.triangle_body.push(0);
    descs.push(d);
    let mut d = ModelDesc { materials: vec![disk_material()], nodes: quad.to_vec(), ..Default::default() };
    d.bodies.push(BodyDesc { material: 0, rigid: false, contact: false });
    d.quads.push([0, 1, 2, 3]);
    d.quad_body.push(0);
    descs.push(d);
    for d in &descs {
        let sim = Simulation::new(Model::new(d, &cfg).unwrap(), cfg.clone()).unwrap();
        let reported = sim.stable_step().element;
        let numerical = numerical_critical_step(d, &d.nodes);
        assert!((reported - numerical).abs() < 0.05 * numerical, "{} nodes: reported {reported:e} s, eigenvalues give {numerical:e} s", d.nodes.len());
    }
}

/// The viscous part of the hourglass control, `-C gamma_I dq/dt`, exerts a net torque
/// `-C q x dq/dt` on a quad: it is off here, so that only contact forces act.
const HG: f64 = 0.0;

#[test]
fn frictional_collisions_keep_angular_momentum() {
    // A spinning grain strikes the deformable disk and another grain obliquely, with
    // friction and damping: no obstacle, no gravity, so L is conserved exactly.
    let mut s = SceneBuilder::new();
    let d = s.disk(Vec2::new(0.0, 0.0), R, 0, false);
    let g1 = s.grain(right_triangle(Vec2::new(-2e-3, R + 0.5e-3), 3e-3, 0.3), false);
    let g2 = s.grain(right_triangle(Vec2::new(R + 4e-3, -1e-3), 3e-3, 2.0), false);
    s.interaction(0.84, 0.5);
    let mut cfg = Config::default();
    cfg.effects.gravity = false;
    cfg.hourglass_damping = HG;
    let mut sim = s.build(cfg);
    sim.set_body_velocity(g1, Vec2::new(0.7, -1.5), 80.0).unwrap();
    sim.set_body_velocity(g2, Vec2::new(-1.2, 0.4), -50.0).unwrap();
    sim.set_body_velocity(d, Vec2::new(0.1, 0.0), 5.0).unwrap();
    let l0 = angular_momentum(&sim);
    let scale = sim.model().mass.iter().zip(sim.positions()).zip(sim.velocities()).map(|((m, x), v)| m * x.norm() * v.norm()).sum::<f64>();
    let mut touched = 0;
    while sim.time() < 3e-3 {
        sim.step(10).unwrap();
        touched += sim.stats().contact_points;
    }
    assert!(touched > 0, "nothing collided");
    let dl = (angular_momentum(&sim) - l0).abs();
    assert!(dl < 1e-10 * scale, "angular momentum changed by {dl:e} (scale {scale:e})");
}
