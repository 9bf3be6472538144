//! Construction and scene set-up of a simulation (gravity, obstacles, loads,
//! constraints, velocities and positions), the switch between rigid and deformable
//! bodies, and the contact laws and stable time step that follow from them.

use rayon::prelude::*;

use super::contact_stage::ContactStage;
use super::elements::ElementStage;
use super::integrate::{Integrator, NodeSum};
use super::ledger::Ledger;
use super::{CONSTRAINED, ELEM_CHUNK, FREE, NODE_CHUNK, RIGID, Simulation, Stats};
use crate::config::Config;
use crate::contact::Polygon;
use crate::contact::broad_phase::BroadPhase;
use crate::contact::law::{PairLaw, damping_ratio_for_restitution};
use crate::contact::pipeline::{BodyInfo, ShapeInfo};
use crate::element::quad4::Quad4;
use crate::element::tri3::Tri3;
use crate::element::bulk_viscosity_dt_factor;
use crate::energy::{Accumulators, Energies};
use crate::error::{FailureKind, InputError, SimError};
use crate::load::{BodyLoad, NodeConstraint, Schedule};
use crate::math::{Vec2, cross, rotation};
use crate::model::Model;
use crate::obstacle::Obstacle;
use crate::rigid::{RigidBodies, RigidState};
use crate::time_step::{StableStep, contact_estimate, resolution_estimate, rigid_point_mass};

/// Checks that `rows` (named `what`) has one finite row per node of `n`.
fn node_rows(what: &str, rows: &[Vec2], n: usize) -> Result<(), InputError> {
    if rows.len() != n {
        return Err(InputError::new(format!("{what} has {} rows, the model has {n} nodes", rows.len())));
    }
    match rows.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
        Some(i) => Err(InputError::new(format!("{what}[{i}]: must be finite"))),
        None => Ok(()),
    }
}

/// Reference offset of each node from its body's centroid, m.
fn node_offsets(model: &Model) -> Vec<Vec2> {
    (0..model.x0.len()).map(|n| model.x0[n] - model.bodies[model.node_body[n] as usize].centroid0).collect()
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
        for b in (0..model.bodies.len()).filter(|&b| model.bodies[b].rigid) {
            for &n in model.body_nodes(b) {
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
            obstacles: vec![],
            node_kind,
            node_constraint: vec![u32::MAX; nn],
            inv_mass: model.mass.iter().map(|m| 1.0 / m).collect(),
            x_next: x.clone(),
            v: vec![Vec2::zeros(); nn],
            v_next: vec![Vec2::zeros(); nn],
            x,
            time: 0.0,
            step: 0,
            node_offset: if rigid.is_empty() { vec![] } else { node_offsets(&model) },
            rigid,
            node_force: vec![Vec2::zeros(); nn],
            elements: ElementStage::new(elem_deformable, model.n_slots(), nt, nq),
            contact: ContactStage {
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
                max_disp: 0.0,
                body_damping: vec![(Vec2::zeros(), 0.0); nb],
                node_damping: vec![Vec2::zeros(); nn],
                node_friction: vec![Vec2::zeros(); nn],
                obstacle_friction: vec![],
                contact_rows: vec![0.0; nn],
                reactions: vec![],
                spring_energy: 0.0,
            },
            integrator: Integrator { node_sums: vec![NodeSum::default(); nn.div_ceil(NODE_CHUNK)], body_accel: vec![Vec2::zeros(); nb], max_speed: f64::INFINITY },
            ledger: Ledger {
                acc: Accumulators::new(),
                last: Energies::default(),
                history: vec![],
                history_stride: config.ledger_interval as u64,
                ledger_blocks: vec![[0.0; 4]; nn.div_ceil(NODE_CHUNK)],
                ledger_sums: vec![[0.0; 2]; (nt + nq).div_ceil(ELEM_CHUNK)],
            },
            dt: 0.0,
            stable: StableStep::default(),
            stable0: 0.0,
            contact_single: f64::INFINITY,
            contact_dynamic: f64::INFINITY,
            stats: Stats::default(),
            prepared: false,
            pool,
            model,
            config,
        };
        sim.prepare()?;
        Ok(sim)
    }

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
        self.contact.reactions.push(Vec2::zeros());
        self.prepared = false;
        self.contact.broad.builds = 0;
        if let Err(e) = self.prepare() {
            // Refused (e.g. its contact lowers the critical step below a fixed dt): undo.
            self.obstacles.pop();
            self.contact.reactions.pop();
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
        self.contact.broad.builds = 0;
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

    /// Starts the run's clock at `t` (s) instead of zero, before the first step: a run
    /// whose opening is known in closed form (an impact's free flight, see
    /// `dfem.impact`) begins where that opening ends, and its loads, obstacles and
    /// records keep the times of the whole run.
    pub fn set_start_time(&mut self, t: f64) -> Result<(), InputError> {
        if self.step != 0 {
            return Err(InputError::new(format!("start time: the run has taken {} steps; it can only be set before the first", self.step)));
        }
        if !(t.is_finite() && t >= 0.0) {
            return Err(InputError::new(format!("start time = {t}: must be finite and >= 0 (s)")));
        }
        self.time = t;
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
        let c = self.body_centroid(body);
        for &n in self.model.body_nodes(body) {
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
        node_rows("velocities", v, self.v.len())?;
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
        node_rows("positions", x, self.x.len())?;
        for (i, p) in x.iter().enumerate() {
            if self.node_kind[i] != RIGID {
                self.x[i] = *p;
            }
        }
        self.contact.broad.builds = 0;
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
    /// Every body moves with the polar moment of its lumped masses, `sum m |o|^2` (for a
    /// one-triangle grain 4 times its polygon's exact moment), rigid or not: the rigid body
    /// is the rigid limit of the deformable one, and momentum, angular momentum and kinetic
    /// energy are continuous across the switch.
    pub fn set_rigid(&mut self, bodies: &[usize], rigid: bool) -> Result<(), InputError> {
        let nb = self.model.bodies.len();
        for &b in bodies {
            if b >= nb {
                return Err(InputError::new(format!("rigid body index {b}: must be in [0, {nb})")));
            }
            if !rigid && self.model.bodies[b].radius > 0.0 {
                return Err(InputError::new(format!("body {b} is a disk grain: a disk grain is always rigid")));
            }
            let constrained = self.model.body_nodes(b).iter().find(|&&n| self.node_kind[n as usize] == CONSTRAINED);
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
    pub(super) fn apply_rigid(&mut self, bodies: &[usize], rigid: bool, states: &[Option<RigidState>]) {
        let nt = self.model.tris.len();
        for &b in bodies {
            let body = &self.model.bodies[b];
            if let (true, Some(st)) = (rigid, states[b]) {
                let r = rotation(st.angle.cos(), st.angle.sin());
                for &n in self.model.body_nodes(b) {
                    let n = n as usize;
                    let off = r * (self.model.x0[n] - body.centroid0);
                    self.x[n] = st.centre + off;
                    self.v[n] = st.velocity + st.spin * Vec2::new(-off.y, off.x);
                    self.v_next[n] = self.v[n];
                }
                // No stale element forces on a rigid body's nodes.
                for &e in self.model.body_elements(b) {
                    let e = e as usize;
                    let slots = self.model.slot(e, 0)..self.model.slot(e, 0) + self.model.element_len(e);
                    self.elements.slot_force[slots.clone()].fill(Vec2::zeros());
                    self.elements.slot_visc[slots].fill(Vec2::zeros());
                    if e >= nt {
                        self.elements.quad_hg_visc[4 * (e - nt)..4 * (e - nt) + 4].fill(Vec2::zeros());
                    }
                }
            }
            for &n in self.model.body_nodes(b) {
                self.node_kind[n as usize] = if rigid { RIGID } else { FREE };
            }
            for &e in self.model.body_elements(b) {
                self.elements.deformable[e as usize] = !rigid;
            }
            self.contact.body_info[b].rigid = rigid;
            self.model.bodies[b].rigid = rigid;
        }
        if rigid && self.node_offset.is_empty() {
            self.node_offset = node_offsets(&self.model);
        }
        self.rigid.rebuild(&self.model, states);
        self.update_shapes();
        self.contact.broad.builds = 0;
    }

    /// Sets the contact resolution (steps per contact duration, 0 = off; see
    /// [`crate::time_step`]) from now on, and re-estimates the step.
    pub fn set_contact_resolution(&mut self, steps: f64) -> Result<(), InputError> {
        if !(steps.is_finite() && steps >= 0.0) {
            return Err(InputError::new(format!("contact_resolution = {steps}: must be finite and >= 0")));
        }
        self.reconfigure(|c| c.contact_resolution = steps)
    }

    /// Changes the configuration by `change` and re-prepares (laws, stable step); if that
    /// fails, the old configuration is restored and the error returned.
    fn reconfigure(&mut self, change: impl FnOnce(&mut Config)) -> Result<(), InputError> {
        let old = self.config.clone();
        change(&mut self.config);
        self.prepared = false;
        if let Err(e) = self.prepare() {
            self.config = old;
            self.prepare()?;
            return Err(e);
        }
        Ok(())
    }

    /// Sets the contact penalty (`Config::penalty_scale`: normal stiffness over
    /// `0.1 E thickness`) from now on, and re-estimates the step. The contacts keep their
    /// overlaps and friction springs, so their stored energy changes by the ratio of the
    /// penalties: the ledger books that change as external work (and the springs' part as
    /// friction work, so that the friction dissipation does not move), and the balance holds.
    pub fn set_penalty_scale(&mut self, scale: f64) -> Result<(), InputError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(InputError::new(format!("penalty_scale = {scale}: must be finite and > 0")));
        }
        let old = self.config.penalty_scale;
        self.reconfigure(|c| c.penalty_scale = scale)?;
        if self.config.effects.energy_ledger {
            // Both the normal and the tangential springs' energies scale with the penalty.
            let r = scale / old - 1.0;
            let acc = &mut self.ledger.acc;
            acc.external += r * self.ledger.last.contact_elastic;
            acc.friction += r * self.contact.spring_energy;
        }
        Ok(())
    }

    /// The rigid motion that best fits the nodes of `body` now (see [`Self::set_rigid`]).
    pub(super) fn fitted_rigid_motion(&self, body: usize) -> RigidState {
        let m = &self.model;
        let b = &m.bodies[body];
        let (velocity, _) = self.body_motion(body);
        let centre = self.body_centroid(body);
        let (mut s, mut c, mut l, mut j) = (0.0, 0.0, 0.0, 0.0);
        for &n in m.body_nodes(body) {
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

    /// Sets one node velocity without any check: only for failure-injection tests.
    #[doc(hidden)]
    pub fn inject_velocity_unchecked(&mut self, node: usize, v: Vec2) {
        self.v[node] = v;
        self.v_next[node] = v;
    }

    /// Contact laws, the first stable increment, the user step check.
    pub(super) fn prepare(&mut self) -> Result<(), InputError> {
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
        self.contact.laws = (0..rows * rows).map(|k| law_of(modulus(k / rows), modulus(k % rows), m.interactions.get(k / rows, k % rows))).collect();
        self.contact.obstacle_laws = self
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
                let r2 = m.body_nodes(c.body as usize).iter().map(|&n| (m.x0[n as usize] - body.centroid0).norm_squared()).fold(0.0, f64::max);
                m_min = m_min.min(rigid_point_mass(body.mass, body.inertia, r2));
            } else {
                let len = if c.segment { 2 } else { m.element_len(c.element as usize) };
                for &n in &c.nodes[..len] {
                    m_min = m_min.min(m.mass[n as usize]);
                }
            }
        }
        let used: Vec<bool> = (0..nm).map(|i| self.contact.shape_info.iter().any(|s| s.material as usize == i)).collect();
        let mut kn = 0.0f64;
        for a in 0..nm {
            for b in 0..nm {
                if used[a] && used[b] {
                    kn = kn.max(self.contact.laws[a * rows + b].kn);
                }
            }
        }
        for (k, l) in self.contact.obstacle_laws.iter().enumerate() {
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
        self.integrator.max_speed = cfg.max_speed_fraction * m.bodies.iter().map(|b| m.constants[b.material as usize].wave_speed).fold(f64::INFINITY, f64::min);
        self.prepared = true;
        Ok(())
    }

    /// Element estimate of the stable increment at the current positions.
    pub(super) fn element_estimate(&self) -> (f64, Option<usize>) {
        let m = &self.model;
        let x = &self.x;
        let factor = if self.config.effects.bulk_viscosity { bulk_viscosity_dt_factor(self.config.bulk_viscosity_linear) } else { 1.0 };
        let nt = m.tris.len();
        let best = |a: (f64, usize), b: (f64, usize)| if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a };
        let (dt, e) = self.pool.install(|| {
            let tri = m.tris.par_iter().enumerate().filter(|(e, _)| self.elements.deformable[*e]).map(|(e, t)| {
                let xe = t.nodes.map(|n| x[n as usize]);
                (Tri3::stable_time_step(&xe, &m.constants[t.material as usize]), e)
            });
            let quad = m.quads.par_iter().enumerate().filter(|(q, _)| self.elements.deformable[nt + *q]).map(|(q, el)| {
                let xe = el.nodes.map(|n| x[n as usize]);
                // The element's own share of the lumped masses (Irons' element-by-element bound).
                let masses = Quad4::lumped_masses(&el.nodes.map(|n| m.x0[n as usize]), m.constants[el.material as usize].density, m.thickness);
                (el.stable_time_step(&xe, &masses, &m.constants[el.material as usize], m.thickness), nt + q)
            });
            tri.chain(quad).reduce(|| (f64::INFINITY, usize::MAX), best)
        });
        (dt * factor, if e == usize::MAX { None } else { Some(e) })
    }

    /// Re-estimates the stable step from the elements at the current positions and the
    /// last contacts; a collapse below `dt_floor_fraction` of the first estimate fails.
    pub(super) fn update_time_step(&mut self) -> Result<(), SimError> {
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
}
