//! What a checkpoint stores of a simulation, and putting it back (the file format
//! is `crate::state`'s).

use super::{CONSTRAINED, PAIR_CHUNK, Simulation};
use crate::contact::SavedPair;
use crate::energy::{Accumulators, Energies};
use crate::error::InputError;
use crate::math::Vec2;
use crate::rigid::RigidState;

impl Simulation {
    /// The pairs of the list that hold history, with it, in list order.
    fn saved_pairs(&self) -> Vec<SavedPair> {
        let c = &self.contact;
        let mut saved = vec![];
        for (i, p) in c.broad.pairs.iter().enumerate().filter(|(_, p)| p.n_hist > 0) {
            let (n, at) = (p.n_hist as usize, p.hist_at as usize);
            let mut q = SavedPair { a: p.a, b: p.b, n_hist: p.n_hist, ..Default::default() };
            q.hist[..n].copy_from_slice(&c.out[i / PAIR_CHUNK].hist[at..at + n]);
            saved.push(q);
        }
        saved
    }

    /// A borrowed view of what a checkpoint stores of this simulation.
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
            acc: self.ledger.acc,
            last: self.ledger.last,
            pairs: self.saved_pairs(),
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
        if let Some(b) = on.iter().find(|&&b| self.model.body_nodes(b).iter().any(|&n| self.node_kind[n as usize] == CONSTRAINED)) {
            return Err(InputError::new(format!("state: body {b} was rigid, but has constrained nodes in this model")));
        }
        let keep = self.rigid.by_body(self.model.bodies.len());
        self.apply_rigid(&off, false, &keep);
        self.apply_rigid(&on, true, &keep);
        self.prepared = false;
        self.prepare()
    }

    /// Puts a decoded checkpoint back: state, clock, ledger, rigid motions, and the
    /// friction history merged into a fresh Verlet list at the restored positions.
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
            if self.model.body_nodes(b).iter().all(|&node| (node as usize) < n) {
                self.rigid.states[j] = self.fitted_rigid_motion(b);
            }
        }
        self.ledger.acc = r.acc;
        self.ledger.last = r.last;
        self.stats.max_depth_fraction_run = r.max_depth_fraction_run;
        self.contact_dynamic = if r.contact_dynamic == f64::MAX { f64::INFINITY } else { r.contact_dynamic };
        if r.extension {
            // A different (larger) model starts a new run from the restored positions:
            // clock, step count, ledger and stable increment of its own.
            self.time = 0.0;
            self.step = 0;
            self.ledger.acc = Accumulators::new();
            self.ledger.last = Energies::default();
            self.ledger.history.clear();
            self.ledger.history_stride = self.config.ledger_interval as u64;
            self.stable0 = 0.0;
            self.prepared = false;
            let _ = self.prepare();
        }
        // A fresh list at the restored positions, then the history merged in.
        self.update_shapes();
        self.contact.broad.builds = 0;
        self.rebuild();
        let mut k = 0;
        let c = &mut self.contact;
        for (i, p) in c.broad.pairs.iter_mut().enumerate() {
            while k < r.pairs.len() && (r.pairs[k].a, r.pairs[k].b) < (p.a, p.b) {
                k += 1;
            }
            if k < r.pairs.len() && (r.pairs[k].a, r.pairs[k].b) == (p.a, p.b) {
                let to = &mut c.out[i / PAIR_CHUNK].hist;
                p.hist_at = to.len() as u32;
                p.n_hist = r.pairs[k].n_hist;
                to.extend_from_slice(&r.pairs[k].hist[..p.n_hist as usize]);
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
    pub pairs: Vec<SavedPair>,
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
    pub pairs: Vec<SavedPair>,
    pub max_depth_fraction_run: f64,
    pub contact_dynamic: f64,
    /// Restored into a model that extends the saved one.
    pub extension: bool,
}
