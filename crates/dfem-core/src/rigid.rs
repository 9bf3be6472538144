//! Rigid bodies: the motion of each (centre of mass, velocity, angle and spin at half
//! steps), updated in parallel every step from the forces on its nodes; the solver's
//! node pass then places their nodes from each body's new state and the nodes'
//! reference offsets. Which bodies are rigid may change during a run
//! (`Simulation::set_rigid`).

use rayon::prelude::*;

use crate::error::{Failure, FailureKind};
use crate::math::{Vec2, cross};
use crate::model::Model;

/// Rigid bodies per parallel task of the update.
const CHUNK: usize = 256;

/// Motion of a rigid body: centre of mass, its velocity, angle and spin (at half steps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RigidState {
    /// Centre of mass, m.
    pub centre: Vec2,
    /// Velocity of the centre, m/s.
    pub velocity: Vec2,
    /// Rotation from the reference configuration, rad.
    pub angle: f64,
    /// Angular velocity, rad/s.
    pub spin: f64,
}

/// What one update contributes to the energy ledger, J (old and new half-step velocities).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RigidWork {
    pub kinetic: f64,
    pub gravity: [f64; 2],
    pub external: [f64; 2],
}

#[derive(Clone, Copy, Debug, Default)]
struct ChunkSum {
    work: RigidWork,
    failure: Option<Failure>,
}

/// The rigid bodies of a simulation, in body order.
#[derive(Clone, Debug, Default)]
pub(crate) struct RigidBodies {
    /// Body index of each rigid body, ascending.
    pub bodies: Vec<u32>,
    /// Index into `states` of each body (`u32::MAX` if deformable).
    pub index: Vec<u32>,
    /// Their motion.
    pub states: Vec<RigidState>,
    /// Cosine and sine of each one's angle after the last update.
    pub rot: Vec<[f64; 2]>,
    sums: Vec<ChunkSum>,
}

impl RigidBodies {
    /// Bytes held by the rigid bodies' arrays.
    pub fn memory(&self) -> usize {
        use crate::resources::bytes;
        bytes(&self.bodies) + bytes(&self.index) + bytes(&self.states) + bytes(&self.rot) + bytes(&self.sums)
    }

    /// The rigid bodies of `model` (its flags), at rest at their reference centroids.
    pub fn new(model: &Model) -> Self {
        let mut r = Self { index: vec![u32::MAX; model.bodies.len()], ..Default::default() };
        r.rebuild(model, &vec![None; model.bodies.len()]);
        r
    }

    /// Rebuilds the lists from the model's flags; `states[b]` is body `b`'s motion
    /// (`None`: at rest at its reference centroid).
    pub fn rebuild(&mut self, model: &Model, states: &[Option<RigidState>]) {
        self.bodies.clear();
        self.states.clear();
        self.index.fill(u32::MAX);
        for (b, body) in model.bodies.iter().enumerate() {
            if body.rigid {
                self.index[b] = self.bodies.len() as u32;
                self.bodies.push(b as u32);
                self.states.push(states[b].unwrap_or(RigidState { centre: body.centroid0, ..Default::default() }));
            }
        }
        self.rot.resize(self.states.len(), [1.0, 0.0]);
        self.sums.resize(self.states.len().div_ceil(CHUNK), ChunkSum::default());
    }

    /// Each body's motion by body index (`None` for deformable bodies).
    pub fn by_body(&self, n_bodies: usize) -> Vec<Option<RigidState>> {
        let mut out = vec![None; n_bodies];
        for (k, &b) in self.bodies.iter().enumerate() {
            out[b as usize] = Some(self.states[k]);
        }
        out
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// One step of every body under the node forces `f` (N) at positions `x` (m), gravity
    /// `g` and per-body accelerations `accel` (m/s²), step `dt` (s); with `ledger`, the
    /// work terms are summed (read them with [`Self::work`]). In parallel over chunks.
    #[allow(clippy::too_many_arguments)]
    pub fn update(&mut self, model: &Model, x: &[Vec2], f: &[Vec2], g: Vec2, accel: Option<&[Vec2]>, dt: f64, ledger: bool) {
        let bodies = &self.bodies;
        self.states.par_chunks_mut(CHUNK).zip(self.rot.par_chunks_mut(CHUNK)).zip(self.sums.par_iter_mut()).enumerate().for_each(
            |(ci, ((states, rots), s))| {
                *s = ChunkSum::default();
                for (j, (st, cs)) in states.iter_mut().zip(rots.iter_mut()).enumerate() {
                    let b = bodies[ci * CHUNK + j] as usize;
                    let body = &model.bodies[b];
                    let load = accel.map_or(Vec2::zeros(), |a| a[b]);
                    let mut force = body.mass * (g + load);
                    let mut torque = 0.0;
                    for &n in model.body_nodes(b) {
                        force += f[n as usize];
                        torque += cross(x[n as usize] - st.centre, f[n as usize]);
                    }
                    let velocity = st.velocity + dt * force / body.mass;
                    let spin = st.spin + dt * torque / body.inertia;
                    let centre = st.centre + dt * velocity;
                    let angle = st.angle + dt * spin;
                    if !(centre.x.is_finite() && centre.y.is_finite() && spin.is_finite()) && s.failure.is_none() {
                        s.failure = Some(Failure {
                            kind: FailureKind::NonFinite,
                            element: None,
                            node: Some(model.body_nodes(b)[0] as usize),
                            quantity: "rigid body motion",
                            value: f64::NAN,
                            limit: f64::NAN,
                        });
                    }
                    if ledger {
                        let w = &mut s.work;
                        w.kinetic += 0.5 * body.mass * st.velocity.dot(&velocity) + 0.5 * body.inertia * st.spin * spin;
                        w.gravity[0] += dt * body.mass * g.dot(&st.velocity);
                        w.gravity[1] += dt * body.mass * g.dot(&velocity);
                        w.external[0] += dt * body.mass * load.dot(&st.velocity);
                        w.external[1] += dt * body.mass * load.dot(&velocity);
                    }
                    let (sin, cos) = angle.sin_cos();
                    *cs = [cos, sin];
                    *st = RigidState { centre, velocity, angle, spin };
                }
            },
        );
    }

    /// The last update's ledger terms summed in chunk order (reproducible for any thread
    /// count), or its first failure.
    pub fn work(&self) -> Result<RigidWork, Failure> {
        let mut t = RigidWork::default();
        for s in &self.sums {
            if let Some(f) = s.failure {
                return Err(f);
            }
            t.kinetic += s.work.kinetic;
            for k in 0..2 {
                t.gravity[k] += s.work.gravity[k];
                t.external[k] += s.work.external[k];
            }
        }
        Ok(t)
    }

    /// Position (m) and velocity (m/s) of a node of rigid body `k` (index into `states`)
    /// whose reference offset from the body's centroid is `offset` (m).
    #[inline]
    pub fn node_motion(&self, k: usize, offset: Vec2) -> (Vec2, Vec2) {
        let ([c, s], st) = (self.rot[k], &self.states[k]);
        let off = Vec2::new(c * offset.x - s * offset.y, s * offset.x + c * offset.y);
        (st.centre + off, st.velocity + st.spin * Vec2::new(-off.y, off.x))
    }
}
