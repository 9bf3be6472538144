//! Checkpoints: the full dynamic state (positions, velocities, time, step,
//! increment, rigid-body motion, ledger accumulators and the friction history
//! of every contact) as a versioned little-endian byte string. Restoring it
//! into the same model continues the run bit for bit; restoring into a model
//! that extends the saved one (more bodies appended, e.g. a projectile added to
//! a settled bed) carries the saved part over.
//!
//! Version 7 adds each contact point's overlap and its last change (for the crossing
//! factor of `contact::law::crossing_scale`). Version 6 adds which bodies are rigid (a run may switch bodies between rigid
//! and deformable; restoring applies the saved set). Version 5 adds the contact limit measured before the next step update (so a
//! resumed run updates its step exactly as the uninterrupted one). Version 4
//! ends with a CRC-32 (the zlib / ISO-HDLC polynomial) of every byte
//! before it. Loading checks each count against the model and the bytes left
//! before allocating anything, refuses non-finite positions, velocities, clocks
//! and friction history, and refuses a state whose checksum does not match:
//! a damaged state is an error, never a crash or a silently different run.
//! Version 3 (no checksum) is still read.

use crate::contact::{History, MAX_POINTS, SavedPair};
use crate::energy::{Accumulators, Energies};
use crate::error::InputError;
use crate::math::Vec2;
use crate::model::Model;
use crate::solver::{RestoredState, RigidState, Simulation};

const MAGIC: &[u8; 8] = b"DFEMSTAT";
const VERSION: u32 = 7;
/// The first version with a checksum.
const VERSION_CHECKED: u32 = 4;
/// The oldest version read (without a checksum).
const VERSION_UNCHECKED: u32 = 3;
/// Bytes of one node's saved kinematics: x, v and the previous v, two f64 each.
const NODE_BYTES: usize = 48;
/// Bytes of one rigid body's saved motion: centre, velocity, angle, spin.
const RIGID_BYTES: usize = 48;
/// Fewest bytes of one contact pair (a, b, n_hist with no history).
const PAIR_MIN_BYTES: usize = 9;

/// CRC-32 lookup table (reflected polynomial 0xEDB88320, as zlib's `crc32`).
const CRC_TABLE: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// CRC-32 of `bytes` (equal to zlib's `crc32(bytes)`).
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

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
    fn left(&self) -> usize {
        self.b.len() - self.at
    }
    fn take(&mut self, n: usize) -> Result<&[u8], InputError> {
        if n > self.left() {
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
    /// A finite f64 named `what` (for the error).
    fn finite(&mut self, what: &str) -> Result<f64, InputError> {
        let at = self.at;
        let v = self.f64()?;
        if !v.is_finite() {
            return Err(InputError::new(format!("state: {what} = {v} at byte {at}: must be finite (the state is damaged)")));
        }
        Ok(v)
    }
    /// A finite vector named `what` (for the error).
    fn finite2(&mut self, what: &str) -> Result<Vec2, InputError> {
        Ok(Vec2::new(self.finite(what)?, self.finite(what)?))
    }
    /// Refuses a count whose items (`item_bytes` each) cannot fit in the bytes left.
    fn fits(&self, count: usize, item_bytes: usize, what: &str) -> Result<(), InputError> {
        match count.checked_mul(item_bytes) {
            Some(n) if n <= self.left() => Ok(()),
            _ => Err(InputError::new(format!(
                "state: {count} {what} cannot fit in the {} bytes left at byte {} (the state is damaged or truncated)",
                self.left(),
                self.at
            ))),
        }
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
        w.u64(m.bodies.len() as u64);
        w.u64(s.rigid_bodies.len() as u64);
        for &b in s.rigid_bodies {
            w.u32(b);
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
        let with_history: Vec<&SavedPair> = s.pairs.iter().filter(|p| p.n_hist > 0).collect();
        w.u64(with_history.len() as u64);
        for p in with_history {
            w.u32(p.a);
            w.u32(p.b);
            w.u8(p.n_hist);
            for h in &p.hist[..p.n_hist as usize] {
                w.u8(h.key);
                w.vec2(h.xi);
                w.f64(h.depth);
                w.f64(h.rate);
            }
        }
        w.f64(s.contact_dynamic);
        let crc = crc32(&w.0);
        w.u32(crc);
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
        if !(VERSION_UNCHECKED..=VERSION).contains(&version) {
            return Err(InputError::new(format!(
                "state: version {version}, this dfem reads versions {VERSION_UNCHECKED} to {VERSION}"
            )));
        }
        let m = self.model();
        let (nn, ne, ns) = (r.u64()?, r.u64()?, r.u64()?);
        let (mn, me, ms) = (m.x0.len() as u64, m.n_elements() as u64, m.colliders.len() as u64);
        let same = nn == mn && ne == me && ns == ms;
        if !same && !(allow_extension && nn <= mn && ne <= me && ns <= ms) {
            return Err(InputError::new(format!(
                "state holds {nn} nodes, {ne} elements, {ns} contact shapes; the model has {mn}, {me}, {ms}{}",
                if allow_extension { " (an extension must not be smaller)" } else { ": they must match (or allow extension)" }
            )));
        }
        // Bounded by the model's counts, so they fit in usize.
        let (nn, ne) = (nn as usize, ne as usize);
        let fp = r.u64()?;
        if fp != fingerprint(m, nn, ne) {
            return Err(InputError::new("state was saved from a different model (its nodes or elements differ)"));
        }
        let same_masses = r.u64()? == mass_fingerprint(m, nn);
        let n_rigid_model = self.rigid_states().len();
        let time = r.finite("time")?;
        let step = r.u64()?;
        let dt = r.finite("dt")?;
        if dt < 0.0 {
            return Err(InputError::new(format!("state: dt = {dt}: must be >= 0 (the state is damaged)")));
        }
        let stable0 = r.finite("stable increment")?;
        let max_depth_fraction_run = r.finite("max_depth_fraction_run")?;
        r.fits(nn, NODE_BYTES, "nodes")?;
        let mut x = Vec::with_capacity(nn);
        for _ in 0..nn {
            x.push(r.finite2("node position")?);
        }
        let mut v = Vec::with_capacity(nn);
        for _ in 0..nn {
            v.push(r.finite2("node velocity")?);
        }
        let mut v_prev = Vec::with_capacity(nn);
        for _ in 0..nn {
            v_prev.push(r.finite2("node velocity")?);
        }
        // Version 6: the saved bodies' rigid set, applied to this model (bodies beyond
        // the saved ones, in an extension, keep their own).
        let saved_rigid: Option<(usize, Vec<usize>)> = if version >= 6 {
            let nb_saved = r.u64()?;
            let nb = m.bodies.len() as u64;
            if nb_saved > nb || (same && nb_saved != nb) {
                return Err(InputError::new(format!("state holds {nb_saved} bodies, the model has {nb}")));
            }
            let k = r.u64()?;
            if k > nb_saved {
                return Err(InputError::new(format!("state: {k} rigid bodies of {nb_saved} (the state is damaged)")));
            }
            r.fits(k as usize, 4, "rigid body indices")?;
            let mut ids = Vec::with_capacity(k as usize);
            for _ in 0..k {
                let b = r.u32()? as u64;
                if b >= nb_saved || ids.last().is_some_and(|&l: &usize| l as u64 >= b) {
                    return Err(InputError::new(format!("state: rigid body index {b} out of order or beyond {nb_saved} bodies (the state is damaged)")));
                }
                ids.push(b as usize);
            }
            Some((nb_saved as usize, ids))
        } else {
            None
        };
        let n_rigid_model = match &saved_rigid {
            // The saved set, then this model's rigid bodies beyond the saved ones.
            Some((nb_saved, ids)) => ids.len() + m.bodies[*nb_saved..].iter().filter(|b| b.rigid).count(),
            None => n_rigid_model,
        };
        let nr = r.u64()?;
        if nr > n_rigid_model as u64 {
            return Err(InputError::new(format!("state holds {nr} rigid bodies, the model has {n_rigid_model}")));
        }
        let nr = nr as usize;
        if let Some((_, ids)) = &saved_rigid {
            if nr != ids.len() {
                return Err(InputError::new(format!("state: {nr} rigid motions for {} rigid bodies (the state is damaged)", ids.len())));
            }
        }
        r.fits(nr, RIGID_BYTES, "rigid bodies")?;
        let mut rigid = Vec::with_capacity(nr);
        for _ in 0..nr {
            rigid.push(RigidState {
                centre: r.finite2("rigid body centre")?,
                velocity: r.finite2("rigid body velocity")?,
                angle: r.finite("rigid body angle")?,
                spin: r.finite("rigid body spin")?,
            });
        }
        let mut acc = [0.0; 9];
        for a in acc.iter_mut() {
            *a = r.f64()?;
        }
        let mut last = [0.0; 13];
        for a in last.iter_mut() {
            *a = r.f64()?;
        }
        let np = r.u64()?;
        let np = usize::try_from(np).unwrap_or(usize::MAX);
        r.fits(np, PAIR_MIN_BYTES, "contact pairs")?;
        let mut pairs = Vec::with_capacity(np);
        for _ in 0..np {
            let mut p = SavedPair { a: r.u32()?, b: r.u32()?, n_hist: r.u8()?, hist: [History::default(); MAX_POINTS] };
            if p.n_hist as usize > MAX_POINTS {
                return Err(InputError::new(format!(
                    "state: contact pair ({}, {}) has {} history points, at most {MAX_POINTS} (the state is damaged)",
                    p.a, p.b, p.n_hist
                )));
            }
            for k in 0..p.n_hist as usize {
                let (key, xi) = (r.u8()?, r.finite2("friction history")?);
                // Version 7: the point's overlap and its last change (unknown before).
                let (depth, rate) = if version >= 7 { (r.finite("contact history")?, r.finite("contact history")?) } else { (f64::NAN, f64::NAN) };
                p.hist[k] = History { key, xi, depth, rate };
            }
            pairs.push(p);
        }
        // Version 5: the contact limit measured on the contacts before the next step update.
        let contact_dynamic = if version >= 5 {
            let c = r.f64()?;
            if !(c > 0.0) {
                return Err(InputError::new(format!("state: contact limit = {c}: must be > 0 (the state is damaged)")));
            }
            c
        } else {
            f64::INFINITY
        };
        if version >= VERSION_CHECKED {
            let body = r.at;
            let stored = r.u32()?;
            let computed = crc32(&bytes[..body]);
            if stored != computed {
                return Err(InputError::new(format!(
                    "state: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the state is damaged"
                )));
            }
        }
        if r.at != bytes.len() {
            return Err(InputError::new(format!("state has {} trailing bytes", bytes.len() - r.at)));
        }
        if let Some((nb_saved, ids)) = saved_rigid {
            self.restore_rigid_set(nb_saved, &ids)?;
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
            contact_dynamic,
            extension: !(same && same_masses),
        });
        Ok(())
    }
}
