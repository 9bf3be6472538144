//! Phase 6 of a step: central-difference integration of the free nodes, the rigid
//! bodies and the prescribed velocities into the spare buffers, with the checks that
//! stop a run (non-finite values, runaway speeds) and the work of gravity, loads and
//! constraints for the ledger.

use rayon::prelude::*;

use super::{CONSTRAINED, NODE_CHUNK, RIGID, Simulation};
use crate::energy::Accumulators;
use crate::error::{Failure, FailureKind};
use crate::math::Vec2;

/// The integrator's buffers.
pub(super) struct Integrator {
    /// Per chunk of nodes, its kinetic energy, work and first failure.
    pub(super) node_sums: Vec<NodeSum>,
    /// Each body's load acceleration this step, m/s².
    pub(super) body_accel: Vec<Vec2>,
    /// Speed above which a node fails the run, m/s (`Config::max_speed_fraction` of the
    /// slowest material's wave speed; set when the scene is prepared).
    pub(super) max_speed: f64,
}

/// Kinetic energy (J), work of gravity and loads with the old and new half-step
/// velocities (J), largest squared speed (m²/s²) and first failure of one chunk of nodes.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct NodeSum {
    kinetic: f64,
    gravity: [f64; 2],
    external: [f64; 2],
    v2max: f64,
    failure: Option<Failure>,
}

impl Simulation {
    /// Phase 6: the next positions and half-step velocities into the spare buffers, with
    /// the work of gravity, loads and constraints into `work`. Returns the kinetic
    /// energy, J, or the first failure (a non-finite value, a runaway speed).
    pub(super) fn integrate(&mut self, dt: f64, work: &mut [Accumulators; 2]) -> Result<f64, Failure> {
        let m = &self.model;
        let cfg = &self.config;
        let g = if cfg.effects.gravity { self.gravity.value(self.time) } else { Vec2::zeros() };
        let has_loads = !self.body_loads.is_empty();
        if has_loads {
            self.integrator.body_accel.iter_mut().for_each(|a| *a = Vec2::zeros());
            for l in &self.body_loads {
                self.integrator.body_accel[l.body as usize] += l.acceleration * l.fraction(self.time, dt);
            }
        }
        let ledger = cfg.effects.energy_ledger;
        let vmax = self.integrator.max_speed;
        let vmax2 = vmax * vmax;
        let (x, v, f) = (&self.x, &self.v, &self.node_force);
        let (kind, cons, node_c) = (&self.node_kind, &self.constraints, &self.node_constraint);
        let body_accel = &self.integrator.body_accel;
        // Rigid bodies first (their nodes are placed in the node pass below).
        if !self.rigid.is_empty() {
            let (rigid, accel) = (&mut self.rigid, if has_loads { Some(&body_accel[..]) } else { None });
            self.pool.install(|| rigid.update(m, x, f, g, accel, dt, ledger));
        }
        let (rigid, offset) = (&self.rigid, &self.node_offset);
        let (x_next, v_next, sums) = (&mut self.x_next, &mut self.v_next, &mut self.integrator.node_sums);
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
        for s in &self.integrator.node_sums {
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
                let load = if has_loads { self.integrator.body_accel[m.node_body[i] as usize] } else { Vec2::zeros() };
                let r = mass * (self.v_next[i] - self.v[i]) / dt - (self.node_force[i] + mass * (g + load));
                for (w, u) in work.iter_mut().zip([self.v[i], self.v_next[i]]) {
                    let fixed = Vec2::new(if c.fix_x { r.x } else { 0.0 }, if c.fix_y { r.y } else { 0.0 });
                    w.boundary += dt * fixed.dot(&u);
                }
            }
        }
        // Bound on how far any node has moved since the list was built (no positions kept).
        self.contact.max_disp += dt * v2max.sqrt();
        Ok(kinetic)
    }
}
