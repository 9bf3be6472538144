//! What a simulation tells: the model, configuration, state, contacts, bodies'
//! motion, obstacle reactions, counters, element stress and strain.

use super::{Simulation, Stats};
use crate::resources::bytes;
use crate::config::Config;
use crate::contact::{ContactPoint, OBSTACLE_BIT};
use crate::math::{Vec2, cross};
use crate::model::Model;
use crate::obstacle::Obstacle;
use crate::rigid::RigidState;
use crate::time_step::StableStep;

impl Simulation {
    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Node positions, m.
    pub fn positions(&self) -> &[Vec2] {
        &self.x
    }

    /// Node velocities at the last half step, m/s.
    pub fn velocities(&self) -> &[Vec2] {
        &self.v
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// The time increment in use, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The current stable increment and its components.
    pub fn stable_step(&self) -> StableStep {
        self.stable
    }

    /// Whether each body is rigid now.
    pub fn rigid_flags(&self) -> Vec<bool> {
        self.model.bodies.iter().map(|b| b.rigid).collect()
    }

    /// Nodal forces of the last step (internal and contact, without gravity and loads), N.
    pub fn node_forces(&self) -> &[Vec2] {
        &self.node_force
    }

    /// Mass-weighted centroid of `body` now, m.
    pub fn body_centroid(&self, body: usize) -> Vec2 {
        let b = &self.model.bodies[body];
        let mut c = Vec2::zeros();
        for &n in self.model.body_nodes(body) {
            c += self.model.mass[n as usize] * self.x[n as usize];
        }
        c / b.mass
    }

    /// Active contact points of the last step, in pair order.
    pub fn contacts(&self) -> impl Iterator<Item = &ContactPoint> {
        self.contact.out[..self.contact.n_out].iter().flat_map(|o| o.points.iter())
    }

    /// Where contact point `c` is (the middle of its overlap), m: [`ContactPoint::point`],
    /// or for a disk grain's point (which has no node weights) from the disk's centre.
    pub fn contact_location(&self, c: &ContactPoint) -> Vec2 {
        if c.on_a.w != [0.0; 2] {
            return c.point(&self.x);
        }
        let m = &self.model;
        let body = &m.bodies[m.elem_body[c.a as usize] as usize];
        let en = &m.elem_nodes[c.a as usize];
        let centre = (self.x[en[0] as usize] + self.x[en[1] as usize] + self.x[en[2] as usize]) / 3.0;
        centre - (body.radius - 0.5 * c.depth) * c.normal
    }

    /// Total contact force on `body` at the last step (N) and the number of its contact
    /// points with other bodies and with obstacles.
    pub fn body_contact_force(&self, body: usize) -> (Vec2, usize, usize) {
        let m = &self.model;
        let (mut f, mut with_bodies, mut with_obstacles) = (Vec2::zeros(), 0, 0);
        for c in self.contacts() {
            let on_a = m.elem_body[c.a as usize] as usize == body;
            let obstacle = c.b & OBSTACLE_BIT != 0;
            let on_b = !obstacle && m.elem_body[c.b as usize] as usize == body;
            if on_a {
                f += c.force();
            } else if on_b {
                f -= c.force();
            } else {
                continue;
            }
            if obstacle {
                with_obstacles += 1;
            } else {
                with_bodies += 1;
            }
        }
        (f, with_bodies, with_obstacles)
    }

    /// Mass-weighted velocity (m/s) and spin about the centroid (rad/s) of `body`, from its
    /// nodes: `omega = sum m r x v / sum m |r|^2` (exact for a rigid motion).
    pub fn body_motion(&self, body: usize) -> (Vec2, f64) {
        let m = &self.model;
        let c = self.body_centroid(body);
        let (mut p, mut l, mut j) = (Vec2::zeros(), 0.0, 0.0);
        for &n in m.body_nodes(body) {
            let (mass, r, v) = (m.mass[n as usize], self.x[n as usize] - c, self.v[n as usize]);
            p += mass * v;
            l += mass * cross(r, v);
            j += mass * r.norm_squared();
        }
        (p / m.bodies[body].mass, if j > 0.0 { l / j } else { 0.0 })
    }

    /// Force exerted by the bodies on each obstacle at the last step, N.
    pub fn reactions(&self) -> &[Vec2] {
        &self.contact.reactions
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Counters and phase times.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Rigid body states, in body order of the rigid bodies.
    pub fn rigid_states(&self) -> &[RigidState] {
        &self.rigid.states
    }

    /// Bytes the engine holds for this simulation, by part (the allocations of its
    /// arrays; the thread pool and the process are not counted): the model, the node
    /// state (positions, velocities, forces, masses, kinds), the element stage, the
    /// contact shapes and bodies, the Verlet list, its grid, the contacts' friction and
    /// overlap history, the contact points, and
    /// the rest (ledger history, rigid bodies, integrator and obstacle buffers).
    pub fn memory(&self) -> Vec<(&'static str, usize)> {
        let e = &self.elements;
        let c = &self.contact;
        let l = &self.ledger;
        let (pairs, grid) = c.broad.memory();
        let history: usize = c.out.iter().map(|o| bytes(&o.hist) + bytes(&o.hist_prev)).sum();
        let points: usize = c.out.iter().map(|o| bytes(&o.points) + bytes(&o.on_disks) + bytes(&o.on_obstacles)).sum::<usize>() + bytes(&c.out);
        vec![
            ("model", self.model.memory()),
            (
                "node state",
                bytes(&self.x) + bytes(&self.v) + bytes(&self.x_next) + bytes(&self.v_next) + bytes(&self.node_force) + bytes(&self.inv_mass)
                    + bytes(&self.node_kind) + bytes(&self.node_constraint) + bytes(&self.node_offset),
            ),
            ("elements", bytes(&e.deformable) + bytes(&e.slot_force) + bytes(&e.slot_visc) + bytes(&e.quad_hg_visc) + bytes(&e.tri_sums) + bytes(&e.quad_sums)),
            (
                "contact shapes and forces",
                bytes(&c.shapes) + bytes(&c.shape_info) + bytes(&c.shape_body) + bytes(&c.body_info) + bytes(&c.body_damping) + bytes(&c.node_damping)
                    + bytes(&c.node_friction) + bytes(&c.contact_rows) + bytes(&c.laws) + bytes(&c.obstacle_laws) + bytes(&c.obstacle_now),
            ),
            ("Verlet list", pairs),
            ("contact history", history),
            ("grid", grid),
            ("contact points", points),
            (
                "ledger, rigid bodies, the rest",
                bytes(&l.history) + bytes(&l.ledger_blocks) + bytes(&l.ledger_sums) + self.rigid.memory() + bytes(&self.integrator.node_sums)
                    + bytes(&self.integrator.body_accel) + bytes(&c.reactions) + bytes(&c.obstacle_friction),
            ),
        ]
    }

    /// Skin distance of the Verlet list, m.
    pub fn skin(&self) -> f64 {
        self.contact.broad.skin
    }
}
