//! Phase 7 of a step: the energy ledger (the work of every force by the trapezoid
//! rule with both half-step velocities, reproducible for any thread count), and its
//! history.

use rayon::prelude::*;

use super::{ELEM_CHUNK, NODE_CHUNK, Simulation};
use crate::energy::{Accumulators, Energies, EnergyRecord};
use crate::error::{FailureKind, SimError};

/// The ledger's running sums, last reading, history and per-block buffers.
pub(super) struct Ledger {
    /// The work and energy accumulated since the start.
    pub(super) acc: Accumulators,
    /// The last reading.
    pub(super) last: Energies,
    /// Records since the history was last cleared.
    pub(super) history: Vec<EnergyRecord>,
    /// Steps between history records: `ledger_interval`, doubled at each decimation.
    pub(super) history_stride: u64,
    /// Per block of nodes, the friction work and the dashpots' work, each with the old
    /// and the new half-step velocities, J.
    pub(super) ledger_blocks: Vec<[f64; 4]>,
    /// Per chunk of elements, the bulk-viscous power with the old and new velocities, W.
    pub(super) ledger_sums: Vec<[f64; 2]>,
}

/// The energies a step holds apart from the ledger's work terms, J.
pub(super) struct Stored {
    /// Kinetic energy at the step (trapezoid of the half steps).
    pub(super) kinetic: f64,
    /// Strain energy of the elements.
    pub(super) strain: f64,
    /// Hourglass energy of the quads.
    pub(super) hourglass: f64,
    /// Energy in the contact springs (normal and tangential).
    pub(super) contact_elastic: f64,
}

impl Simulation {
    /// Phase 7: the ledger's reading of this step (recorded every `history_stride` steps),
    /// or an energy-balance failure if the balance error exceeds `config.max_energy_error`.
    pub(super) fn ledger_step(&mut self, dt: f64, work: &mut [Accumulators; 2], stored: Stored) -> Result<(), SimError> {
        self.ledger_pass(dt, work);
        let e = self.ledger.acc.reading(work, self.contact.spring_energy, stored.kinetic, stored.strain, stored.hourglass, stored.contact_elastic);
        self.ledger.last = e;
        if self.step % self.ledger.history_stride == 0 {
            self.ledger.history.push(EnergyRecord { step: self.step, time: self.time, energies: e });
            if self.ledger.history.len() > self.config.history_limit as usize {
                self.decimate_history();
            }
        }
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
        Ok(())
    }

    /// The work of this step's contact, viscous and boundary forces, into `work`.
    pub(super) fn ledger_pass(&mut self, dt: f64, work: &mut [Accumulators; 2]) {
        // Contacts: friction's and the dashpots' work is the power of their node forces (and
        // of friction's on the obstacles) with both half-step velocities. Per block of nodes
        // in parallel, then summed in block order: reproducible for any thread count.
        let (friction, damping) = (self.config.effects.friction, self.config.effects.contact_damping);
        let mut sums = [0.0; 4];
        if friction || damping {
            let (v, vn, nfr, nd, blocks) = (&self.v, &self.v_next, &self.contact.node_friction, &self.contact.node_damping, &mut self.ledger.ledger_blocks);
            self.pool.install(|| {
                blocks.par_iter_mut().enumerate().for_each(|(blk, s)| {
                    let r = blk * NODE_CHUNK..((blk + 1) * NODE_CHUNK).min(v.len());
                    *s = [0.0; 4];
                    if friction {
                        for ((f, u), un) in nfr[r.clone()].iter().zip(&v[r.clone()]).zip(&vn[r.clone()]) {
                            s[0] -= dt * f.dot(u);
                            s[1] -= dt * f.dot(un);
                        }
                    }
                    if damping {
                        for ((f, u), un) in nd[r.clone()].iter().zip(&v[r.clone()]).zip(&vn[r]) {
                            s[2] -= dt * f.dot(u);
                            s[3] -= dt * f.dot(un);
                        }
                    }
                });
            });
            for s in &self.ledger.ledger_blocks {
                for k in 0..4 {
                    sums[k] += s[k];
                }
            }
        }
        let (mut friction_old, mut friction_new, mut boundary) = (sums[0], sums[1], 0.0);
        for (o, obstacle) in self.contact.obstacle_now.iter().enumerate() {
            if friction {
                let p = dt * self.contact.obstacle_friction[o].dot(&obstacle.velocity);
                friction_old += p;
                friction_new += p;
            }
            boundary -= dt * self.contact.reactions[o].dot(&obstacle.velocity);
        }
        work[0].contact_damping += sums[2];
        work[0].friction += friction_old;
        work[1].contact_damping += sums[3];
        work[1].friction += friction_new;
        // The obstacle velocity is that of t_n in both halves.
        work[0].boundary += boundary;
        work[1].boundary += boundary;
        let m = &self.model;
        if self.config.effects.bulk_viscosity {
            // Power of the viscous forces with both half-step velocities, in fixed element
            // chunks summed in order: reproducible for any thread count.
            let (v, vn, visc, deformable) = (&self.v, &self.v_next, &self.elements.slot_visc, &self.elements.deformable);
            let ne = m.n_elements();
            let nt = m.tris.len();
            let sums = &mut self.ledger.ledger_sums;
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
            for s in &self.ledger.ledger_sums {
                work[0].bulk_viscous -= dt * s[0];
                work[1].bulk_viscous -= dt * s[1];
            }
        }
        if self.config.effects.hourglass && self.config.hourglass_damping > 0.0 {
            for (q, el) in m.quads.iter().enumerate() {
                if self.elements.deformable[m.tris.len() + q] {
                    for k in 0..4 {
                        let (f, n) = (self.elements.quad_hg_visc[4 * q + k], el.nodes[k] as usize);
                        work[0].hourglass -= dt * f.dot(&self.v[n]);
                        work[1].hourglass -= dt * f.dot(&self.v_next[n]);
                    }
                }
            }
        }
    }

    /// The last ledger reading (all zeros before the first step or with the ledger off).
    pub fn energies(&self) -> Energies {
        self.ledger.last
    }

    /// Ledger records since the history was last cleared: one every `ledger_interval`
    /// steps until `history_limit` records are held, then thinned to every second one
    /// with the interval doubled ([`Simulation::history_stride`]), so memory stays
    /// bounded on any run length. Read and clear it regularly to keep every record.
    pub fn energy_history(&self) -> &[EnergyRecord] {
        &self.ledger.history
    }

    /// Steps between the records now kept: `ledger_interval`, doubled each time the
    /// history reached `history_limit` since it was last cleared.
    pub fn history_stride(&self) -> u64 {
        self.ledger.history_stride
    }

    /// Halves a full history: keeps the records at multiples of twice the stride
    /// (every second one) and doubles the stride, so the history still spans the
    /// run since it was last cleared at uniform spacing, in at most `history_limit` records.
    pub(super) fn decimate_history(&mut self) {
        self.ledger.history_stride = self.ledger.history_stride.saturating_mul(2);
        let stride = self.ledger.history_stride;
        self.ledger.history.retain(|r| r.step % stride == 0);
    }

    /// Drops the recorded ledger history (the running accumulators stay), and
    /// records again every `ledger_interval` steps.
    pub fn clear_energy_history(&mut self) {
        self.ledger.history_stride = self.config.ledger_interval as u64;
        self.ledger.history.clear();
    }
}
