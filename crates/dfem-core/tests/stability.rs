//! Stability: the time step limit, hourglass control, and loud failure.
mod common;
use common::*;
use dfem_core::prelude::*;

fn pile(config: Config) -> Simulation {
    let mut s = SceneBuilder::new();
    let (x0, x1) = lattice_of_grains(&mut s, 8, 6, 1e-3, 4.5e-3);
    let mut sim = s.build(config);
    for o in bin(x0, x1) {
        sim.add_obstacle(o).unwrap();
    }
    sim
}

fn critical_step() -> f64 {
    pile(Config::default()).stable_step().critical
}

#[test]
fn a_step_just_below_critical_stays_bounded() {
    let dt_crit = critical_step();
    let mut cfg = Config::default();
    // Damping off so that nothing hides a growing mode.
    cfg.effects.bulk_viscosity = false;
    cfg.effects.contact_damping = false;
    cfg.contact_resolution = 0.0;
    cfg.dt_fixed = Some(0.95 * dt_crit);
    let mut sim = pile(cfg);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        sim.step(100).unwrap();
        worst = worst.max(sim.energies().balance_relative);
    }
    // The pile has fallen about 0.5 g t^2 = 8 mm and collided throughout: no blow-up.
    let vmax = sim.velocities().iter().map(|v| v.norm()).fold(0.0, f64::max);
    assert!(vmax < 1.0, "a node reached {vmax} m/s");
    assert!(worst < 0.05, "energy balance error reached {:.2} %", 100.0 * worst);
}

#[test]
fn a_step_above_critical_is_refused_unless_forced_then_stopped() {
    let dt_crit = critical_step();
    let mut cfg = Config::default();
    cfg.dt_fixed = Some(2.5 * dt_crit);
    let desc_err = {
        let mut s = SceneBuilder::new();
        lattice_of_grains(&mut s, 8, 6, 1e-3, 4.5e-3);
        let model = Model::new(&s.desc, &cfg).unwrap();
        Simulation::new(model, cfg.clone()).err().expect("a step above critical must be refused")
    };
    assert!(desc_err.message.contains("above the critical step"), "{}", desc_err.message);
    assert!(desc_err.message.contains(&format!("{:.4e}", dt_crit)), "the message must say the limit: {}", desc_err.message);
    cfg.dt_force = true;
    let mut sim = pile(cfg);
    let err = sim.step(20_000).expect_err("an unstable run must stop");
    assert!(
        matches!(err.kind, FailureKind::Unstable | FailureKind::InvertedElement | FailureKind::DegenerateElement | FailureKind::NonFinite | FailureKind::DeepPenetration),
        "unexpected failure kind {:?}",
        err.kind
    );
    let text = err.to_string();
    assert!(text.contains("Likely cause") && text.contains(&format!("step {}", err.step)), "{text}");
    // Everything up to the failure stays readable and finite.
    assert!(sim.positions().iter().all(|p| p.x.is_finite() && p.y.is_finite()));
    assert_eq!(sim.step_count(), err.step);
}

#[test]
fn rolling_bouncing_disk_shows_no_growing_hourglass_mode() {
    let radius = 8.075e-3;
    let mut s = SceneBuilder::new();
    let disk = s.disk(Vec2::new(0.0, radius + 2e-3), radius, 0, false);
    s.interaction(0.84, 0.5);
    let mut sim = s.build(Config::default());
    sim.add_obstacle(floor(0.0)).unwrap();
    // Launched rolling (spin = -v / R) and dropped from 2 mm: it bounces, then rolls.
    sim.set_body_velocity(disk, Vec2::new(1.0, 0.0), -1.0 / radius).unwrap();
    let mut windows = [(0.0f64, 0.0f64); 3];
    while sim.time() < 0.09 {
        sim.step(50).unwrap();
        let e = sim.energies();
        let w = &mut windows[(sim.time() / 0.03) as usize % 3];
        w.0 = w.0.max(e.artificial);
        w.1 = w.1.max(e.strain);
    }
    let v = body_velocity(&sim, disk);
    assert!(v.x > 0.3, "the disk should still roll forward, v = {v:?}");
    // The 16-gon hops from vertex to vertex at this speed (Froude number 13): each landing
    // loads one boundary node and stores some hourglass energy, which must stay a small
    // part of the motion's energy and not build up from window to window.
    let m = 2500.0 * std::f64::consts::PI * radius * radius;
    let launch_energy = 0.5 * m + 0.5 * (0.5 * m * radius * radius) / (radius * radius);
    for &(art, _) in &windows {
        assert!(art < 5e-3 * launch_energy, "stored hourglass energy {art:e} J of {launch_energy:e} J launched: {windows:?}");
    }
    // What the viscous hourglass control took out (the ringing left by the bounces) is a
    // small part of the launch energy: (m v^2 + I w^2) / 2 with I = m R^2 / 2 and w = v / R.
    let launch = launch_energy;
    let hg = sim.energies().hourglass_dissipation;
    assert!(hg < 0.01 * launch, "hourglass dissipation {hg:e} J of {launch:e} J launched");
}

#[test]
fn inverted_element_and_nan_stop_the_run_with_named_errors() {
    // Inversion: one node thrown through the opposite edge in a single step.
    let mut s = SceneBuilder::new();
    s.grain(right_triangle(Vec2::new(0.0, 0.01), 3e-3, 0.0), false);
    let mut cfg = Config::default();
    cfg.effects.gravity = false;
    cfg.max_speed_fraction = 1e3;
    let mut sim = s.build(cfg.clone());
    let dt = sim.dt();
    sim.inject_velocity_unchecked(2, Vec2::new(0.0, -6e-3 / dt));
    sim.step(1).unwrap();
    let err = sim.step(1).unwrap_err();
    assert_eq!(err.kind, FailureKind::InvertedElement);
    assert_eq!((err.element, err.body, err.step), (Some(0), Some(0), 1));
    assert!(err.to_string().contains("inverted_element at step 1") && err.to_string().contains("det F"), "{err}");

    // NaN: a non-finite velocity is caught before it reaches the state.
    let mut sim = s.build(cfg);
    sim.step(3).unwrap();
    let before = sim.positions().to_vec();
    sim.inject_velocity_unchecked(1, Vec2::new(f64::NAN, 0.0));
    let err = sim.step(1).unwrap_err();
    assert!(matches!(err.kind, FailureKind::NonFinite | FailureKind::InvertedElement), "{err}");
    assert_eq!(sim.positions(), &before[..], "the state must stay at the last good step");
    assert_eq!(sim.step_count(), 3);
}
