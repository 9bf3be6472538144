//! The simulation: state, the effect pipeline of one explicit step, and the
//! accessors the Python face reads.
//!
//! One step at time `t_n` (central difference, velocities at half steps):
//! 1. element forces at `x_n` (parallel over elements, per-element blocks);
//! 2. gather of the blocks per node (deterministic for any thread count);
//! 3. contact shapes, Verlet list rebuilt only when something moved more than half the skin;
//! 4. narrow phase and force law per candidate pair (parallel), friction history updated;
//! 5. contact forces added to the nodes in pair order (serial, so sums are reproducible);
//! 6. `v_{n+1/2} = v_{n-1/2} + dt a_n`, `x_{n+1} = x_n + dt v_{n+1/2}` into spare buffers,
//!    checked (finite, speed), rigid bodies and prescribed velocities applied;
//! 7. the energy ledger (work by the trapezoid rule with both half-step velocities);
//! 8. commit (swap buffers). A failure before the commit leaves the state at step n.

use std::time::Instant;

use rayon::prelude::*;

use crate::config::Config;
use crate::contact::broad_phase::{BroadPhase, BuildInput};
use crate::contact::law::{PairLaw, damping_ratio_for_restitution};
use crate::contact::pipeline::{BodyInfo, ChunkOut, NarrowContext, ObstacleNow, ShapeInfo};
use crate::contact::{ContactPoint, NodeWeights, OBSTACLE_BIT, Pair, Polygon};
use crate::element::quad4::Quad4;
use crate::element::tri3::Tri3;
use crate::element::{ElementOptions, bulk_viscosity_dt_factor};
use crate::energy::{Accumulators, Energies, EnergyRecord};
use crate::error::{Failure, FailureKind, InputError, SimError};
use crate::load::{BodyLoad, NodeConstraint, Schedule};
use crate::math::{Vec2, cross, rotation};
use crate::model::Model;
use crate::obstacle::{Obstacle, ObstacleShape};
pub use crate::rigid::RigidState;
use crate::rigid::RigidBodies;
use crate::time_step::{StableStep, contact_estimate, resolution_estimate, rigid_point_mass};

/// Elements per parallel task: a 1,500-grain bed makes six, so both threads of a
/// laptop have work (at about 25 ns per element, a task is still ~6 us of work).
const ELEM_CHUNK: usize = 256;
/// Nodes (or bodies) per parallel task.
const NODE_CHUNK: usize = 1024;
const PAIR_CHUNK: usize = 256;

const FREE: u8 = 0;
const RIGID: u8 = 1;
const CONSTRAINED: u8 = 2;

/// Wall time spent per phase, s (for the benchmarks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Element forces and the per-node gather.
    pub elements: f64,
    /// Contact shapes and Verlet-list rebuilds.
    pub broad_phase: f64,
    /// Manifolds and the force law.
    pub narrow_phase: f64,
    /// Contact force scatter.
    pub scatter: f64,
    /// Time integration and checks.
    pub integration: f64,
    /// Energy ledger passes.
    pub ledger: f64,
}

/// Counters of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Candidate pairs in the Verlet list.
    pub pairs: usize,
    /// Active contact points at the last step.
    pub contact_points: usize,
    /// Verlet-list builds so far.
    pub builds: u64,
    /// Deepest overlap seen at the last step, m.
    pub max_depth: f64,
    /// Deepest overlap seen over the run, m.
    pub max_depth_run: f64,
    /// Deepest overlap over the run as a fraction of the smaller element's inradius.
    pub max_depth_fraction_run: f64,
    /// Wall time per phase, s.
    pub times: PhaseTimes,
}

#[derive(Clone, Copy, Debug, Default)]
struct ElemSum {
    strain: f64,
    hourglass: f64,
    failure: Option<Failure>,
}

#[derive(Clone, Copy, Debug, Default)]
struct NodeSum {
    kinetic: f64,
    gravity: [f64; 2],
    external: [f64; 2],
    v2max: f64,
    failure: Option<Failure>,
}

/// An explicit dynamic simulation of a [`Model`].
pub struct Simulation {
    model: Model,
    config: Config,
    gravity: Schedule,
    body_loads: Vec<BodyLoad>,
    constraints: Vec<NodeConstraint>,
    node_kind: Vec<u8>,
    node_constraint: Vec<u32>,
    elem_deformable: Vec<bool>,
    obstacles: Vec<Obstacle>,
    laws: Vec<PairLaw>,
    obstacle_laws: Vec<PairLaw>,
    shape_body: Vec<u32>,
    shape_info: Vec<ShapeInfo>,
    body_info: Vec<BodyInfo>,
    shapes: Vec<Polygon>,
    obstacle_now: Vec<ObstacleNow>,
    broad: BroadPhase,
    out: Vec<ChunkOut>,
    n_out: usize,
    x: Vec<Vec2>,
    v: Vec<Vec2>,
    x_next: Vec<Vec2>,
    v_next: Vec<Vec2>,
    time: f64,
    step: u64,
    /// Reference offset of each node from its body's centroid, m (places rigid bodies'
    /// nodes; empty until a body is rigid).
    node_offset: Vec<Vec2>,
    /// Each body's polar moment as the model built it, kg m².
    inertia0: Vec<f64>,
    rigid: RigidBodies,
    slot_force: Vec<Vec2>,
    slot_visc: Vec<Vec2>,
    quad_hg_visc: Vec<Vec2>,
    node_force: Vec<Vec2>,
    inv_mass: Vec<f64>,
    /// The dashpots' force on each body (N) and torque about its centre (N m) this step.
    body_damping: Vec<(Vec2, f64)>,
    /// Those forces spread over the nodes (see `contact::damping`), N.
    node_damping: Vec<Vec2>,
    /// The friction forces (their couples included) on each node this step, N: the
    /// ledger's friction work is their power, with no second pass over the contacts.
    node_friction: Vec<Vec2>,
    /// The friction forces on each obstacle this step, N (the same for obstacles).
    obstacle_friction: Vec<Vec2>,
    /// Per block of nodes, the ledger's friction work with the old and new half-step
    /// velocities and the dashpots' work with the new ones, J.
    ledger_blocks: Vec<[f64; 3]>,
    /// Per node, the Gershgorin row sum of the contact stiffness `M^-1/2 K_c M^-1/2`
    /// at the last step before a step update (1/s^2), for the contact limit.
    contact_rows: Vec<f64>,
    /// The contact limit of one contact between the two lightest nodes, s (a floor).
    contact_single: f64,
    /// The contact limit from the contact rows at the last step before a step update, s.
    contact_dynamic: f64,
    tri_sums: Vec<ElemSum>,
    ledger_sums: Vec<[f64; 2]>,
    quad_sums: Vec<ElemSum>,
    node_sums: Vec<NodeSum>,
    body_accel: Vec<Vec2>,
    dt: f64,
    stable: StableStep,
    stable0: f64,
    acc: Accumulators,
    last: Energies,
    history: Vec<EnergyRecord>,
    /// Steps between history records: `ledger_interval`, doubled at each decimation.
    history_stride: u64,
    reactions: Vec<Vec2>,
    /// Upper bound of any node's displacement since the last list build, m.
    max_disp: f64,
    spring_energy: f64,
    /// The dashpots' work this step with the old half-step velocities, J (from the scatter).
    damping_work_old: f64,
    stats: Stats,
    prepared: bool,
    pool: std::sync::Arc<rayon::ThreadPool>,
}

/// Reference offset of each node from its body's centroid, m.
fn node_offsets(model: &Model) -> Vec<Vec2> {
    (0..model.x0.len()).map(|n| model.x0[n] - model.bodies[model.node_body[n] as usize].centroid0).collect()
}

/// The share of a node of mass `mass` (kg) at `x` (m) in a force `f` (N) and torque `tau`
/// (N m) on its body, spread as a rigid motion: `m (f / M + tau / J perp(x - c))`, N.
#[inline(always)]
fn rigid_share(mass: f64, x: Vec2, body: &BodyInfo, f: Vec2, tau: f64) -> Vec2 {
    let rot = if body.polar > 0.0 { tau / body.polar } else { 0.0 };
    mass * (f * body.inv_mass + rot * crate::math::perp(x - body.centre))
}

/// Modulus of a contact pair: the harmonic mean; a rigid obstacle (infinite) takes the other's.
fn pair_modulus(a: f64, b: f64) -> f64 {
    if a.is_infinite() {
        return b;
    }
    if b.is_infinite() {
        return a;
    }
    2.0 * a * b / (a + b)
}

impl Simulation {
    /// A simulation of `model` at rest at its reference configuration, with
    /// gravity `(0, -9.81)` m/s² and no obstacles.
    pub fn new(model: Model, config: Config) -> Result<Self, InputError> {
        config.validate()?;
        if (model.thickness - config.thickness).abs() > 0.0 {
            return Err(InputError::new(format!(
                "config.thickness = {} differs from the model's {}: build the model with the same config",
                config.thickness, model.thickness
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(config.threads)
            .build()
            .map(std::sync::Arc::new)
            .map_err(|e| InputError::new(format!("config.threads = {}: cannot start the thread pool ({e})", config.threads)))?;
        let nn = model.x0.len();
        let ne = model.n_elements();
        let mut node_kind = vec![FREE; nn];
        for body in model.bodies.iter().filter(|b| b.rigid) {
            for &n in &body.nodes {
                node_kind[n as usize] = RIGID;
            }
        }
        let rigid = RigidBodies::new(&model);
        let elem_deformable = (0..ne).map(|e| !model.bodies[model.elem_body[e] as usize].rigid).collect();
        let shape_body: Vec<u32> = model.colliders.iter().map(|c| c.body).collect();
        let shape_info: Vec<ShapeInfo> = model
            .colliders
            .iter()
            .map(|c| {
                let inradius = if c.disk { model.bodies[c.body as usize].radius } else { model.elem_inradius[c.element as usize] };
                ShapeInfo { inradius, material: model.bodies[c.body as usize].material, element: c.element, body: c.body }
            })
            .collect();
        let body_info: Vec<BodyInfo> = model
            .bodies
            .iter()
            .map(|b| BodyInfo { inv_mass: 1.0 / b.mass, inv_inertia: 1.0 / b.inertia, centre: b.centroid0, rigid: b.rigid, ..Default::default() })
            .collect();
        let skin = config.skin.unwrap_or_else(|| {
            // 0.1 x the median element size, taken as 4 inradii (3.5 mm for the 3 mm right triangle).
            let mut s: Vec<f64> = model.elem_inradius.clone();
            s.sort_by(f64::total_cmp);
            0.1 * 4.0 * s[s.len() / 2]
        });
        let n_shapes = model.colliders.len();
        let nt = model.tris.len();
        let nq = model.quads.len();
        let nb = model.bodies.len();
        let x = model.x0.clone();
        let mut sim = Simulation {
            gravity: Schedule::constant(Vec2::new(0.0, -9.81)),
            body_loads: vec![],
            constraints: vec![],
            node_kind,
            node_constraint: vec![u32::MAX; nn],
            elem_deformable,
            obstacles: vec![],
            laws: vec![],
            obstacle_laws: vec![],
            shape_body,
            shape_info,
            body_info,
            shapes: vec![Polygon::default(); n_shapes],
            obstacle_now: vec![],
            broad: BroadPhase::new(skin),
            out: vec![],
            n_out: 0,
            x_next: x.clone(),
            v: vec![Vec2::zeros(); nn],
            v_next: vec![Vec2::zeros(); nn],
            x,
            time: 0.0,
            step: 0,
            node_offset: if rigid.is_empty() { vec![] } else { node_offsets(&model) },
            inertia0: model.bodies.iter().map(|b| b.inertia).collect(),
            rigid,
            slot_force: vec![Vec2::zeros(); model.n_slots()],
            slot_visc: vec![Vec2::zeros(); model.n_slots()],
            quad_hg_visc: vec![Vec2::zeros(); 4 * nq],
            node_force: vec![Vec2::zeros(); nn],
            inv_mass: model.mass.iter().map(|m| 1.0 / m).collect(),
            body_damping: vec![(Vec2::zeros(), 0.0); nb],
            node_damping: vec![Vec2::zeros(); nn],
            node_friction: vec![Vec2::zeros(); nn],
            obstacle_friction: vec![],
            ledger_blocks: vec![[0.0; 3]; nn.div_ceil(NODE_CHUNK)],
            contact_rows: vec![0.0; nn],
            contact_single: f64::INFINITY,
            contact_dynamic: f64::INFINITY,
            tri_sums: vec![ElemSum::default(); nt.div_ceil(ELEM_CHUNK)],
            ledger_sums: vec![[0.0; 2]; (nt + nq).div_ceil(ELEM_CHUNK)],
            quad_sums: vec![ElemSum::default(); nq.div_ceil(ELEM_CHUNK)],
            node_sums: vec![NodeSum::default(); nn.div_ceil(NODE_CHUNK)],
            body_accel: vec![Vec2::zeros(); nb],
            dt: 0.0,
            stable: StableStep::default(),
            stable0: 0.0,
            acc: Accumulators::new(),
            last: Energies::default(),
            history: vec![],
            history_stride: config.ledger_interval as u64,
            reactions: vec![],
            max_disp: 0.0,
            spring_energy: 0.0,
            damping_work_old: 0.0,
            stats: Stats::default(),
            prepared: false,
            pool,
            model,
            config,
        };
        sim.prepare()?;
        Ok(sim)
    }

    // ----- set-up -----------------------------------------------------------

    /// Sets gravity as a schedule of acceleration, m/s².
    pub fn set_gravity(&mut self, schedule: Schedule) {
        self.gravity = schedule;
    }

    /// Adds an obstacle; returns its index.
    pub fn add_obstacle(&mut self, o: Obstacle) -> Result<usize, InputError> {
        if let Some(i) = o.interaction {
            i.validate(&format!("obstacle '{}'.interaction", o.name))?;
        }
        self.obstacles.push(o);
        self.reactions.push(Vec2::zeros());
        self.prepared = false;
        self.broad.builds = 0;
        if let Err(e) = self.prepare() {
            // Refused (e.g. its contact lowers the critical step below a fixed dt): undo.
            self.obstacles.pop();
            self.reactions.pop();
            self.prepare()?;
            return Err(e);
        }
        Ok(self.obstacles.len() - 1)
    }

    /// Sets the velocity schedule (m/s) of obstacle `i`.
    pub fn set_obstacle_velocity(&mut self, i: usize, velocity: Schedule) -> Result<(), InputError> {
        let n = self.obstacles.len();
        let o = self.obstacles.get_mut(i).ok_or_else(|| InputError::new(format!("obstacle index {i}: must be in [0, {n})")))?;
        o.velocity = velocity;
        self.broad.builds = 0;
        Ok(())
    }

    /// Adds a body acceleration over a time window (the launch impulse).
    pub fn add_body_load(&mut self, l: BodyLoad) -> Result<(), InputError> {
        let nb = self.model.bodies.len();
        if l.body as usize >= nb {
            return Err(InputError::new(format!("body_load.body = {}: must be in [0, {nb})", l.body)));
        }
        if !(l.acceleration.x.is_finite() && l.acceleration.y.is_finite() && l.start.is_finite() && l.end.is_finite() && l.end > l.start) {
            return Err(InputError::new("body_load: acceleration and window must be finite, with end > start"));
        }
        self.body_loads.push(l);
        Ok(())
    }

    /// Prescribes the velocity of some degrees of freedom of a node.
    pub fn add_constraint(&mut self, c: NodeConstraint) -> Result<(), InputError> {
        let nn = self.x.len();
        let n = c.node as usize;
        if n >= nn {
            return Err(InputError::new(format!("constraint.node = {n}: must be in [0, {nn})")));
        }
        if self.node_kind[n] == RIGID {
            return Err(InputError::new(format!("constraint.node = {n}: belongs to a rigid body, which cannot be constrained per node")));
        }
        if !(c.velocity.x.is_finite() && c.velocity.y.is_finite()) {
            return Err(InputError::new("constraint.velocity: must be finite"));
        }
        self.node_kind[n] = CONSTRAINED;
        self.node_constraint[n] = self.constraints.len() as u32;
        self.constraints.push(c);
        if c.fix_x {
            self.v[n].x = c.velocity.x;
        }
        if c.fix_y {
            self.v[n].y = c.velocity.y;
        }
        self.v_next[n] = self.v[n];
        Ok(())
    }

    /// Sets the velocity of every node of `body` to a rigid motion: centroid
    /// velocity `v` (m/s) and spin `omega` (rad/s, counter-clockwise) about the current centroid.
    pub fn set_body_velocity(&mut self, body: usize, v: Vec2, omega: f64) -> Result<(), InputError> {
        let nb = self.model.bodies.len();
        if body >= nb {
            return Err(InputError::new(format!("body = {body}: must be in [0, {nb})")));
        }
        if !(v.x.is_finite() && v.y.is_finite() && omega.is_finite()) {
            return Err(InputError::new("body velocity: must be finite"));
        }
        let b = &self.model.bodies[body];
        let c = self.body_centroid(body);
        for &n in &b.nodes {
            let r = self.x[n as usize] - c;
            self.v[n as usize] = v + omega * Vec2::new(-r.y, r.x);
            self.v_next[n as usize] = self.v[n as usize];
        }
        if let Some(&k) = self.rigid.index.get(body).filter(|&&k| k != u32::MAX) {
            self.rigid.states[k as usize].velocity = v;
            self.rigid.states[k as usize].spin = omega;
        }
        Ok(())
    }

    /// Overwrites node velocities (m/s) of deformable bodies (rigid bodies keep theirs).
    pub fn set_velocities(&mut self, v: &[Vec2]) -> Result<(), InputError> {
        if v.len() != self.v.len() {
            return Err(InputError::new(format!("velocities has {} rows, the model has {} nodes", v.len(), self.v.len())));
        }
        if let Some(i) = v.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(InputError::new(format!("velocities[{i}]: must be finite")));
        }
        for (i, p) in v.iter().enumerate() {
            if self.node_kind[i] != RIGID {
                self.v[i] = *p;
                self.v_next[i] = *p;
            }
        }
        Ok(())
    }

    /// Overwrites node positions (m) of deformable bodies (rigid bodies keep theirs);
    /// the Verlet list is rebuilt at the next step.
    pub fn set_positions(&mut self, x: &[Vec2]) -> Result<(), InputError> {
        if x.len() != self.x.len() {
            return Err(InputError::new(format!("positions has {} rows, the model has {} nodes", x.len(), self.x.len())));
        }
        if let Some(i) = x.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(InputError::new(format!("positions[{i}]: must be finite")));
        }
        for (i, p) in x.iter().enumerate() {
            if self.node_kind[i] != RIGID {
                self.x[i] = *p;
            }
        }
        self.broad.builds = 0;
        Ok(())
    }

    /// Makes `bodies` rigid (`rigid = true`) or deformable from the next step on,
    /// keeping their motion. A body made rigid takes the rigid motion that best fits
    /// its nodes: centre of mass and momentum exact, the rotation that best maps its
    /// reference shape onto the current one (`atan2(sum m o x r, sum m o . r)`), the
    /// spin that keeps its angular momentum (`sum m r x v / sum m |o|^2`); its nodes are
    /// moved onto that motion and its elastic strain is dropped. A rigid body made deformable starts unstrained (the
    /// element laws are invariant under rotation) with its nodes' rigid velocities.
    /// Contact history is kept. The stable step is re-estimated.
    ///
    /// A body made rigid moves with the polar moment of its lumped masses, `sum m |o|^2`
    /// (for a one-triangle grain 4 times its polygon's exact moment): the rigid body is
    /// the rigid limit of the deformable one, and momentum, angular momentum and kinetic
    /// energy are continuous across the switch. (A body declared rigid in the model keeps
    /// its polygon's exact moment; a body made deformable gets the model's moment back
    /// for the dashpot's sizing.)
    pub fn set_rigid(&mut self, bodies: &[usize], rigid: bool) -> Result<(), InputError> {
        let nb = self.model.bodies.len();
        for &b in bodies {
            if b >= nb {
                return Err(InputError::new(format!("rigid body index {b}: must be in [0, {nb})")));
            }
            if !rigid && self.model.bodies[b].radius > 0.0 {
                return Err(InputError::new(format!("body {b} is a disk grain: a disk grain is always rigid")));
            }
            let constrained = self.model.bodies[b].nodes.iter().find(|&&n| self.node_kind[n as usize] == CONSTRAINED);
            if let (true, Some(&n)) = (rigid, constrained) {
                return Err(InputError::new(format!(
                    "body {b}: node {n} has a prescribed velocity; a body with constrained nodes cannot be made rigid"
                )));
            }
        }
        let mut states = self.rigid.by_body(nb);
        let before = states.clone();
        let changed: Vec<usize> = bodies.iter().copied().filter(|&b| self.model.bodies[b].rigid != rigid).collect();
        if changed.is_empty() {
            return Ok(());
        }
        let saved = (self.x.clone(), self.v.clone(), self.v_next.clone(), self.stable0, self.stable, self.dt);
        for &b in &changed {
            states[b] = if rigid { Some(self.fitted_rigid_motion(b)) } else { None };
        }
        self.apply_rigid(&changed, rigid, &states);
        self.stable0 = 0.0;
        self.prepared = false;
        if let Err(e) = self.prepare() {
            // Refused (a fixed dt above the new critical step): undone.
            self.apply_rigid(&changed, !rigid, &before);
            (self.x, self.v, self.v_next, self.stable0, self.stable, self.dt) = saved;
            self.update_shapes();
            self.prepared = true;
            return Err(e);
        }
        Ok(())
    }

    /// Sets the rigid flag of `bodies` to `rigid`, rigid ones taking `states` (by body).
    fn apply_rigid(&mut self, bodies: &[usize], rigid: bool, states: &[Option<RigidState>]) {
        let nt = self.model.tris.len();
        for &b in bodies {
            let body = &self.model.bodies[b];
            if let (true, Some(st)) = (rigid, states[b]) {
                let r = rotation(st.angle.cos(), st.angle.sin());
                for &n in &body.nodes {
                    let n = n as usize;
                    let off = r * (self.model.x0[n] - body.centroid0);
                    self.x[n] = st.centre + off;
                    self.v[n] = st.velocity + st.spin * Vec2::new(-off.y, off.x);
                    self.v_next[n] = self.v[n];
                }
                // No stale element forces on a rigid body's nodes.
                for &e in &body.elements {
                    let e = e as usize;
                    let slots = self.model.slot(e, 0)..self.model.slot(e, 0) + self.model.element_len(e);
                    self.slot_force[slots.clone()].fill(Vec2::zeros());
                    self.slot_visc[slots].fill(Vec2::zeros());
                    if e >= nt {
                        self.quad_hg_visc[4 * (e - nt)..4 * (e - nt) + 4].fill(Vec2::zeros());
                    }
                }
            }
            for &n in &body.nodes {
                self.node_kind[n as usize] = if rigid { RIGID } else { FREE };
            }
            for &e in &body.elements {
                self.elem_deformable[e as usize] = !rigid;
            }
            // Rigid: the polar moment of its lumped masses, the one it has as a deformable body.
            // Deformable again: the model's own (as a body built deformable has).
            let inertia = if rigid {
                body.nodes.iter().map(|&n| self.model.mass[n as usize] * (self.model.x0[n as usize] - body.centroid0).norm_squared()).sum()
            } else {
                self.inertia0[b]
            };
            self.body_info[b].rigid = rigid;
            self.body_info[b].inv_inertia = 1.0 / inertia;
            self.model.bodies[b].rigid = rigid;
            self.model.bodies[b].inertia = inertia;
        }
        if rigid && self.node_offset.is_empty() {
            self.node_offset = node_offsets(&self.model);
        }
        self.rigid.rebuild(&self.model, states);
        self.update_shapes();
        self.broad.builds = 0;
    }

    /// Sets the contact resolution (steps per contact duration, 0 = off; see
    /// [`crate::time_step`]) from now on, and re-estimates the step.
    pub fn set_contact_resolution(&mut self, steps: f64) -> Result<(), InputError> {
        if !(steps.is_finite() && steps >= 0.0) {
            return Err(InputError::new(format!("contact_resolution = {steps}: must be finite and >= 0")));
        }
        let old = self.config.contact_resolution;
        self.config.contact_resolution = steps;
        self.prepared = false;
        if let Err(e) = self.prepare() {
            self.config.contact_resolution = old;
            self.prepare()?;
            return Err(e);
        }
        Ok(())
    }

    /// The rigid motion that best fits the nodes of `body` now (see [`Self::set_rigid`]).
    fn fitted_rigid_motion(&self, body: usize) -> RigidState {
        let m = &self.model;
        let b = &m.bodies[body];
        let (velocity, _) = self.body_motion(body);
        let centre = self.body_centroid(body);
        let (mut s, mut c, mut l, mut j) = (0.0, 0.0, 0.0, 0.0);
        for &n in &b.nodes {
            let n = n as usize;
            let (o, r) = (m.x0[n] - b.centroid0, self.x[n] - centre);
            s += m.mass[n] * cross(o, r);
            c += m.mass[n] * o.dot(&r);
            l += m.mass[n] * cross(r, self.v[n] - velocity);
            j += m.mass[n] * o.norm_squared();
        }
        // The spin keeps the angular momentum about the centre on the reference shape.
        RigidState { centre, velocity, angle: s.atan2(c), spin: l / j }
    }

    /// Whether each body is rigid now.
    pub fn rigid_flags(&self) -> Vec<bool> {
        self.model.bodies.iter().map(|b| b.rigid).collect()
    }

    /// Sets one node velocity without any check: only for failure-injection tests.
    #[doc(hidden)]
    pub fn inject_velocity_unchecked(&mut self, node: usize, v: Vec2) {
        self.v[node] = v;
        self.v_next[node] = v;
    }

    /// Nodal forces of the last step (internal and contact, without gravity and loads), N.
    pub fn node_forces(&self) -> &[Vec2] {
        &self.node_force
    }

    /// Mass-weighted centroid of `body` now, m.
    pub fn body_centroid(&self, body: usize) -> Vec2 {
        let b = &self.model.bodies[body];
        let mut c = Vec2::zeros();
        for &n in &b.nodes {
            c += self.model.mass[n as usize] * self.x[n as usize];
        }
        c / b.mass
    }

    /// Contact laws, the first stable increment, the user step check.
    fn prepare(&mut self) -> Result<(), InputError> {
        let m = &self.model;
        let cfg = &self.config;
        let nm = m.materials.len();
        let rows = nm + 1;
        let t = m.thickness;
        let law_of = |ea: f64, eb: f64, it: crate::material::Interaction| {
            let kn = cfg.penalty_scale * 0.1 * pair_modulus(ea, eb) * t;
            PairLaw {
                kn,
                kt: cfg.tangential_stiffness_ratio * kn,
                friction: it.friction,
                damping_ratio: damping_ratio_for_restitution(it.restitution),
            }
        };
        let modulus = |i: usize| if i < nm { m.materials[i].youngs_modulus } else { f64::INFINITY };
        self.laws = (0..rows * rows).map(|k| law_of(modulus(k / rows), modulus(k % rows), m.interactions.get(k / rows, k % rows))).collect();
        self.obstacle_laws = self
            .obstacles
            .iter()
            .flat_map(|o| {
                (0..nm).map(move |mat| law_of(modulus(mat), f64::INFINITY, o.interaction.unwrap_or(m.interactions.get(mat, nm))))
            })
            .collect();
        // Contact estimate: the smallest mass a contact point moves, stiffest law in use:
        // the lumped mass of a contact node of a deformable body, the effective mass at its
        // farthest point for a rigid one.
        let mut m_min = f64::INFINITY;
        for c in &m.colliders {
            let body = &m.bodies[c.body as usize];
            if body.rigid {
                let r2 = body.nodes.iter().map(|&n| (m.x0[n as usize] - body.centroid0).norm_squared()).fold(0.0, f64::max);
                m_min = m_min.min(rigid_point_mass(body.mass, body.inertia, r2));
            } else {
                let len = if c.segment { 2 } else { m.element_len(c.element as usize) };
                for &n in &c.nodes[..len] {
                    m_min = m_min.min(m.mass[n as usize]);
                }
            }
        }
        let used: Vec<bool> = (0..nm).map(|i| self.shape_info.iter().any(|s| s.material as usize == i)).collect();
        let mut kn = 0.0f64;
        for a in 0..nm {
            for b in 0..nm {
                if used[a] && used[b] {
                    kn = kn.max(self.laws[a * rows + b].kn);
                }
            }
        }
        for (k, l) in self.obstacle_laws.iter().enumerate() {
            if used[k % nm] {
                kn = kn.max(l.kn);
            }
        }
        // The bodies' dashpot is capped so that it cannot reverse an approach; the local
        // one (on the nodes' ringing) shortens the contact's limit by sqrt(1 + z^2) - z.
        let zl = if cfg.effects.contact_damping { cfg.local_damping } else { 0.0 };
        let dt_contact = if m.colliders.is_empty() { f64::INFINITY } else { contact_estimate(m_min, kn) * ((1.0 + zl * zl).sqrt() - zl) };
        self.contact_single = dt_contact;
        let m_body = m.colliders.iter().map(|c| m.bodies[c.body as usize].mass).fold(f64::INFINITY, f64::min);
        let resolution = resolution_estimate(m_body, kn, cfg.contact_resolution);
        let (dt_e, idx) = self.element_estimate();
        self.stable = StableStep::new(dt_e, idx, dt_contact, resolution);
        if self.stable0 == 0.0 {
            self.stable0 = self.stable.critical;
        }
        if !self.stable.critical.is_finite() && cfg.dt_fixed.is_none() {
            return Err(InputError::new(
                "no stable increment can be estimated (every body is rigid and nothing is in contact): give config.dt",
            ));
        }
        self.dt = match cfg.dt_fixed {
            Some(dt) => {
                if dt > self.stable.critical && !cfg.dt_force {
                    return Err(InputError::new(format!(
                        "config.dt = {dt:.4e} s is above the critical step {:.4e} s (element {:.4e} s, contact {:.4e} s): use dt <= {:.4e} s, or set dt_force to run anyway",
                        self.stable.critical, self.stable.element, self.stable.contact, self.stable.critical
                    )));
                }
                dt
            }
            None => cfg.dt_safety * self.stable.limit(),
        };
        if !(self.dt >= cfg.dt_min) {
            // A zero, non-finite or vanishing step would run forever without moving.
            let (e, b) = match self.stable.element_index {
                Some(e) => (format!(", set by element {e}"), format!(" (body {})", m.elem_body[e])),
                None => (String::new(), String::new()),
            };
            return Err(InputError::new(format!(
                "time_step_collapse: the time step {:.4e} s is below the floor config.dt_min = {:.1e} s (element limit {:.4e} s{e}{b}, contact limit {:.4e} s): check the materials' moduli and densities and the grains' shapes (a sliver or a nanometre grain), or lower config.dt_min",
                self.dt, cfg.dt_min, self.stable.element, self.stable.contact
            )));
        }
        self.prepared = true;
        Ok(())
    }

    /// Element estimate of the stable increment at the current positions.
    fn element_estimate(&self) -> (f64, Option<usize>) {
        let m = &self.model;
        let x = &self.x;
        let factor = if self.config.effects.bulk_viscosity { bulk_viscosity_dt_factor(self.config.bulk_viscosity_linear) } else { 1.0 };
        let nt = m.tris.len();
        let best = |a: (f64, usize), b: (f64, usize)| if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a };
        let (dt, e) = self.pool.install(|| {
            let tri = m.tris.par_iter().enumerate().filter(|(e, _)| self.elem_deformable[*e]).map(|(e, t)| {
                let xe = t.nodes.map(|n| x[n as usize]);
                (Tri3::stable_time_step(&xe, &m.constants[t.material as usize]), e)
            });
            let quad = m.quads.par_iter().enumerate().filter(|(q, _)| self.elem_deformable[nt + *q]).map(|(q, el)| {
                let xe = el.nodes.map(|n| x[n as usize]);
                // The element's own share of the lumped masses (Irons' element-by-element bound).
                let masses = Quad4::lumped_masses(&el.nodes.map(|n| m.x0[n as usize]), m.constants[el.material as usize].density, m.thickness);
                (el.stable_time_step(&xe, &masses, &m.constants[el.material as usize], m.thickness), nt + q)
            });
            tri.chain(quad).reduce(|| (f64::INFINITY, usize::MAX), best)
        });
        (dt * factor, if e == usize::MAX { None } else { Some(e) })
    }

    // ----- running ----------------------------------------------------------

    /// Advances `n` steps.
    pub fn step(&mut self, n: u64) -> Result<(), SimError> {
        // Room for this batch's records, never beyond the history's limit.
        let room = (self.config.history_limit as usize + 1).saturating_sub(self.history.len()) as u64;
        let records = if self.config.effects.energy_ledger { (n / self.history_stride + 1).min(room) } else { 0 };
        self.history.reserve(records as usize);
        // One entry into the pool for the whole batch: the parallel loops inside
        // then run on its workers without a hand-off per loop.
        let pool = std::sync::Arc::clone(&self.pool);
        pool.install(|| {
            for _ in 0..n {
                self.step_once()?;
            }
            Ok(())
        })
    }

    /// Advances until the time reaches `t` (s); the last step ends at or just past `t`.
    pub fn run_until(&mut self, t: f64) -> Result<(), SimError> {
        let pool = std::sync::Arc::clone(&self.pool);
        pool.install(|| {
            while self.time < t {
                self.step_once()?;
            }
            Ok(())
        })
    }

    fn fail(&self, f: Failure) -> SimError {
        let body = f
            .element
            .map(|e| self.model.elem_body[e] as usize)
            .or(f.node.map(|n| self.model.node_body[n] as usize));
        SimError { kind: f.kind, step: self.step, time: self.time, element: f.element, body, node: f.node, quantity: f.quantity, value: f.value, limit: f.limit }
    }

    /// One explicit step (see the module documentation); runs inside the pool.
    fn step_once(&mut self) -> Result<(), SimError> {
        debug_assert!(self.prepared);
        if self.step % self.config.dt_update_interval as u64 == 0 && self.step > 0 {
            self.update_time_step()?;
        }
        let dt = self.dt;
        let ledger = self.config.effects.energy_ledger;

        // 1-2. Elements and gather.
        let clock = Instant::now();
        let (strain, hourglass) = self.element_pass().map_err(|f| self.fail(f))?;
        self.gather();
        self.stats.times.elements += clock.elapsed().as_secs_f64();

        // 3. Shapes and the Verlet list.
        let clock = Instant::now();
        self.update_shapes();
        let max_obstacle = self
            .obstacles
            .iter()
            .zip(&self.broad.obstacle_at_build)
            .map(|(o, p)| (o.position(self.time) - p).norm())
            .fold(0.0, f64::max);
        if self.broad.needs_rebuild(self.max_disp, max_obstacle) || self.broad.obstacle_at_build.len() != self.obstacles.len() {
            self.rebuild();
        }
        self.stats.times.broad_phase += clock.elapsed().as_secs_f64();

        // 4. Narrow phase and law.
        let clock = Instant::now();
        self.narrow_phase();
        self.stats.times.narrow_phase += clock.elapsed().as_secs_f64();
        let first = self.out[..self.n_out].iter().find_map(|o| o.failure);
        if let Some(f) = first {
            return Err(self.fail(f));
        }

        // 5. Scatter.
        let clock = Instant::now();
        let contact_elastic = self.scatter();
        self.stats.times.scatter += clock.elapsed().as_secs_f64();

        // 6. Integrate.
        let clock = Instant::now();
        // Work of this step's forces with the old and new half-step velocities.
        let mut work = [Accumulators::default(); 2];
        let kinetic = self.integrate(dt, &mut work).map_err(|f| self.fail(f))?;
        self.stats.times.integration += clock.elapsed().as_secs_f64();

        // 7. Ledger.
        if ledger {
            let clock = Instant::now();
            self.ledger_pass(dt, &mut work);
            let e = self.acc.reading(&work, self.spring_energy, kinetic, strain, hourglass, contact_elastic);
            self.last = e;
            if self.step % self.history_stride == 0 {
                self.history.push(EnergyRecord { step: self.step, time: self.time, energies: e });
                if self.history.len() > self.config.history_limit as usize {
                    self.decimate_history();
                }
            }
            self.stats.times.ledger += clock.elapsed().as_secs_f64();
            let limit = self.config.max_energy_error;
            if limit > 0.0 && e.balance_relative > limit {
                return Err(SimError {
                    kind: FailureKind::EnergyBalance,
                    step: self.step,
                    time: self.time,
                    element: None,
                    body: None,
                    node: None,
                    quantity: "relative energy balance error",
                    value: e.balance_relative,
                    limit,
                });
            }
        }

        // 8. Commit.
        std::mem::swap(&mut self.x, &mut self.x_next);
        std::mem::swap(&mut self.v, &mut self.v_next);
        self.time += dt;
        self.step += 1;
        Ok(())
    }

    fn update_time_step(&mut self) -> Result<(), SimError> {
        let (dt_e, idx) = self.element_estimate();
        // Contact limit: a node in several contacts carries their stiffness together; the
        // largest Gershgorin row of the last step's contacts bounds it (never below the
        // one-contact estimate, which covers contacts still to come).
        self.stable = StableStep::new(dt_e, idx, self.contact_single.min(self.contact_dynamic), self.stable.resolution);
        let floor = (self.config.dt_floor_fraction * self.stable0).max(self.config.dt_min);
        if !(self.stable.critical >= floor) {
            return Err(SimError {
                kind: FailureKind::TimeStepCollapse,
                step: self.step,
                time: self.time,
                element: idx,
                body: idx.map(|e| self.model.elem_body[e] as usize),
                node: None,
                quantity: "stable time increment (s)",
                value: self.stable.critical,
                limit: floor,
            });
        }
        if self.config.dt_fixed.is_none() {
            self.dt = self.config.dt_safety * self.stable.limit();
        }
        Ok(())
    }

    fn element_pass(&mut self) -> Result<(f64, f64), Failure> {
        let m = &self.model;
        let e = &self.config.effects;
        let opts = ElementOptions {
            law: self.config.element_law,
            bulk_linear: self.config.bulk_viscosity_linear,
            bulk_quadratic: self.config.bulk_viscosity_quadratic,
            bulk_viscosity: e.bulk_viscosity,
            hourglass: e.hourglass,
            min_jacobian: self.config.min_jacobian,
        };
        let (x, v) = (&self.x, &self.v);
        let nt = m.tris.len();
        let deformable = &self.elem_deformable;
        let (tri_f, quad_f) = self.slot_force.split_at_mut(3 * nt);
        let (tri_v, quad_v) = self.slot_visc.split_at_mut(3 * nt);
        let quad_h = &mut self.quad_hg_visc;
        let hourglass_damping = e.hourglass && self.config.hourglass_damping > 0.0;
        let (tri_sums, quad_sums) = (&mut self.tri_sums, &mut self.quad_sums);
        self.pool.install(|| {
            tri_f.par_chunks_mut(3 * ELEM_CHUNK).zip(tri_v.par_chunks_mut(3 * ELEM_CHUNK)).zip(tri_sums.par_iter_mut()).enumerate().for_each(
                |(ci, ((fs, vs), sum))| {
                    *sum = ElemSum::default();
                    for k in 0..fs.len() / 3 {
                        let el = ci * ELEM_CHUNK + k;
                        if !deformable[el] {
                            continue;
                        }
                        let t = &m.tris[el];
                        let xe = t.nodes.map(|n| x[n as usize]);
                        let ve = t.nodes.map(|n| v[n as usize]);
                        match t.forces(&xe, &ve, &m.constants[t.material as usize], &opts, el) {
                            Ok(f) => {
                                fs[3 * k + 0] = f.force[0]; fs[3 * k + 1] = f.force[1]; fs[3 * k + 2] = f.force[2];
                                if opts.bulk_viscosity {
                                    vs[3 * k + 0] = f.viscous[0]; vs[3 * k + 1] = f.viscous[1]; vs[3 * k + 2] = f.viscous[2];
                                }
                                sum.strain += f.strain_energy;
                            }
                            Err(fail) => {
                                sum.failure = sum.failure.or(Some(fail));
                            }
                        }
                    }
                },
            );
            quad_f
                .par_chunks_mut(4 * ELEM_CHUNK)
                .zip(quad_v.par_chunks_mut(4 * ELEM_CHUNK))
                .zip(quad_h.par_chunks_mut(4 * ELEM_CHUNK))
                .zip(quad_sums.par_iter_mut())
                .enumerate()
                .for_each(|(ci, (((fs, vs), hs), sum))| {
                    *sum = ElemSum::default();
                    for k in 0..fs.len() / 4 {
                        let q = ci * ELEM_CHUNK + k;
                        if !deformable[nt + q] {
                            continue;
                        }
                        let el = &m.quads[q];
                        let xe = el.nodes.map(|n| x[n as usize]);
                        let ve = el.nodes.map(|n| v[n as usize]);
                        match el.forces(&xe, &ve, &m.constants[el.material as usize], &opts, nt + q) {
                            Ok(f) => {
                                fs[4 * k + 0] = f.force[0]; fs[4 * k + 1] = f.force[1]; fs[4 * k + 2] = f.force[2]; fs[4 * k + 3] = f.force[3];
                                if opts.bulk_viscosity {
                                    vs[4 * k + 0] = f.viscous[0]; vs[4 * k + 1] = f.viscous[1]; vs[4 * k + 2] = f.viscous[2]; vs[4 * k + 3] = f.viscous[3];
                                }
                                if hourglass_damping {
                                    hs[4 * k + 0] = f.hourglass_viscous[0]; hs[4 * k + 1] = f.hourglass_viscous[1]; hs[4 * k + 2] = f.hourglass_viscous[2]; hs[4 * k + 3] = f.hourglass_viscous[3];
                                }
                                sum.strain += f.strain_energy;
                                sum.hourglass += f.hourglass_energy;
                            }
                            Err(fail) => {
                                sum.failure = sum.failure.or(Some(fail));
                            }
                        }
                    }
                });
        });
        let (mut strain, mut hourglass) = (0.0, 0.0);
        for s in self.tri_sums.iter().chain(self.quad_sums.iter()) {
            if let Some(f) = s.failure {
                return Err(f);
            }
            strain += s.strain;
            hourglass += s.hourglass;
        }
        Ok((strain, hourglass))
    }

    fn gather(&mut self) {
        let m = &self.model;
        let slots = &self.slot_force;
        self.pool.install(|| {
            self.node_force.par_chunks_mut(NODE_CHUNK).enumerate().for_each(|(ci, fs)| {
                for (k, f) in fs.iter_mut().enumerate() {
                    let i = ci * NODE_CHUNK + k;
                    let (lo, hi) = (m.node_slot_offsets[i] as usize, m.node_slot_offsets[i + 1] as usize);
                    let mut s = Vec2::zeros();
                    for &slot in &m.node_slots[lo..hi] {
                        s += slots[slot as usize];
                    }
                    *f = s;
                }
            });
        });
    }

    fn update_shapes(&mut self) {
        let m = &self.model;
        let x = &self.x;
        self.pool.install(|| {
            self.shapes.par_chunks_mut(ELEM_CHUNK).enumerate().for_each(|(ci, ss)| {
                for (k, s) in ss.iter_mut().enumerate() {
                    let c = &m.colliders[ci * ELEM_CHUNK + k];
                    let cn = &c.nodes;
                    if c.disk {
                        let centre = (x[cn[0] as usize] + x[cn[1] as usize] + x[cn[2] as usize]) / 3.0;
                        *s = Polygon::circle(centre, m.bodies[c.body as usize].radius);
                    } else if c.segment {
                        *s = Polygon::segment(x[cn[0] as usize], x[cn[1] as usize], x[cn[2] as usize], x[cn[3] as usize]);
                    } else {
                        let len = if cn[3] == u32::MAX { 3 } else { 4 };
                        let mut v = [Vec2::zeros(); 4];
                        for j in 0..len {
                            v[j] = x[cn[j] as usize];
                        }
                        *s = Polygon::new(&v[..len]);
                    }
                    s.nodes = *cn;
                }
            });
            // Centres of mass, velocities and spins, for the dashpot.
            let (rigid_index, rigid, v) = (&self.rigid.index, &self.rigid.states, &self.v);
            self.body_info.par_chunks_mut(NODE_CHUNK).enumerate().for_each(|(ci, bs)| {
                for (k, bi) in bs.iter_mut().enumerate() {
                    let b = ci * NODE_CHUNK + k;
                    let body = &m.bodies[b];
                    if body.rigid {
                        let r = &rigid[rigid_index[b] as usize];
                        (bi.centre, bi.velocity, bi.spin) = (r.centre, r.velocity, r.spin);
                        bi.polar = body.nodes.iter().map(|&n| m.mass[n as usize] * (x[n as usize] - r.centre).norm_squared()).sum();
                        continue;
                    }
                    let (mut c, mut p) = (Vec2::zeros(), Vec2::zeros());
                    for &n in &body.nodes {
                        let (mass, n) = (m.mass[n as usize], n as usize);
                        c += mass * x[n];
                        p += mass * v[n];
                    }
                    c *= bi.inv_mass;
                    p *= bi.inv_mass;
                    let (mut l, mut j) = (0.0, 0.0);
                    for &n in &body.nodes {
                        let (mass, n) = (m.mass[n as usize], n as usize);
                        let r = x[n] - c;
                        l += mass * cross(r, v[n] - p);
                        j += mass * r.norm_squared();
                    }
                    (bi.centre, bi.velocity, bi.spin, bi.polar) = (c, p, if j > 0.0 { l / j } else { 0.0 }, j);
                }
            });
        });
        self.obstacle_now.clear();
        for o in &self.obstacles {
            let origin = o.position(self.time);
            let normal = match &o.shape {
                ObstacleShape::HalfPlane { normal } => *normal,
                ObstacleShape::Polygon { .. } => Vec2::zeros(),
            };
            self.obstacle_now.push(ObstacleNow { polygon: o.polygon_at(self.time), origin, normal, velocity: o.velocity.value(self.time) });
        }
    }

    fn rebuild(&mut self) {
        let input = BuildInput { shapes: &self.shapes, body: &self.shape_body, obstacles: &self.obstacles, time: self.time };
        self.broad.rebuild(&input, &self.pool);
        self.max_disp = 0.0;
        let n_chunks = self.broad.pairs.len().div_ceil(PAIR_CHUNK);
        if self.out.len() < n_chunks {
            self.out.resize_with(n_chunks, ChunkOut::default);
        }
        self.stats.pairs = self.broad.pairs.len();
        self.stats.builds = self.broad.builds;
    }

    fn narrow_phase(&mut self) {
        let n_chunks = self.broad.pairs.len().div_ceil(PAIR_CHUNK);
        self.n_out = n_chunks;
        let ctx = NarrowContext {
            shapes: &self.shapes,
            info: &self.shape_info,
            bodies: &self.body_info,
            inv_node_mass: &self.inv_mass,
            obstacles: &self.obstacle_now,
            laws: &self.laws,
            obstacle_laws: &self.obstacle_laws,
            rows: self.model.materials.len() + 1,
            n_materials: self.model.materials.len(),
            v: &self.v,
            dt: self.dt,
            damping: self.config.effects.contact_damping,
            local_damping: self.config.local_damping,
            friction: self.config.effects.friction,
            penetration: self.config.max_penetration_fraction,
            kind: self.config.narrow_phase,
        };
        let (pairs, out) = (&mut self.broad.pairs, &mut self.out[..n_chunks]);
        self.pool.install(|| {
            pairs.par_chunks_mut(PAIR_CHUNK).zip(out.par_iter_mut()).for_each(|(ps, o)| {
                o.points.clear();
                o.on_disks.clear();
                o.failure = None;
                o.max_depth_fraction = 0.0;
                for p in ps.iter_mut() {
                    ctx.pair(p, o);
                }
            });
        });
    }

    /// Adds the contact forces to the nodes, point by point in pair order (serial, so
    /// the sums are the same for any thread count), and the bodies' dashpots spread as
    /// rigid motions. Returns the energy stored in the contact springs, J.
    fn scatter(&mut self) -> f64 {
        let (mut elastic, mut springs, mut damping_work_old) = (0.0, 0.0, 0.0);
        let mut count = 0;
        let mut max_depth = 0.0f64;
        let mut max_frac = self.stats.max_depth_fraction_run;
        for r in self.reactions.iter_mut() {
            *r = Vec2::zeros();
        }
        let friction = self.config.effects.friction;
        if friction {
            self.node_friction.fill(Vec2::zeros());
            self.obstacle_friction.clear();
            self.obstacle_friction.resize(self.obstacles.len(), Vec2::zeros());
        }
        let damping = self.config.effects.contact_damping;
        if damping {
            self.body_damping.fill((Vec2::zeros(), 0.0));
            self.node_damping.fill(Vec2::zeros());
        }
        let rows = (self.step + 1) % self.config.dt_update_interval as u64 == 0;
        if rows {
            self.contact_rows.fill(0.0);
        }
        let (nf, nfr, ofr, nd, bd) = (&mut self.node_force, &mut self.node_friction, &mut self.obstacle_friction, &mut self.node_damping, &mut self.body_damping);
        let (cr, inv_mass, kind, v) = (&mut self.contact_rows, &self.inv_mass, &self.node_kind, &self.v);
        for o in &self.out[..self.n_out] {
            max_frac = max_frac.max(o.max_depth_fraction);
            for c in &o.points {
                let obstacle = c.b & OBSTACLE_BIT != 0;
                if rows && c.depth > 0.0 {
                    // Gershgorin row of k g g^T scaled by M^-1/2: g = (w_a, -w_b) on deformable nodes.
                    let k = c.fn_elastic / (c.depth * c.elastic_scale as f64);
                    let mut g = [(0usize, 0.0f64); 4];
                    let mut ng = 0;
                    let sides: &[&NodeWeights] = if obstacle { &[&c.on_a] } else { &[&c.on_a, &c.on_b] };
                    for w in sides {
                        for j in 0..2 {
                            if w.w[j] != 0.0 && kind[w.nodes[j] as usize] != RIGID {
                                g[ng] = (w.nodes[j] as usize, w.w[j].abs() * inv_mass[w.nodes[j] as usize].sqrt());
                                ng += 1;
                            }
                        }
                    }
                    let sum: f64 = g[..ng].iter().map(|x| x.1).sum();
                    for &(n, gi) in &g[..ng] {
                        cr[n] += k * gi * sum;
                    }
                }
                let f = c.fn_elastic * c.normal + c.ft;
                let tangential = friction && c.ft != Vec2::zeros();
                // The local dashpot pushes the contact nodes (see `contact::damping`).
                let local = if damping && c.fn_local != 0.0 { c.fn_local * c.normal } else { Vec2::zeros() };
                for k in 0..2 {
                    if c.on_a.w[k] != 0.0 {
                        let n = c.on_a.nodes[k] as usize;
                        nf[n] += c.on_a.w[k] * f;
                        if tangential {
                            nfr[n] += c.on_a.w[k] * c.ft;
                        }
                        if local != Vec2::zeros() {
                            let d = c.on_a.w[k] * local;
                            nd[n] += d;
                            nf[n] += d;
                            damping_work_old -= self.dt * d.dot(&v[n]);
                        }
                    }
                }
                if c.couple != 0.0 {
                    let face = if c.couple_on_a { &c.on_a } else { &c.on_b };
                    let fc = c.couple * c.normal;
                    nf[face.nodes[0] as usize] += fc;
                    nf[face.nodes[1] as usize] -= fc;
                    nfr[face.nodes[0] as usize] += fc;
                    nfr[face.nodes[1] as usize] -= fc;
                }
                if obstacle {
                    let o = (c.b & !OBSTACLE_BIT) as usize;
                    self.reactions[o] -= c.force();
                    if tangential {
                        ofr[o] += c.ft;
                    }
                } else {
                    for k in 0..2 {
                        if c.on_b.w[k] != 0.0 {
                            let n = c.on_b.nodes[k] as usize;
                            nf[n] -= c.on_b.w[k] * f;
                            if tangential {
                                nfr[n] -= c.on_b.w[k] * c.ft;
                            }
                            if local != Vec2::zeros() {
                                let d = c.on_b.w[k] * local;
                                nd[n] -= d;
                                nf[n] -= d;
                                damping_work_old += self.dt * d.dot(&v[n]);
                            }
                        }
                    }
                }
                if damping {
                    // The bodies' dashpot, less the local one's reaction (see `contact::damping`).
                    let fd = c.damping_force() - c.fn_local;
                    if fd != 0.0 {
                        let a = &mut bd[c.body_a as usize];
                        a.0 += fd * c.normal;
                        a.1 += fd * c.arm_a;
                        if c.body_b != u32::MAX {
                            let b = &mut bd[c.body_b as usize];
                            b.0 -= fd * c.normal;
                            b.1 -= fd * c.arm_b;
                        }
                    }
                }
                elastic += c.normal_energy() + c.spring_energy;
                springs += c.spring_energy;
                max_depth = max_depth.max(c.depth);
                count += 1;
            }
        }
        // Forces on disk grains, spread over their nodes as a rigid motion (see `contact::circle`).
        for o in &self.out[..self.n_out] {
            for d in &o.on_disks {
                let info = &self.body_info[d.body as usize];
                for &n in &self.model.bodies[d.body as usize].nodes {
                    let n = n as usize;
                    let share = |f: Vec2, tau: f64| rigid_share(self.model.mass[n], self.x[n], info, f, tau);
                    let fr = share(d.friction, d.torque);
                    nf[n] += share(d.normal, 0.0) + fr;
                    if friction {
                        nfr[n] += fr;
                    }
                    if d.local != Vec2::zeros() {
                        let l = share(d.local, 0.0);
                        nd[n] += l;
                        nf[n] += l;
                        damping_work_old -= self.dt * l.dot(&v[n]);
                    }
                }
            }
        }
        if damping {
            // The dashpots' forces on each body, spread over its nodes as a rigid motion.
            let (m, x, bodies) = (&self.model, &self.x, &self.body_info);
            for (b, &(f, tau)) in bd.iter().enumerate() {
                if f == Vec2::zeros() && tau == 0.0 {
                    continue;
                }
                let info = &bodies[b];
                for &n in &m.bodies[b].nodes {
                    let n = n as usize;
                    let d = rigid_share(m.mass[n], x[n], info, f, tau);
                    nd[n] += d;
                    nf[n] += d;
                    damping_work_old -= self.dt * d.dot(&v[n]);
                }
            }
        }
        if rows {
            let row = self.contact_rows.iter().fold(0.0f64, |a, &b| a.max(b));
            let zl = if damping { self.config.local_damping } else { 0.0 };
            self.contact_dynamic = if row > 0.0 { 2.0 / row.sqrt() * ((1.0 + zl * zl).sqrt() - zl) } else { f64::INFINITY };
        }
        self.spring_energy = springs;
        self.damping_work_old = damping_work_old;
        self.stats.contact_points = count;
        self.stats.max_depth = max_depth;
        self.stats.max_depth_run = self.stats.max_depth_run.max(max_depth);
        self.stats.max_depth_fraction_run = max_frac;
        elastic
    }

    fn integrate(&mut self, dt: f64, work: &mut [Accumulators; 2]) -> Result<f64, Failure> {
        let m = &self.model;
        let cfg = &self.config;
        let g = if cfg.effects.gravity { self.gravity.value(self.time) } else { Vec2::zeros() };
        let has_loads = !self.body_loads.is_empty();
        if has_loads {
            self.body_accel.iter_mut().for_each(|a| *a = Vec2::zeros());
            for l in &self.body_loads {
                self.body_accel[l.body as usize] += l.acceleration * l.fraction(self.time, dt);
            }
        }
        let ledger = cfg.effects.energy_ledger;
        let vmax = cfg.max_speed_fraction * m.bodies.iter().map(|b| m.constants[b.material as usize].wave_speed).fold(f64::INFINITY, f64::min);
        let vmax2 = vmax * vmax;
        let (x, v, f) = (&self.x, &self.v, &self.node_force);
        let (kind, cons, node_c) = (&self.node_kind, &self.constraints, &self.node_constraint);
        let body_accel = &self.body_accel;
        // Rigid bodies first (their nodes are placed in the node pass below).
        if !self.rigid.is_empty() {
            let (rigid, accel) = (&mut self.rigid, if has_loads { Some(&body_accel[..]) } else { None });
            self.pool.install(|| rigid.update(m, x, f, g, accel, dt, ledger));
        }
        let (rigid, offset) = (&self.rigid, &self.node_offset);
        let (x_next, v_next, sums) = (&mut self.x_next, &mut self.v_next, &mut self.node_sums);
        self.pool.install(|| {
            x_next.par_chunks_mut(NODE_CHUNK).zip(v_next.par_chunks_mut(NODE_CHUNK)).zip(sums.par_iter_mut()).enumerate().for_each(
                |(ci, ((xs, vs), s))| {
                    *s = NodeSum::default();
                    let lo = ci * NODE_CHUNK;
                    let hi = lo + xs.len();
                    let nodes = x[lo..hi].iter().zip(&v[lo..hi]).zip(&f[lo..hi]).zip(&m.mass[lo..hi]).zip(&self.inv_mass[lo..hi]).zip(&kind[lo..hi]);
                    let mut bad = usize::MAX;
                    let mut v2max = 0.0f64;
                    for (k, (((((xi, vi), fi), &mass), &inv_mass), &kd)) in nodes.enumerate() {
                        if kd == RIGID {
                            let r = rigid.index[m.node_body[lo + k] as usize] as usize;
                            (xs[k], vs[k]) = rigid.node_motion(r, offset[lo + k]);
                            v2max = v2max.max(vs[k].norm_squared());
                            continue;
                        }
                        let load = if has_loads { body_accel[m.node_body[lo + k] as usize] } else { Vec2::zeros() };
                        let mut vn = vi + dt * (fi * inv_mass + g + load);
                        if kd == CONSTRAINED {
                            let c = &cons[node_c[lo + k] as usize];
                            if c.fix_x {
                                vn.x = c.velocity.x;
                            }
                            if c.fix_y {
                                vn.y = c.velocity.y;
                            }
                        }
                        let xn = xi + dt * vn;
                        // NaN fails every comparison: a non-finite value makes `ok` false.
                        let ok = (xn.x - xn.x == 0.0) & (xn.y - xn.y == 0.0);
                        if !ok && bad == usize::MAX {
                            bad = lo + k;
                        }
                        v2max = v2max.max(vn.norm_squared());
                        if ledger {
                            s.kinetic += 0.5 * mass * vi.dot(&vn);
                            s.gravity[0] += dt * mass * g.dot(vi);
                            s.gravity[1] += dt * mass * g.dot(&vn);
                            if has_loads {
                                s.external[0] += dt * mass * load.dot(vi);
                                s.external[1] += dt * mass * load.dot(&vn);
                            }
                        }
                        xs[k] = xn;
                        vs[k] = vn;
                    }
                    s.v2max = v2max;
                    if bad != usize::MAX {
                        s.failure = Some(Failure {
                            kind: FailureKind::NonFinite,
                            element: None,
                            node: Some(bad),
                            quantity: "node position or velocity",
                            value: f64::NAN,
                            limit: f64::NAN,
                        });
                    } else if v2max > vmax2 {
                        let k = (0..xs.len()).find(|&k| kind[lo + k] != RIGID && vs[k].norm_squared() > vmax2).unwrap_or(0);
                        s.failure = Some(Failure {
                            kind: FailureKind::Unstable,
                            element: None,
                            node: Some(lo + k),
                            quantity: "node speed (m/s)",
                            value: vs[k].norm(),
                            limit: vmax,
                        });
                    }
                },
            );
        });
        let (mut kinetic, mut v2max) = (0.0, 0.0f64);
        for s in &self.node_sums {
            if let Some(fl) = s.failure {
                return Err(fl);
            }
            kinetic += s.kinetic;
            work[0].gravity_work += s.gravity[0];
            work[1].gravity_work += s.gravity[1];
            work[0].external += s.external[0];
            work[1].external += s.external[1];
            v2max = v2max.max(s.v2max);
        }
        if !self.rigid.is_empty() {
            let r = self.rigid.work()?;
            kinetic += r.kinetic;
            for k in 0..2 {
                work[k].gravity_work += r.gravity[k];
                work[k].external += r.external[k];
            }
        }
        // Work of prescribed velocities: the reaction that enforces them times the velocity.
        if ledger {
            for c in &self.constraints {
                let i = c.node as usize;
                let mass = m.mass[i];
                let load = if has_loads { self.body_accel[m.node_body[i] as usize] } else { Vec2::zeros() };
                let r = mass * (self.v_next[i] - self.v[i]) / dt - (self.node_force[i] + mass * (g + load));
                for (w, u) in work.iter_mut().zip([self.v[i], self.v_next[i]]) {
                    let fixed = Vec2::new(if c.fix_x { r.x } else { 0.0 }, if c.fix_y { r.y } else { 0.0 });
                    w.boundary += dt * fixed.dot(&u);
                }
            }
        }
        // Bound on how far any node has moved since the list was built (no positions kept).
        self.max_disp += dt * v2max.sqrt();
        Ok(kinetic)
    }

    fn ledger_pass(&mut self, dt: f64, work: &mut [Accumulators; 2]) {
        // Contacts: friction's work is the power of its node forces (and of those on the
        // obstacles) with both half-step velocities; the dashpots' with the new ones (the
        // old half came with the scatter). Per block of nodes in parallel, then summed in
        // block order: reproducible for any thread count.
        let (friction, damping) = (self.config.effects.friction, self.config.effects.contact_damping);
        let mut sums = [0.0; 3];
        if friction || damping {
            let (v, vn, nfr, nd, blocks) = (&self.v, &self.v_next, &self.node_friction, &self.node_damping, &mut self.ledger_blocks);
            self.pool.install(|| {
                blocks.par_iter_mut().enumerate().for_each(|(blk, s)| {
                    let r = blk * NODE_CHUNK..((blk + 1) * NODE_CHUNK).min(v.len());
                    *s = [0.0; 3];
                    if friction {
                        for ((f, u), un) in nfr[r.clone()].iter().zip(&v[r.clone()]).zip(&vn[r.clone()]) {
                            s[0] -= dt * f.dot(u);
                            s[1] -= dt * f.dot(un);
                        }
                    }
                    if damping {
                        for (f, un) in nd[r.clone()].iter().zip(&vn[r]) {
                            s[2] -= dt * f.dot(un);
                        }
                    }
                });
            });
            for s in &self.ledger_blocks {
                for k in 0..3 {
                    sums[k] += s[k];
                }
            }
        }
        let (mut friction_old, mut friction_new, mut boundary) = (sums[0], sums[1], 0.0);
        for (o, obstacle) in self.obstacle_now.iter().enumerate() {
            if friction {
                let p = dt * self.obstacle_friction[o].dot(&obstacle.velocity);
                friction_old += p;
                friction_new += p;
            }
            boundary -= dt * self.reactions[o].dot(&obstacle.velocity);
        }
        work[0].contact_damping += self.damping_work_old;
        work[0].friction += friction_old;
        work[1].contact_damping += sums[2];
        work[1].friction += friction_new;
        // The obstacle velocity is that of t_n in both halves.
        work[0].boundary += boundary;
        work[1].boundary += boundary;
        let m = &self.model;
        if self.config.effects.bulk_viscosity {
            // Power of the viscous forces with both half-step velocities, in fixed element
            // chunks summed in order: reproducible for any thread count.
            let (v, vn, visc, deformable) = (&self.v, &self.v_next, &self.slot_visc, &self.elem_deformable);
            let ne = m.n_elements();
            let nt = m.tris.len();
            let sums = &mut self.ledger_sums;
            self.pool.install(|| {
                sums.par_iter_mut().enumerate().for_each(|(ci, s)| {
                    *s = [0.0; 2];
                    for e in ci * ELEM_CHUNK..((ci + 1) * ELEM_CHUNK).min(ne) {
                        if deformable[e] {
                            for k in 0..if e < nt { 3 } else { 4 } {
                                let (f, n) = (visc[m.slot(e, k)], m.elem_nodes[e][k] as usize);
                                s[0] += f.dot(&v[n]);
                                s[1] += f.dot(&vn[n]);
                            }
                        }
                    }
                });
            });
            for s in &self.ledger_sums {
                work[0].bulk_viscous -= dt * s[0];
                work[1].bulk_viscous -= dt * s[1];
            }
        }
        if self.config.effects.hourglass && self.config.hourglass_damping > 0.0 {
            for (q, el) in m.quads.iter().enumerate() {
                if self.elem_deformable[m.tris.len() + q] {
                    for k in 0..4 {
                        let (f, n) = (self.quad_hg_visc[4 * q + k], el.nodes[k] as usize);
                        work[0].hourglass -= dt * f.dot(&self.v[n]);
                        work[1].hourglass -= dt * f.dot(&self.v_next[n]);
                    }
                }
            }
        }
    }

    // ----- reading ----------------------------------------------------------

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

    /// The last ledger reading (all zeros before the first step or with the ledger off).
    pub fn energies(&self) -> Energies {
        self.last
    }

    /// Ledger records since the history was last cleared: one every `ledger_interval`
    /// steps until `history_limit` records are held, then thinned to every second one
    /// with the interval doubled ([`Simulation::history_stride`]), so memory stays
    /// bounded on any run length. Read and clear it regularly to keep every record.
    pub fn energy_history(&self) -> &[EnergyRecord] {
        &self.history
    }

    /// Steps between the records now kept: `ledger_interval`, doubled each time the
    /// history reached `history_limit` since it was last cleared.
    pub fn history_stride(&self) -> u64 {
        self.history_stride
    }

    /// Halves a full history: keeps the records at multiples of twice the stride
    /// (every second one) and doubles the stride, so the history still spans the
    /// run since it was last cleared at uniform spacing, in at most `history_limit` records.
    fn decimate_history(&mut self) {
        self.history_stride = self.history_stride.saturating_mul(2);
        let stride = self.history_stride;
        self.history.retain(|r| r.step % stride == 0);
    }

    /// Drops the recorded ledger history (the running accumulators stay), and
    /// records again every `ledger_interval` steps.
    pub fn clear_energy_history(&mut self) {
        self.history_stride = self.config.ledger_interval as u64;
        self.history.clear();
    }

    /// Active contact points of the last step, in pair order.
    pub fn contacts(&self) -> impl Iterator<Item = &ContactPoint> {
        self.out[..self.n_out].iter().flat_map(|o| o.points.iter())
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
        let b = &m.bodies[body];
        let c = self.body_centroid(body);
        let (mut p, mut l, mut j) = (Vec2::zeros(), 0.0, 0.0);
        for &n in &b.nodes {
            let (mass, r, v) = (m.mass[n as usize], self.x[n as usize] - c, self.v[n as usize]);
            p += mass * v;
            l += mass * cross(r, v);
            j += mass * r.norm_squared();
        }
        (p / b.mass, if j > 0.0 { l / j } else { 0.0 })
    }

    /// Force exerted by the bodies on each obstacle at the last step, N.
    pub fn reactions(&self) -> &[Vec2] {
        &self.reactions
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

    /// Cauchy stress and Euler–Almansi strain per element, global frame,
    /// `[xx, yy, xy, zz]` (Pa; tensor components), computed on demand from the
    /// current positions (elastic part; rigid bodies report zero).
    pub fn element_stress_strain(&self) -> Vec<([f64; 4], [f64; 4])> {
        let m = &self.model;
        let nt = m.tris.len();
        (0..m.n_elements())
            .map(|e| {
                if !self.elem_deformable[e] {
                    return ([0.0; 4], [0.0; 4]);
                }
                if e < nt {
                    let t = &m.tris[e];
                    t.stress_strain(&t.nodes.map(|n| self.x[n as usize]), &m.constants[t.material as usize], self.config.element_law)
                } else {
                    let q: &Quad4 = &m.quads[e - nt];
                    q.stress_strain(&q.nodes.map(|n| self.x[n as usize]), &m.constants[q.material as usize], self.config.element_law)
                }
            })
            .collect()
    }

    /// Skin distance of the Verlet list, m.
    pub fn skin(&self) -> f64 {
        self.broad.skin
    }

    // ----- state for checkpoints (see `state.rs`) -------------------------------

    pub(crate) fn state_parts(&self) -> StateParts<'_> {
        StateParts {
            x: &self.x,
            v: &self.v,
            v_prev: &self.v_next,
            time: self.time,
            step: self.step,
            dt: self.dt,
            stable0: self.stable0,
            rigid_bodies: &self.rigid.bodies,
            rigid: &self.rigid.states,
            acc: self.acc,
            last: self.last,
            pairs: &self.broad.pairs,
            max_depth_fraction_run: self.stats.max_depth_fraction_run,
            contact_dynamic: if self.contact_dynamic.is_finite() { self.contact_dynamic } else { f64::MAX },
        }
    }

    /// Makes bodies `0..nb_saved` rigid exactly when listed in `rigid` (ascending), as a
    /// checkpoint saved them; their motion comes from the checkpoint next.
    pub(crate) fn restore_rigid_set(&mut self, nb_saved: usize, rigid: &[usize]) -> Result<(), InputError> {
        let mut want = vec![false; nb_saved];
        rigid.iter().for_each(|&b| want[b] = true);
        let (on, off): (Vec<usize>, Vec<usize>) =
            (0..nb_saved).filter(|&b| self.model.bodies[b].rigid != want[b]).partition(|&b| want[b]);
        if on.is_empty() && off.is_empty() {
            return Ok(());
        }
        if let Some(b) = on.iter().find(|&&b| self.model.bodies[b].nodes.iter().any(|&n| self.node_kind[n as usize] == CONSTRAINED)) {
            return Err(InputError::new(format!("state: body {b} was rigid, but has constrained nodes in this model")));
        }
        let keep = self.rigid.by_body(self.model.bodies.len());
        self.apply_rigid(&off, false, &keep);
        self.apply_rigid(&on, true, &keep);
        self.prepared = false;
        self.prepare()
    }

    pub(crate) fn restore_parts(&mut self, r: RestoredState) {
        let n = r.x.len();
        self.x[..n].copy_from_slice(&r.x);
        self.v[..n].copy_from_slice(&r.v);
        self.v_next[..n].copy_from_slice(&r.v_prev);
        self.time = r.time;
        self.step = r.step;
        // A step forced by the current configuration wins over the checkpoint's.
        self.dt = self.config.dt_fixed.unwrap_or(r.dt);
        self.stable0 = r.stable0;
        let k = r.rigid.len();
        self.rigid.states[..k].copy_from_slice(&r.rigid);
        // Rigid bodies that the state holds as nodes only (an older state, saved before it
        // stored the rigid set): their motion fitted to their restored nodes.
        for j in k..self.rigid.states.len() {
            let b = self.rigid.bodies[j] as usize;
            if self.model.bodies[b].nodes.iter().all(|&node| (node as usize) < n) {
                self.rigid.states[j] = self.fitted_rigid_motion(b);
            }
        }
        self.acc = r.acc;
        self.last = r.last;
        self.stats.max_depth_fraction_run = r.max_depth_fraction_run;
        self.contact_dynamic = if r.contact_dynamic == f64::MAX { f64::INFINITY } else { r.contact_dynamic };
        if r.extension {
            // A different (larger) model starts a new run from the restored positions:
            // clock, step count, ledger and stable increment of its own.
            self.time = 0.0;
            self.step = 0;
            self.acc = Accumulators::new();
            self.last = Energies::default();
            self.history.clear();
            self.history_stride = self.config.ledger_interval as u64;
            self.stable0 = 0.0;
            self.prepared = false;
            let _ = self.prepare();
        }
        // A fresh list at the restored positions, then the history merged in.
        self.update_shapes();
        self.broad.builds = 0;
        self.rebuild();
        let mut k = 0;
        for p in self.broad.pairs.iter_mut() {
            while k < r.pairs.len() && (r.pairs[k].a, r.pairs[k].b) < (p.a, p.b) {
                k += 1;
            }
            if k < r.pairs.len() && (r.pairs[k].a, r.pairs[k].b) == (p.a, p.b) {
                p.n_hist = r.pairs[k].n_hist;
                p.hist = r.pairs[k].hist;
            }
        }
    }
}

/// Borrowed view of what a checkpoint stores.
pub(crate) struct StateParts<'a> {
    pub x: &'a [Vec2],
    pub v: &'a [Vec2],
    pub v_prev: &'a [Vec2],
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub stable0: f64,
    pub rigid_bodies: &'a [u32],
    pub rigid: &'a [RigidState],
    pub acc: Accumulators,
    pub last: Energies,
    pub pairs: &'a [Pair],
    pub max_depth_fraction_run: f64,
    pub contact_dynamic: f64,
}

/// A decoded checkpoint.
pub(crate) struct RestoredState {
    pub x: Vec<Vec2>,
    pub v: Vec<Vec2>,
    pub v_prev: Vec<Vec2>,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub stable0: f64,
    pub rigid: Vec<RigidState>,
    pub acc: Accumulators,
    pub last: Energies,
    pub pairs: Vec<Pair>,
    pub max_depth_fraction_run: f64,
    pub contact_dynamic: f64,
    /// Restored into a model that extends the saved one.
    pub extension: bool,
}

