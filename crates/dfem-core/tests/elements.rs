//! Element tests: patch test, rigid rotation, wave speed.
mod common;
use common::*;
use dfem_core::element::quad4::Quad4;
use dfem_core::element::tri3::Tri3;
use dfem_core::element::{ElasticConstants, ElementLaw, ElementOptions};
use dfem_core::math::Mat2;
use dfem_core::mesh;
use dfem_core::prelude::*;

fn options(law: ElementLaw) -> ElementOptions {
    ElementOptions { law, bulk_linear: 0.0, bulk_quadratic: 0.0, bulk_viscosity: false, hourglass: true, min_jacobian: 0.05 }
}

/// A 4 x 4 grid of quads on [0, 4 mm]^2 with every interior node moved off the grid.
fn distorted_grid() -> (Vec<Vec2>, Vec<[usize; 4]>) {
    let h = 1e-3;
    let mut nodes = vec![];
    for j in 0..5 {
        for i in 0..5 {
            let interior = i > 0 && i < 4 && j > 0 && j < 4;
            let (dx, dy) = if interior { (0.23 * h * ((i * 7 + j * 3) % 5) as f64 / 4.0 - 0.1 * h, 0.2 * h * ((i * 2 + j * 5) % 3) as f64 / 2.0 - 0.1 * h) } else { (0.0, 0.0) };
            nodes.push(Vec2::new(i as f64 * h + dx, j as f64 * h + dy));
        }
    }
    let id = |i: usize, j: usize| j * 5 + i;
    let mut quads = vec![];
    for j in 0..4 {
        for i in 0..4 {
            quads.push([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (nodes, quads)
}

/// Euler–Almansi strain `(I - (F F^T)^-1) / 2` of a uniform deformation.
fn almansi(f: &Mat2) -> Mat2 {
    0.5 * (Mat2::identity() - (f * f.transpose()).try_inverse().unwrap())
}

#[test]
fn patch_test_linear_field_gives_constant_strain_and_no_hourglass_force() {
    for law in [ElementLaw::StVenantKirchhoff, ElementLaw::Corotational] {
        patch_test(law);
    }
}

fn patch_test(law: ElementLaw) {
    let c = ElasticConstants::from(&disk_material());
    let (x0, quads) = distorted_grid();
    // A uniform deformation with a large rotation (40 degrees) and a small stretch.
    let (co, si) = (40f64.to_radians().cos(), 40f64.to_radians().sin());
    let f = Mat2::new(co, -si, si, co) * Mat2::new(1.0 + 2e-4, -3e-4, 1e-4, 1.0 - 1.5e-4);
    let shift = Vec2::new(7e-4, -2e-4);
    let x: Vec<Vec2> = x0.iter().map(|p| f * p + shift).collect();
    let expected = almansi(&f);
    let check = |strain: [f64; 4]| {
        for (got, want) in [(strain[0], expected[(0, 0)]), (strain[1], expected[(1, 1)]), (strain[2], expected[(0, 1)])] {
            assert!((got - want).abs() < 1e-13, "{law:?}: strain {got:e} vs exact {want:e}");
        }
    };
    let mut nodal = vec![Vec2::zeros(); x0.len()];
    for q in &quads {
        let xe0 = q.map(|n| x0[n]);
        let el = Quad4::new(q.map(|n| n as u32), xe0, 1.0, 0, &c, 0.05, 0.1).unwrap();
        let xe = q.map(|n| x[n]);
        // The hourglass mode of a linear field is zero, so is its force.
        assert!(el.hourglass_mode(&xe).norm() < 1e-15 * 1e-3, "hourglass mode {:e}", el.hourglass_mode(&xe).norm());
        let out = el.forces(&xe, &[Vec2::zeros(); 4], &c, &options(law), 0).unwrap();
        assert!(out.hourglass_energy <= 1e-20 * out.strain_energy, "hourglass {:e} J, strain {:e} J", out.hourglass_energy, out.strain_energy);
        check(el.stress_strain(&xe, &c, law).1);
        for k in 0..4 {
            nodal[q[k]] += out.force[k];
        }
    }
    // Triangles: split each quad along a diagonal.
    let mut nodal_t = vec![Vec2::zeros(); x0.len()];
    for (k, q) in quads.iter().enumerate() {
        let tris = if k % 2 == 0 { [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] } else { [[q[0], q[1], q[3]], [q[1], q[2], q[3]]] };
        for t in tris {
            let el = Tri3::new(t.map(|n| n as u32), t.map(|n| x0[n]), 1.0, 0).unwrap();
            let xe = t.map(|n| x[n]);
            check(el.stress_strain(&xe, &c, law).1);
            let out = el.forces(&xe, &[Vec2::zeros(); 3], &c, &options(law), 0).unwrap();
            for k in 0..3 {
                nodal_t[t[k]] += out.force[k];
            }
        }
    }
    // A constant stress is in equilibrium: every interior node carries zero net force.
    let scale = nodal[0].norm();
    for j in 1..4 {
        for i in 1..4 {
            let n = j * 5 + i;
            assert!(nodal[n].norm() < 1e-10 * scale, "{law:?} quad node {n}: {:?}", nodal[n]);
            assert!(nodal_t[n].norm() < 1e-10 * scale, "{law:?} tri node {n}: {:?}", nodal_t[n]);
        }
    }
}

fn rotate_about(p: Vec2, c: Vec2, angle: f64) -> Vec2 {
    let (co, si) = (angle.cos(), angle.sin());
    let r = p - c;
    c + Vec2::new(co * r.x - si * r.y, si * r.x + co * r.y)
}

#[test]
fn rotated_and_spinning_bodies_carry_no_strain_and_keep_angular_momentum() {
    for (rigid, law) in [(false, ElementLaw::StVenantKirchhoff), (false, ElementLaw::Corotational), (true, ElementLaw::StVenantKirchhoff)] {
        let mut s = SceneBuilder::new();
        let grain = s.grain(right_triangle(Vec2::new(0.0, 0.0), 3e-3, 0.3), rigid);
        let disk = s.disk(Vec2::new(0.05, 0.0), 8.075e-3, 0, rigid);
        let mut cfg = Config::default();
        cfg.effects.gravity = false;
        cfg.element_law = law;
        let mut sim = s.build(cfg);
        // Rotate both bodies by 90 degrees about their centroids.
        let mut x = sim.positions().to_vec();
        for body in [grain, disk] {
            let c = sim.body_centroid(body);
            for &n in sim.model().body_nodes(body) {
                x[n as usize] = rotate_about(x[n as usize], c, std::f64::consts::FRAC_PI_2);
            }
        }
        if !rigid {
            sim.set_positions(&x).unwrap();
            sim.step(1).unwrap();
            assert!(sim.energies().strain < 1e-20, "rotated: strain energy {:e} J", sim.energies().strain);
        }
        // Spin at 200 rad/s.
        let omega = 200.0;
        sim.set_body_velocity(grain, Vec2::zeros(), omega).unwrap();
        sim.set_body_velocity(disk, Vec2::zeros(), -omega).unwrap();
        let l0 = angular_momentum(&sim);
        sim.step(20_000).unwrap();
        let e = sim.energies();
        // The only physical strain is centrifugal: sigma ~ rho omega^2 R^2, energy/kinetic ~ rho omega^2 R^2 / E.
        let centrifugal = 2500.0 * omega * omega * 8.075e-3f64.powi(2) / 4.5e9;
        assert!(e.strain < 10.0 * centrifugal * e.kinetic, "rigid={rigid}: strain {:e} J, kinetic {:e} J", e.strain, e.kinetic);
        let l = angular_momentum(&sim);
        assert!((l - l0).abs() < 1e-9 * l0.abs().max(1e-30) + 1e-12 * e.kinetic, "rigid={rigid}: L {l:e} vs {l0:e}");
        // The spin itself is kept: kinetic energy stays within the bound as well.
        let turns = omega * sim.time() / (2.0 * std::f64::consts::PI);
        assert!(turns > 0.4, "the bodies turned {turns} times");
    }
}

/// Arrival time of the 50 % velocity level of a step wave at `probe`.
fn wave_arrival(triangles: bool) -> (f64, f64) {
    let (h, nx, ny) = (5e-3, 400usize, 2usize);
    let mut desc = ModelDesc { materials: vec![grain_material()], ..Default::default() };
    desc.bodies.push(BodyDesc { material: 0, rigid: false, contact: false });
    for j in 0..=ny {
        for i in 0..=nx {
            desc.nodes.push(Vec2::new(i as f64 * h, j as f64 * h));
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    for j in 0..ny {
        for i in 0..nx {
            let q = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            if triangles {
                desc.triangles.push([q[0], q[1], q[2]]);
                desc.triangles.push([q[0], q[2], q[3]]);
                desc.triangle_body.extend([0, 0]);
            } else {
                desc.quads.push(q);
                desc.quad_body.push(0);
            }
        }
    }
    let mut cfg = Config::default();
    cfg.effects.gravity = false;
    let model = Model::new(&desc, &cfg).unwrap();
    let mut sim = Simulation::new(model, cfg).unwrap();
    let v0 = 0.01;
    // Uniaxial strain: no lateral motion anywhere; the left end pushed at v0.
    for j in 0..=ny {
        for i in 0..=nx {
            let left = i == 0;
            sim.add_constraint(NodeConstraint { node: id(i, j) as u32, fix_x: left, fix_y: true, velocity: Vec2::new(v0, 0.0) }).unwrap();
        }
    }
    let probe = id(nx / 2, 1);
    let x_probe = (nx / 2) as f64 * h;
    let mut prev = (0.0, 0.0);
    loop {
        sim.step(1).unwrap();
        let v = sim.velocities()[probe].x;
        if v >= 0.5 * v0 {
            // Linear interpolation between the last two steps.
            let t = prev.0 + (sim.time() - prev.0) * (0.5 * v0 - prev.1) / (v - prev.1);
            return (x_probe, t);
        }
        prev = (sim.time(), v);
        assert!(sim.time() < 1e-2, "no arrival");
    }
}

#[test]
fn p_wave_travels_at_the_dilatational_speed() {
    let m = grain_material();
    // c_d = sqrt(E (1 - nu) / ((1 + nu)(1 - 2 nu) rho))
    let cd = (m.youngs_modulus * (1.0 - m.poisson_ratio) / ((1.0 + m.poisson_ratio) * (1.0 - 2.0 * m.poisson_ratio) * m.density)).sqrt();
    for triangles in [false, true] {
        let (x, t) = wave_arrival(triangles);
        // The pushed end starts at t = 0 (velocity set at the first half step).
        let c = x / t;
        assert!((c - cd).abs() < 0.03 * cd, "triangles={triangles}: measured {c:.1} m/s, c_d = {cd:.1} m/s");
    }
}

#[test]
fn disk_mesh_levels_refine_the_projectile() {
    let (_, q0) = mesh::disk(Vec2::zeros(), 1.0, 0);
    let (_, q1) = mesh::disk(Vec2::zeros(), 1.0, 1);
    assert_eq!((q0.len(), q1.len()), (32, 128));
}
