//! The simulation: its state, and one explicit step as eight phases over the
//! stages that each own one concern.
//!
//! One step at time `t_n` (central difference, velocities at half steps):
//! 1. element forces at `x_n` (parallel over elements, per-element blocks: [`elements`]);
//! 2. gather of the blocks per node (deterministic for any thread count);
//! 3. contact shapes, Verlet list rebuilt only when something moved more than half the
//!    skin ([`contact_stage`]);
//! 4. narrow phase and force law per candidate pair (parallel), friction history updated;
//! 5. contact forces added to the nodes in pair order (parallel blocks of nodes, each
//!    adding its nodes' shares in that order: the serial sums for any thread count);
//! 6. `v_{n+1/2} = v_{n-1/2} + dt a_n`, `x_{n+1} = x_n + dt v_{n+1/2}` into spare buffers,
//!    checked (finite, speed), rigid bodies and prescribed velocities applied ([`integrate`]);
//! 7. the energy ledger (work by the trapezoid rule with both half-step velocities: [`ledger`]);
//! 8. commit (swap buffers). A failure before the commit leaves the state at step n.
//!
//! The rest: construction, scene set-up, the rigid switch and the stable step
//! ([`setup`]); what the Python face reads ([`readout`]); checkpoints ([`checkpoint`]).

mod checkpoint;
mod contact_stage;
mod elements;
mod integrate;
mod ledger;
mod readout;
mod setup;

use std::time::Instant;

use crate::config::Config;
use crate::energy::Accumulators;
use crate::error::{Failure, SimError};
use crate::load::{BodyLoad, NodeConstraint, Schedule};
use crate::math::Vec2;
use crate::model::Model;
use crate::obstacle::Obstacle;
use crate::rigid::RigidBodies;
use crate::time_step::StableStep;

pub(crate) use checkpoint::RestoredState;
use contact_stage::ContactStage;
use elements::ElementStage;
use integrate::Integrator;
use ledger::{Ledger, Stored};
pub use crate::rigid::RigidState;

/// Elements per parallel task: a 1,500-grain bed makes six, so both threads of a
/// laptop have work (at about 25 ns per element, a task is still ~6 us of work).
const ELEM_CHUNK: usize = 256;
/// Nodes per parallel task: a 1,500-grain bed's 4,600 nodes make nine.
const NODE_CHUNK: usize = 512;
/// Bodies per parallel task: a 1,500-grain bed makes six.
const BODY_CHUNK: usize = 256;
/// Candidate contact pairs per parallel task.
const PAIR_CHUNK: usize = 256;

/// What moves a node: its own equation of motion, its rigid body, or a prescribed velocity.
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

/// An explicit dynamic simulation of a [`Model`].
pub struct Simulation {
    // The scene.
    model: Model,
    config: Config,
    gravity: Schedule,
    body_loads: Vec<BodyLoad>,
    constraints: Vec<NodeConstraint>,
    obstacles: Vec<Obstacle>,
    /// Per node: FREE, RIGID or CONSTRAINED.
    node_kind: Vec<u8>,
    /// Per node, the index of its constraint (`u32::MAX` if none).
    node_constraint: Vec<u32>,
    /// 1 / lumped mass of each node, 1/kg.
    inv_mass: Vec<f64>,
    // The state.
    /// Node positions, m, and velocities at the last half step, m/s.
    x: Vec<Vec2>,
    v: Vec<Vec2>,
    /// The same at the next step (written by the integrator, swapped in at the commit).
    x_next: Vec<Vec2>,
    v_next: Vec<Vec2>,
    /// Simulated time, s, and steps taken.
    time: f64,
    step: u64,
    /// Reference offset of each node from its body's centroid, m (places rigid bodies'
    /// nodes; empty until a body is rigid).
    node_offset: Vec<Vec2>,
    rigid: RigidBodies,
    /// Internal and contact force on each node this step, N.
    node_force: Vec<Vec2>,
    // The stages of a step.
    elements: ElementStage,
    contact: ContactStage,
    integrator: Integrator,
    ledger: Ledger,
    // The time step.
    /// The increment in use, s; the stable one now and its first estimate.
    dt: f64,
    stable: StableStep,
    stable0: f64,
    /// The contact limit of one contact between the two lightest nodes, s (a floor).
    contact_single: f64,
    /// The contact limit from the contact rows at the last step before a step update, s.
    contact_dynamic: f64,
    stats: Stats,
    /// Laws and stable step are up to date with the scene.
    prepared: bool,
    pool: std::sync::Arc<rayon::ThreadPool>,
}


impl Simulation {
    /// Advances `n` steps.
    pub fn step(&mut self, n: u64) -> Result<(), SimError> {
        // Room for this batch's records, never beyond the history's limit.
        let room = (self.config.history_limit as usize + 1).saturating_sub(self.ledger.history.len()) as u64;
        let records = if self.config.effects.energy_ledger { (n / self.ledger.history_stride + 1).min(room) } else { 0 };
        self.ledger.history.reserve(records as usize);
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

    /// A failure of this step, with the body of its element or node.
    pub(super) fn fail(&self, f: Failure) -> SimError {
        let body = f
            .element
            .map(|e| self.model.elem_body[e] as usize)
            .or(f.node.map(|n| self.model.node_body[n] as usize));
        SimError { kind: f.kind, step: self.step, time: self.time, element: f.element, body, node: f.node, quantity: f.quantity, value: f.value, limit: f.limit }
    }

    /// One explicit step (see the module documentation); runs inside the pool.
    pub(super) fn step_once(&mut self) -> Result<(), SimError> {
        debug_assert!(self.prepared);
        if self.step % self.config.dt_update_interval as u64 == 0 && self.step > 0 {
            self.update_time_step()?;
        }
        let dt = self.dt;

        // 1-2. Element forces, gathered per node.
        let clock = Instant::now();
        let (strain, hourglass) = self.element_pass().map_err(|f| self.fail(f))?;
        self.gather();
        self.stats.times.elements += clock.elapsed().as_secs_f64();

        // 3. Contact shapes and the Verlet list.
        let clock = Instant::now();
        self.broad_phase();
        self.stats.times.broad_phase += clock.elapsed().as_secs_f64();

        // 4. Narrow phase and law.
        let clock = Instant::now();
        let contacts = self.narrow_phase();
        self.stats.times.narrow_phase += clock.elapsed().as_secs_f64();
        contacts.map_err(|f| self.fail(f))?;

        // 5. Scatter.
        let clock = Instant::now();
        let contact_elastic = self.scatter();
        self.stats.times.scatter += clock.elapsed().as_secs_f64();

        // 6. Integrate, with the work of this step's forces with the old and new
        // half-step velocities.
        let clock = Instant::now();
        let mut work = [Accumulators::default(); 2];
        let kinetic = self.integrate(dt, &mut work).map_err(|f| self.fail(f))?;
        self.stats.times.integration += clock.elapsed().as_secs_f64();

        // 7. Ledger.
        if self.config.effects.energy_ledger {
            let clock = Instant::now();
            let balance = self.ledger_step(dt, &mut work, Stored { kinetic, strain, hourglass, contact_elastic });
            self.stats.times.ledger += clock.elapsed().as_secs_f64();
            balance?;
        }

        // 8. Commit.
        std::mem::swap(&mut self.x, &mut self.x_next);
        std::mem::swap(&mut self.v, &mut self.v_next);
        self.time += dt;
        self.step += 1;
        Ok(())
    }
}
