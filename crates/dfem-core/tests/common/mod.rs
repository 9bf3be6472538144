//! Scene builders shared by the physics tests.
#![allow(dead_code)]

use dfem_core::mesh;
use dfem_core::prelude::*;

/// Grains of the reference study (Table 1).
pub fn grain_material() -> Material {
    Material { density: 2600.0, youngs_modulus: 7.0e9, poisson_ratio: 0.2 }
}

/// The disk of the reference study (Table 1).
pub fn disk_material() -> Material {
    Material { density: 2500.0, youngs_modulus: 4.5e9, poisson_ratio: 0.2 }
}

/// A right triangle with legs `leg` (m) at `corner`, rotated by `angle` (rad).
pub fn right_triangle(corner: Vec2, leg: f64, angle: f64) -> [Vec2; 3] {
    let (c, s) = (angle.cos(), angle.sin());
    let r = |x: f64, y: f64| corner + Vec2::new(c * x - s * y, s * x + c * y);
    [r(0.0, 0.0), r(leg, 0.0), r(0.0, leg)]
}

/// Accumulates bodies into a model description.
#[derive(Default)]
pub struct SceneBuilder {
    pub desc: ModelDesc,
}

impl SceneBuilder {
    /// Materials 0 = grain, 1 = disk.
    pub fn new() -> Self {
        let mut b = Self::default();
        b.desc.materials = vec![grain_material(), disk_material()];
        b
    }

    /// One triangle grain (material 0); returns its body index.
    pub fn grain(&mut self, v: [Vec2; 3], rigid: bool) -> usize {
        let base = self.desc.nodes.len();
        self.desc.nodes.extend_from_slice(&v);
        let body = self.desc.bodies.len();
        self.desc.bodies.push(BodyDesc { material: 0, rigid, contact: true });
        self.desc.triangles.push([base, base + 1, base + 2]);
        self.desc.triangle_body.push(body);
        body
    }

    /// A quad disk (material 1); returns its body index.
    pub fn disk(&mut self, centre: Vec2, radius: f64, level: u32, rigid: bool) -> usize {
        let (nodes, quads) = mesh::disk(centre, radius, level);
        let base = self.desc.nodes.len();
        self.desc.nodes.extend(nodes);
        let body = self.desc.bodies.len();
        self.desc.bodies.push(BodyDesc { material: 1, rigid, contact: true });
        for q in quads {
            self.desc.quads.push(q.map(|i| i + base));
            self.desc.quad_body.push(body);
        }
        body
    }

    /// A disk grain of `radius` (m) at `centre` (material 0; rigid, through its
    /// inscribed triangle); returns its body index.
    pub fn disk_grain(&mut self, centre: Vec2, radius: f64) -> usize {
        let base = self.desc.nodes.len();
        for k in 0..3 {
            let a = std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::TAU / 3.0;
            self.desc.nodes.push(centre + radius * Vec2::new(a.cos(), a.sin()));
        }
        let body = self.desc.bodies.len();
        self.desc.bodies.push(BodyDesc { material: 0, rigid: true, contact: true });
        self.desc.triangles.push([base, base + 1, base + 2]);
        self.desc.triangle_body.push(body);
        self.desc.disk_radius.resize(body, 0.0);
        self.desc.disk_radius.push(radius);
        body
    }

    /// Sets one interaction for every pair.
    pub fn interaction(&mut self, friction: f64, restitution: f64) {
        self.desc.default_interaction = Some(Interaction { friction, restitution });
    }

    /// Builds the simulation.
    pub fn build(&self, config: Config) -> Simulation {
        let mut desc = self.desc.clone();
        if !desc.disk_radius.is_empty() {
            desc.disk_radius.resize(desc.bodies.len(), 0.0);
        }
        let model = Model::new(&desc, &config).expect("valid model");
        Simulation::new(model, config).expect("valid simulation")
    }
}

/// A floor at y = `y`.
pub fn floor(y: f64) -> Obstacle {
    Obstacle::half_plane("floor", Vec2::new(0.0, y), Vec2::new(0.0, 1.0)).unwrap()
}

/// Four walls around [x0, x1] x [y0, y1].
pub fn box_walls(x0: f64, x1: f64, y0: f64, y1: f64) -> Vec<Obstacle> {
    vec![
        Obstacle::half_plane("floor", Vec2::new(0.0, y0), Vec2::new(0.0, 1.0)).unwrap(),
        Obstacle::half_plane("ceiling", Vec2::new(0.0, y1), Vec2::new(0.0, -1.0)).unwrap(),
        Obstacle::half_plane("left", Vec2::new(x0, 0.0), Vec2::new(1.0, 0.0)).unwrap(),
        Obstacle::half_plane("right", Vec2::new(x1, 0.0), Vec2::new(-1.0, 0.0)).unwrap(),
    ]
}

/// Mass-weighted mean velocity of `body`, m/s.
pub fn body_velocity(sim: &Simulation, body: usize) -> Vec2 {
    let m = sim.model();
    let b = &m.bodies[body];
    let mut p = Vec2::zeros();
    for &n in m.body_nodes(body) {
        p += m.mass[n as usize] * sim.velocities()[n as usize];
    }
    p / b.mass
}

/// Runs `sim` to time `until` (s), `steps` at a time, and returns the worst balance error over
/// the peak kinetic energy seen at those samples.
pub fn worst_relative_balance(sim: &mut Simulation, until: f64, steps: u64) -> f64 {
    let (mut peak, mut worst) = (0.0f64, 0.0f64);
    while sim.time() < until {
        sim.step(steps).unwrap();
        let e = sim.energies();
        peak = peak.max(e.kinetic);
        worst = worst.max(e.balance_error.abs());
    }
    worst / peak
}

/// Angular momentum `sum m x cross v` of all nodes, kg m²/s.
pub fn angular_momentum(sim: &Simulation) -> f64 {
    let m = sim.model();
    let (x, v) = (sim.positions(), sim.velocities());
    (0..x.len()).map(|i| m.mass[i] * (x[i].x * v[i].y - x[i].y * v[i].x)).sum()
}

/// Effects with every dissipation off (and gravity as given); set `hourglass_damping = 0` too.
pub fn elastic_effects(gravity: bool) -> Effects {
    Effects { friction: false, contact_damping: false, bulk_viscosity: false, hourglass: true, gravity, energy_ledger: true }
}

/// `nx x ny` grains with 3 mm legs on a lattice of `pitch` (m, >= 4.3 mm so that
/// they do not overlap) above the floor, orientations from a fixed pseudo-random
/// sequence; returns the x of walls at 0 and `nx * pitch`.
pub fn lattice_of_grains(s: &mut SceneBuilder, nx: usize, ny: usize, y0: f64, pitch: f64) -> (f64, f64) {
    let mut seed: u64 = 12345;
    let mut rand = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for j in 0..ny {
        for i in 0..nx {
            let c = Vec2::new((i as f64 + 0.5) * pitch, y0 + (j as f64 + 0.5) * pitch);
            let angle = 2.0 * std::f64::consts::PI * rand();
            // Corner placed so the centroid (1 mm, 1 mm in the grain frame) sits at c.
            let (co, si) = (angle.cos(), angle.sin());
            let corner = c - Vec2::new(co * 1e-3 - si * 1e-3, si * 1e-3 + co * 1e-3);
            s.grain(right_triangle(corner, 3e-3, angle), false);
        }
    }
    (0.0, nx as f64 * pitch)
}

/// Floor at y = 0 and walls at x0, x1 (half-planes).
pub fn bin(x0: f64, x1: f64) -> Vec<Obstacle> {
    vec![
        Obstacle::half_plane("floor", Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0)).unwrap(),
        Obstacle::half_plane("left", Vec2::new(x0, 0.0), Vec2::new(1.0, 0.0)).unwrap(),
        Obstacle::half_plane("right", Vec2::new(x1, 0.0), Vec2::new(-1.0, 0.0)).unwrap(),
    ]
}
