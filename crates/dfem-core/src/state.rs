//! Checkpoints: the full dynamic state (positions, velocities, time, step,
//! increment, rigid-body motion, ledger accumulators and the friction history
//! of every contact) as a versioned little-endian byte string. Restoring it
//! into the same model continues the run bit for bit; restoring into a model
//! that extends the saved one (more bodies appended, e.g. a projectile added to
//! a settled bed) carries the saved part over.

use crate::contact::{History, MAX_POINTS, Pair};
use crate::energy::{Accumulators, Energies};
use crate::error::InputError;
use crate::math::Vec2;
use crate::model::Model;
use crate::solver::{RestoredState, RigidState, Simulation};

const MAGIC: &[u8; 8] = b"DFEMSTAT";
const VERSION: u32 = 3;

/// FNV-1a hash of the first `n_nodes` reference nodes and `n_elements` element connectivities.
fn fingerprint(m: &Model, n_nodes: usize, n_elements: usize) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    };
    for p in &m.x0[..n_nodes] {
        eat(&p.x.to_le_bytes());
        eat(&p.y.to_le_bytes());
    }
    for en in &m.elem_nodes[..n_elements] {
        for n in en {
            eat(&n.to_le_bytes());
        }
    }
    h
}

/// FNV-1a hash of the first `n_nodes` lumped masses: a state from the same mesh with
/// other masses (e.g. a bed settled with mass scaling) restores as a different model.
fn mass_fingerprint(m: &Model, n_nodes: usize) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for x in &m.mass[..n_nodes] {
        for b in x.to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn vec2(&mut self, v: Vec2) {
        self.f64(v.x);
        self.f64(v.y);
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], InputError> {
        if self.at + n > self.b.len() {
            return Err(InputError::new(format!("state is truncated at byte {} of {}", self.at, self.b.len())));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, InputError> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, InputError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64, InputError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, InputError> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn vec2(&mut self) -> Result<Vec2, InputError> {
        Ok(Vec2::new(self.f64()?, self.f64()?))
    }
}

impl Simulation {
    /// The full dynamic state as bytes (see the module documentation).
    pub fn save_state(&self) -> Vec<u8> {
        let s = self.state_parts();
        let m = self.model();
        let mut w = Writer(Vec::with_capacity(64 + 32 * s.x.len() + 48 * s.pairs.len()));
        w.0.extend_from_slice(MAGIC);
        w.u32(VERSION);
        w.u64(s.x.len() as u64);
        w.u64(m.n_elements() as u64);
        w.u64(m.colliders.len() as u64);
        w.u64(fingerprint(m, s.x.len(), m.n_elements()));
        w.u64(mass_fingerprint(m, s.x.len()));
        w.f64(s.time);
        w.u64(s.step);
        w.f64(s.dt);
        w.f64(s.stable0);
        w.f64(s.max_depth_fraction_run);
        for p in s.x {
            w.vec2(*p);
        }
        for p in s.v {
            w.vec2(*p);
        }
        for p in s.v_prev {
            w.vec2(*p);
        }
        w.u64(s.rigid.len() as u64);
        for r in s.rigid {
            w.vec2(r.centre);
            w.vec2(r.velocity);
            w.f64(r.angle);
            w.f64(r.spin);
        }
        for a in s.acc.to_array() {
            w.f64(a);
        }
        for a in s.last.to_array() {
            w.f64(a);
        }
        let with_history: Vec<&Pair> = s.pairs.iter().filter(|p| p.n_hist > 0).collect();
        w.u64(with_history.len() as u64);
        for p in with_history {
            w.u32(p.a);
            w.u32(p.b);
            w.u8(p.n_hist);
            for h in &p.hist[..p.n_hist as usize] {
                w.u8(h.key);
                w.vec2(h.xi);
            }
        }
        w.0
    }

    /// Restores a state saved by [`Simulation::save_state`]. With `allow_extension`,
    /// the saved model may be a prefix of this one (same first nodes and elements;
    /// later bodies keep their current state); the extended model then starts a new
    /// run: time and step count from zero, its own energy ledger, its own stable
    /// increment (its masses may differ, e.g. a bed settled with mass scaling).
    pub fn load_state(&mut self, bytes: &[u8], allow_extension: bool) -> Result<(), InputError> {
        let mut r = Reader { b: bytes, at: 0 };
        if r.take(8)? != MAGIC {
            return Err(InputError::new("state: not a dfem state (bad magic bytes)"));
        }
        let version = r.u32()?;
        if version != VERSION {
            return Err(InputError::new(format!("state: version {version}, this dfem reads version {VERSION}")));
        }
        let m = self.model();
        let (nn, ne, ns) = (r.u64()? as usize, r.u64()? as usize, r.u64()? as usize);
        let (mn, me, ms) = (m.x0.len(), m.n_elements(), m.colliders.len());
        let same = nn == mn && ne == me && ns == ms;
        if !same && !(allow_extension && nn <= mn && ne <= me && ns <= ms) {
            return Err(InputError::new(format!(
                "state holds {nn} nodes, {ne} elements, {ns} contact shapes; the model has {mn}, {me}, {ms}{}",
                if allow_extension { " (an extension must not be smaller)" } else { ": they must match (or allow extension)" }
            )));
        }
        let fp = r.u64()?;
        if fp != fingerprint(m, nn, ne) {
            return Err(InputError::new("state was saved from a different model (its nodes or elements differ)"));
        }
        let same_masses = r.u64()? == mass_fingerprint(m, nn);
        let n_rigid_model = self.rigid_states().len();
        let time = r.f64()?;
        let step = r.u64()?;
        let dt = r.f64()?;
        let stable0 = r.f64()?;
        let max_depth_fraction_run = r.f64()?;
        let mut x = Vec::with_capacity(nn);
        for _ in 0..nn {
            x.push(r.vec2()?);
        }
        let mut v = Vec::with_capacity(nn);
        for _ in 0..nn {
            v.push(r.vec2()?);
        }
        let mut v_prev = Vec::with_capacity(nn);
        for _ in 0..nn {
            v_prev.push(r.vec2()?);
        }
        let nr = r.u64()? as usize;
        if nr > n_rigid_model {
            return Err(InputError::new(format!("state holds {nr} rigid bodies, the model has {n_rigid_model}")));
        }
        let mut rigid = Vec::with_capacity(nr);
        for _ in 0..nr {
            rigid.push(RigidState { centre: r.vec2()?, velocity: r.vec2()?, angle: r.f64()?, spin: r.f64()? });
        }
        let mut acc = [0.0; 9];
        for a in acc.iter_mut() {
            *a = r.f64()?;
        }
        let mut last = [0.0; 13];
        for a in last.iter_mut() {
            *a = r.f64()?;
        }
        let np = r.u64()? as usize;
        let mut pairs = Vec::with_capacity(np);
        for _ in 0..np {
            let mut p = Pair { a: r.u32()?, b: r.u32()?, n_hist: r.u8()?, hist: [History::default(); MAX_POINTS], axis: crate::contact::narrow_phase::NO_AXIS };
            if p.n_hist as usize > MAX_POINTS {
                return Err(InputError::new("state: corrupt contact history"));
            }
            for k in 0..p.n_hist as usize {
                p.hist[k] = History { key: r.u8()?, xi: r.vec2()? };
            }
            pairs.push(p);
        }
        if r.at != bytes.len() {
            return Err(InputError::new(format!("state has {} trailing bytes", bytes.len() - r.at)));
        }
        self.restore_parts(RestoredState {
            x,
            v,
            v_prev,
            time,
            step,
            dt,
            stable0,
            rigid,
            acc: Accumulators::from_array(&acc),
            last: Energies::from_array(&last),
            pairs,
            max_depth_fraction_run,
            extension: !(same && same_masses),
        });
        Ok(())
    }
}
