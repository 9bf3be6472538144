//! Phases 3 to 5 of a step: the contact shapes at the current positions and the
//! Verlet list (rebuilt only when something moved more than half the skin), the
//! narrow phase and force law pair by pair in parallel ([`crate::contact::pipeline`]),
//! and the scatter of the contact points' forces onto the nodes in pair order, in
//! parallel blocks of nodes.

use rayon::prelude::*;

use super::{BODY_CHUNK, ELEM_CHUNK, NODE_CHUNK, PAIR_CHUNK, RIGID, Simulation};
use crate::contact::broad_phase::{BroadPhase, BuildInput};
use crate::contact::law::PairLaw;
use crate::contact::pipeline::{BodyInfo, ChunkOut, NarrowContext, ObstacleNow, ShapeInfo};
use crate::contact::{ContactPoint, History, MAX_POINTS, NodeWeights, OBSTACLE_BIT, Polygon};
use crate::error::Failure;
use crate::math::{Vec2, cross};
use crate::obstacle::ObstacleShape;

/// The contact stage's data: laws, shapes, the Verlet list, the contact points of the
/// step, and the contact forces the ledger and the stable step read.
pub(super) struct ContactStage {
    /// Law of each material pair (`rows x rows`, the last row obstacles').
    pub(super) laws: Vec<PairLaw>,
    /// Law of each obstacle with each material.
    pub(super) obstacle_laws: Vec<PairLaw>,
    /// Body of each contact shape.
    pub(super) shape_body: Vec<u32>,
    /// Size, material, element and body of each contact shape.
    pub(super) shape_info: Vec<ShapeInfo>,
    /// What the dashpot needs of each body, now.
    pub(super) body_info: Vec<BodyInfo>,
    /// The contact shapes at the current positions.
    pub(super) shapes: Vec<Polygon>,
    /// The obstacles at the current time.
    pub(super) obstacle_now: Vec<ObstacleNow>,
    /// The Verlet list.
    pub(super) broad: BroadPhase,
    /// Contact points per chunk of pairs, of which the first `n_out` are this step's.
    pub(super) out: Vec<ChunkOut>,
    pub(super) n_out: usize,
    /// Upper bound of any node's displacement since the last list build, m.
    pub(super) max_disp: f64,
    /// The dashpots' force on each body (N) and torque about its centre (N m) this step.
    pub(super) body_damping: Vec<(Vec2, f64)>,
    /// Those forces spread over the nodes (see `contact::damping`), N.
    pub(super) node_damping: Vec<Vec2>,
    /// The friction forces (their couples included) on each node this step, N: the
    /// ledger's friction work is their power, with no second pass over the contacts.
    pub(super) node_friction: Vec<Vec2>,
    /// The friction forces on each obstacle this step, N (the same for obstacles).
    pub(super) obstacle_friction: Vec<Vec2>,
    /// Per node, the Gershgorin row sum of the contact stiffness `M^-1/2 K_c M^-1/2`
    /// at the last step before a step update (1/s^2), for the contact limit.
    pub(super) contact_rows: Vec<f64>,
    /// Force exerted by the bodies on each obstacle this step, N.
    pub(super) reactions: Vec<Vec2>,
    /// Energy in the tangential springs this step, J.
    pub(super) spring_energy: f64,
}

/// The share of a node of mass `mass` (kg) at `x` (m) in a force `f` (N) and torque `tau`
/// (N m) on its body, spread as a rigid motion: `m (f / M + tau / J perp(x - c))`, N.
#[inline(always)]
fn rigid_share(mass: f64, x: Vec2, body: &BodyInfo, f: Vec2, tau: f64) -> Vec2 {
    let rot = if body.polar > 0.0 { tau / body.polar } else { 0.0 };
    mass * (f * body.inv_mass + rot * crate::math::perp(x - body.centre))
}

impl Simulation {
    /// Phase 3: the contact shapes at the current positions, and the Verlet list rebuilt
    /// if a node or an obstacle moved more than half the skin since it was built.
    pub(super) fn broad_phase(&mut self) {
        self.update_shapes();
        let broad = &self.contact.broad;
        let max_obstacle = self.obstacles.iter().zip(&broad.obstacle_at_build).map(|(o, p)| (o.position(self.time) - p).norm()).fold(0.0, f64::max);
        if broad.needs_rebuild(self.contact.max_disp, max_obstacle) || broad.obstacle_at_build.len() != self.obstacles.len() {
            self.rebuild();
        }
    }

    /// The contact shapes and the bodies' motion (for the dashpot) at the current
    /// positions, and the obstacles at the current time.
    pub(super) fn update_shapes(&mut self) {
        let m = &self.model;
        let x = &self.x;
        self.pool.install(|| {
            self.contact.shapes.par_chunks_mut(ELEM_CHUNK).enumerate().for_each(|(ci, ss)| {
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
                        s.set_vertices(&v[..len]);
                    }
                    s.nodes = *cn;
                }
            });
            // Centres of mass, velocities and spins, for the dashpot.
            let (rigid_index, rigid, v) = (&self.rigid.index, &self.rigid.states, &self.v);
            self.contact.body_info.par_chunks_mut(BODY_CHUNK).enumerate().for_each(|(ci, bs)| {
                for (k, bi) in bs.iter_mut().enumerate() {
                    let b = ci * BODY_CHUNK + k;
                    let body = &m.bodies[b];
                    if body.rigid {
                        let r = &rigid[rigid_index[b] as usize];
                        (bi.centre, bi.velocity, bi.spin) = (r.centre, r.velocity, r.spin);
                        bi.polar = m.body_nodes(b).iter().map(|&n| m.mass[n as usize] * (x[n as usize] - r.centre).norm_squared()).sum();
                        continue;
                    }
                    let (mut c, mut p) = (Vec2::zeros(), Vec2::zeros());
                    for &n in m.body_nodes(b) {
                        let (mass, n) = (m.mass[n as usize], n as usize);
                        c += mass * x[n];
                        p += mass * v[n];
                    }
                    c *= bi.inv_mass;
                    p *= bi.inv_mass;
                    let (mut l, mut j) = (0.0, 0.0);
                    for &n in m.body_nodes(b) {
                        let (mass, n) = (m.mass[n as usize], n as usize);
                        let r = x[n] - c;
                        l += mass * cross(r, v[n] - p);
                        j += mass * r.norm_squared();
                    }
                    (bi.centre, bi.velocity, bi.spin, bi.polar) = (c, p, if j > 0.0 { l / j } else { 0.0 }, j);
                }
            });
        });
        self.contact.obstacle_now.clear();
        for o in &self.obstacles {
            let origin = o.position(self.time);
            let normal = match &o.shape {
                ObstacleShape::HalfPlane { normal } => *normal,
                ObstacleShape::Polygon { .. } => Vec2::zeros(),
            };
            self.contact.obstacle_now.push(ObstacleNow { polygon: o.polygon_at(self.time), origin, normal, velocity: o.velocity.value(self.time) });
        }
    }

    /// Rebuilds the Verlet list at the current shapes.
    pub(super) fn rebuild(&mut self) {
        let input = BuildInput { shapes: &self.contact.shapes, body: &self.contact.shape_body, obstacles: &self.obstacles, time: self.time };
        self.contact.broad.rebuild(&input, &self.pool);
        self.contact.max_disp = 0.0;
        let n_chunks = self.contact.broad.pairs.len().div_ceil(PAIR_CHUNK);
        if self.contact.out.len() < n_chunks {
            self.contact.out.resize_with(n_chunks, ChunkOut::default);
        }
        // The history of the pairs that survive the build, from the old list's chunk
        // stores (the last written) into the new list's.
        let c = &mut self.contact;
        for o in c.out.iter_mut() {
            o.hist_prev.clear();
        }
        let (old, pairs) = c.broad.lists_mut();
        let mut k = 0;
        for (i, p) in pairs.iter_mut().enumerate() {
            while k < old.len() && (old[k].a, old[k].b) < (p.a, p.b) {
                k += 1;
            }
            if k < old.len() && (old[k].a, old[k].b) == (p.a, p.b) && old[k].n_hist > 0 {
                let (n, at) = (old[k].n_hist as usize, old[k].hist_at as usize);
                let mut entries = [History::default(); MAX_POINTS];
                entries[..n].copy_from_slice(&c.out[k / PAIR_CHUNK].hist[at..at + n]);
                let to = &mut c.out[i / PAIR_CHUNK].hist_prev;
                p.hist_at = to.len() as u32;
                p.n_hist = n as u8;
                to.extend_from_slice(&entries[..n]);
            }
        }
        for o in c.out.iter_mut() {
            std::mem::swap(&mut o.hist, &mut o.hist_prev);
        }
        self.stats.pairs = self.contact.broad.pairs.len();
        self.stats.builds = self.contact.broad.builds;
    }

    /// Phase 4: manifold, law and history of every candidate pair, in parallel chunks;
    /// the first failure (a contact too deep) in pair order.
    pub(super) fn narrow_phase(&mut self) -> Result<(), Failure> {
        let n_chunks = self.contact.broad.pairs.len().div_ceil(PAIR_CHUNK);
        self.contact.n_out = n_chunks;
        let ctx = NarrowContext {
            shapes: &self.contact.shapes,
            info: &self.contact.shape_info,
            bodies: &self.contact.body_info,
            inv_node_mass: &self.inv_mass,
            obstacles: &self.contact.obstacle_now,
            laws: &self.contact.laws,
            obstacle_laws: &self.contact.obstacle_laws,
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
        let (pairs, out) = (&mut self.contact.broad.pairs, &mut self.contact.out[..n_chunks]);
        let n_obstacles = self.obstacles.len();
        self.pool.install(|| {
            pairs.par_chunks_mut(PAIR_CHUNK).zip(out.par_iter_mut()).for_each(|(ps, o)| {
                // This step writes the history anew; the last step's is read.
                std::mem::swap(&mut o.hist, &mut o.hist_prev);
                o.hist.clear();
                o.clear(n_obstacles);
                for p in ps.iter_mut() {
                    ctx.pair(p, o);
                }
            });
        });
        match self.contact.out[..n_chunks].iter().find_map(|o| o.failure) {
            Some(f) => Err(f),
            None => Ok(()),
        }
    }

    /// Phase 5: adds the contact forces to the nodes, and the bodies' dashpots spread as
    /// rigid motions. In parallel blocks of nodes and bodies, each adding its own nodes'
    /// and bodies' shares point by point in pair order: every sum is the serial one, for
    /// any thread count. Returns the energy stored in the contact springs, J.
    pub(super) fn scatter(&mut self) -> f64 {
        let friction = self.config.effects.friction;
        let damping = self.config.effects.contact_damping;
        let rows = (self.step + 1) % self.config.dt_update_interval as u64 == 0;
        let c = &mut self.contact;
        let chunks = &c.out[..c.n_out];
        // What the chunks sum up, in chunk order.
        let (mut elastic, mut springs, mut count, mut max_depth) = (0.0, 0.0, 0, 0.0f64);
        let mut max_frac = self.stats.max_depth_fraction_run;
        c.reactions.fill(Vec2::zeros());
        c.obstacle_friction.clear();
        c.obstacle_friction.resize(self.obstacles.len(), Vec2::zeros());
        for o in chunks {
            elastic += o.sums.elastic;
            springs += o.sums.springs;
            count += o.points.len();
            max_depth = max_depth.max(o.sums.max_depth);
            max_frac = max_frac.max(o.max_depth_fraction);
            for (k, (r, f)) in o.on_obstacles.iter().enumerate() {
                c.reactions[k] += r;
                c.obstacle_friction[k] += f;
            }
        }
        let points = ScatterPoints { chunks, elem_body: &self.model.elem_body, kind: &self.node_kind, inv_mass: &self.inv_mass, friction, damping, rows };
        let mut whole = Block {
            node0: 0,
            body0: 0,
            force: &mut self.node_force,
            friction: &mut c.node_friction,
            damping: &mut c.node_damping,
            rows: &mut c.contact_rows,
            bodies: &mut c.body_damping,
        };
        let parts = self.pool.current_num_threads();
        if parts == 1 {
            whole.add_points::<true>(&points);
        } else {
            self.pool.install(|| whole.run(parts, &|mut b: Block| b.add_points::<false>(&points)));
        }
        // Forces on disk grains, spread over their nodes as a rigid motion (see `contact::circle`).
        let (nf, nfr, nd) = (&mut self.node_force, &mut c.node_friction, &mut c.node_damping);
        for o in chunks {
            for d in &o.on_disks {
                let info = &c.body_info[d.body as usize];
                for &n in self.model.body_nodes(d.body as usize) {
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
                    }
                }
            }
        }
        if damping {
            // The dashpots' forces on each body, spread over its nodes as a rigid motion.
            let (m, x, bodies, bd) = (&self.model, &self.x, &c.body_info, &c.body_damping);
            self.pool.install(|| {
                nf.par_chunks_mut(NODE_CHUNK).zip(nd.par_chunks_mut(NODE_CHUNK)).enumerate().for_each(|(ci, (nf, nd))| {
                    for (k, (f_n, d_n)) in nf.iter_mut().zip(nd).enumerate() {
                        let n = ci * NODE_CHUNK + k;
                        let b = m.node_body[n] as usize;
                        let (f, tau) = bd[b];
                        if f == Vec2::zeros() && tau == 0.0 {
                            continue;
                        }
                        let d = rigid_share(m.mass[n], x[n], &bodies[b], f, tau);
                        *d_n += d;
                        *f_n += d;
                    }
                });
            });
        }
        if rows {
            let row = c.contact_rows.iter().fold(0.0f64, |a, &b| a.max(b));
            let zl = if damping { self.config.local_damping } else { 0.0 };
            self.contact_dynamic = if row > 0.0 { 2.0 / row.sqrt() * ((1.0 + zl * zl).sqrt() - zl) } else { f64::INFINITY };
        }
        c.spring_energy = springs;
        self.stats.contact_points = count;
        self.stats.max_depth = max_depth;
        self.stats.max_depth_run = self.stats.max_depth_run.max(max_depth);
        self.stats.max_depth_fraction_run = max_frac;
        elastic
    }
}

/// What every block of the scatter reads: the step's contact points and what they need.
struct ScatterPoints<'a> {
    chunks: &'a [ChunkOut],
    /// Body of each element.
    elem_body: &'a [u32],
    /// FREE, RIGID or CONSTRAINED per node, and 1 / lumped mass, 1/kg.
    kind: &'a [u8],
    inv_mass: &'a [f64],
    /// Friction and contact damping on; the contact rows wanted this step.
    friction: bool,
    damping: bool,
    rows: bool,
}

/// One task of the scatter: a range of nodes (from `node0`) and of bodies (from `body0`),
/// with the slices of the per-node and per-body sums it owns.
struct Block<'a> {
    node0: usize,
    body0: usize,
    /// Force on each node (the elements' already in), its friction and damping parts, N.
    force: &'a mut [Vec2],
    friction: &'a mut [Vec2],
    damping: &'a mut [Vec2],
    /// The nodes' contact rows, 1/s^2 (see `ContactStage::contact_rows`).
    rows: &'a mut [f64],
    /// The dashpots' force (N) and torque (N m) on each body.
    bodies: &'a mut [(Vec2, f64)],
}

impl Block<'_> {
    /// Splits into `parts` blocks of about equal node and body counts and runs `f` on each,
    /// in parallel.
    fn run(self, parts: usize, f: &(impl Fn(Block) + Sync)) {
        if parts <= 1 {
            return f(self);
        }
        let left = parts / 2;
        let nm = self.force.len() * left / parts;
        let bm = self.bodies.len() * left / parts;
        let (f0, f1) = self.force.split_at_mut(nm);
        let (r0, r1) = self.friction.split_at_mut(nm);
        let (d0, d1) = self.damping.split_at_mut(nm);
        let (w0, w1) = self.rows.split_at_mut(nm);
        let (b0, b1) = self.bodies.split_at_mut(bm);
        let low = Block { node0: self.node0, body0: self.body0, force: f0, friction: r0, damping: d0, rows: w0, bodies: b0 };
        let high = Block { node0: self.node0 + nm, body0: self.body0 + bm, force: f1, friction: r1, damping: d1, rows: w1, bodies: b1 };
        rayon::join(|| low.run(left, f), || high.run(parts - left, f));
    }

    /// Adds every point's shares on this block's nodes and bodies, in point order (`ALL`:
    /// the block holds every node and body, and nothing needs testing).
    fn add_points<const ALL: bool>(&mut self, s: &ScatterPoints) {
        if s.friction {
            self.friction.fill(Vec2::zeros());
        }
        if s.damping {
            self.damping.fill(Vec2::zeros());
            self.bodies.fill((Vec2::zeros(), 0.0));
        }
        if s.rows {
            self.rows.fill(0.0);
        }
        let (n0, nn, b0, nb) = (self.node0 as u32, self.force.len() as u32, self.body0 as u32, self.bodies.len() as u32);
        let mine = |n: u32| ALL || n.wrapping_sub(n0) < nn;
        let my_body = |b: u32| ALL || b.wrapping_sub(b0) < nb;
        // Whether a chunk's range `(lo, hi)` (empty if lo > hi) meets `start..start + len`.
        let meets = |(lo, hi): (u32, u32), start: u32, len: u32| lo <= hi && hi >= start && lo < start + len;
        for o in s.chunks {
            // Bodies matter only for the dashpot's sums.
            if !ALL && !meets(o.sums.nodes, n0, nn) && !(s.damping && meets(o.sums.bodies, b0, nb)) {
                continue;
            }
            for c in &o.points {
                self.add_point(c, s, &mine, &my_body);
            }
        }
    }

    /// A point's force `sign f` (N) on one side's nodes (`w`) of this block (`mine`), its
    /// friction part `sign ft` and the local dashpot's `sign local`, N.
    #[inline(always)]
    fn add_side(&mut self, w: &NodeWeights, sign: f64, f: Vec2, ft: Option<Vec2>, local: Vec2, mine: &impl Fn(u32) -> bool) {
        for k in 0..2 {
            if w.w[k] != 0.0 && mine(w.nodes[k]) {
                let n = w.nodes[k] as usize - self.node0;
                self.force[n] += sign * (w.w[k] * f);
                if let Some(ft) = ft {
                    self.friction[n] += sign * (w.w[k] * ft);
                }
                if local != Vec2::zeros() {
                    let d = sign * (w.w[k] * local);
                    self.damping[n] += d;
                    self.force[n] += d;
                }
            }
        }
    }

    /// One point's shares on this block's nodes (`mine`) and bodies (`my_body`).
    #[inline(always)]
    fn add_point(&mut self, c: &ContactPoint, s: &ScatterPoints, mine: &impl Fn(u32) -> bool, my_body: &impl Fn(u32) -> bool) {
        let obstacle = c.b & OBSTACLE_BIT != 0;
        let n0 = self.node0;
        if s.rows && c.depth > 0.0 {
            // Gershgorin row of k g g^T scaled by M^-1/2: g = (w_a, -w_b) on deformable nodes.
            let k = c.fn_elastic / (c.depth * c.elastic_scale as f64);
            let mut g = [(0u32, 0.0f64); 4];
            let mut ng = 0;
            let sides: &[&NodeWeights] = if obstacle { &[&c.on_a] } else { &[&c.on_a, &c.on_b] };
            for w in sides {
                for j in 0..2 {
                    if w.w[j] != 0.0 && s.kind[w.nodes[j] as usize] != RIGID {
                        g[ng] = (w.nodes[j], w.w[j].abs() * s.inv_mass[w.nodes[j] as usize].sqrt());
                        ng += 1;
                    }
                }
            }
            let sum: f64 = g[..ng].iter().map(|x| x.1).sum();
            for &(n, gi) in &g[..ng] {
                if mine(n) {
                    self.rows[n as usize - n0] += k * gi * sum;
                }
            }
        }
        let f = c.fn_elastic * c.normal + c.ft;
        let tangential = s.friction && c.ft != Vec2::zeros();
        // The local dashpot pushes the contact nodes (see `contact::damping`).
        let local = if s.damping && c.fn_local != 0.0 { c.fn_local * c.normal } else { Vec2::zeros() };
        // The same sums in the same order as one serial pass: A's nodes, the couple, B's nodes.
        let ft = if tangential { Some(c.ft) } else { None };
        self.add_side(&c.on_a, 1.0, f, ft, local, mine);
        if c.couple != 0.0 {
            let face = if c.couple_on_a { &c.on_a } else { &c.on_b };
            let fc = c.couple * c.normal;
            for (node, sign) in [(face.nodes[0], 1.0), (face.nodes[1], -1.0)] {
                if mine(node) {
                    self.force[node as usize - n0] += sign * fc;
                    self.friction[node as usize - n0] += sign * fc;
                }
            }
        }
        if !obstacle {
            self.add_side(&c.on_b, -1.0, f, ft, local, mine);
        }
        if s.damping {
            // The bodies' dashpot, less the local one's reaction (see `contact::damping`).
            let fd = c.damping_force() - c.fn_local;
            if fd != 0.0 {
                let ba = s.elem_body[c.a as usize];
                if my_body(ba) {
                    let a = &mut self.bodies[(ba - self.body0 as u32) as usize];
                    a.0 += fd * c.normal;
                    a.1 += fd * c.arm_a;
                }
                if !obstacle {
                    let bb = s.elem_body[c.b as usize];
                    if my_body(bb) {
                        let b = &mut self.bodies[(bb - self.body0 as u32) as usize];
                        b.0 -= fd * c.normal;
                        b.1 -= fd * c.arm_b;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// The scatter's split gives every node and every body to exactly one block, in
    /// contiguous ranges of nearly equal size, with each block's slices aligned.
    #[test]
    fn block_split_covers_every_node_and_body_once() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        for (n_nodes, n_bodies) in [(0, 0), (1, 1), (5, 2), (1000, 3), (4551, 1517)] {
            for parts in 1..=7 {
                let (mut f, mut r, mut d, mut w) = (vec![Vec2::zeros(); n_nodes], vec![Vec2::zeros(); n_nodes], vec![Vec2::zeros(); n_nodes], vec![0.0; n_nodes]);
                let mut b = vec![(Vec2::zeros(), 0.0); n_bodies];
                let whole = Block { node0: 0, body0: 0, force: &mut f, friction: &mut r, damping: &mut d, rows: &mut w, bodies: &mut b };
                let seen = Mutex::new(Vec::new());
                pool.install(|| {
                    whole.run(parts, &|blk: Block| {
                        let n = blk.force.len();
                        assert!(blk.friction.len() == n && blk.damping.len() == n && blk.rows.len() == n, "slices of one block differ in length");
                        // Mark what the block owns, so that a node given twice shows.
                        for x in blk.rows.iter_mut() {
                            *x += 1.0;
                        }
                        for x in blk.bodies.iter_mut() {
                            x.1 += 1.0;
                        }
                        seen.lock().unwrap().push((blk.node0, n, blk.body0, blk.bodies.len()));
                    })
                });
                let mut seen = seen.into_inner().unwrap();
                assert_eq!(seen.len(), parts, "{parts} parts over {n_nodes} nodes");
                assert!(w.iter().all(|&x| x == 1.0) && b.iter().all(|x| x.1 == 1.0), "a node or body owned by no block or two");
                seen.sort();
                let (mut node, mut body) = (0, 0);
                for &(n0, nn, b0, nb) in &seen {
                    assert_eq!((n0, b0), (node, body), "blocks not contiguous: {seen:?}");
                    (node, body) = (n0 + nn, b0 + nb);
                }
                assert_eq!((node, body), (n_nodes, n_bodies));
                let spread = |k: fn(&(usize, usize, usize, usize)) -> usize| seen.iter().map(k).max().unwrap() - seen.iter().map(k).min().unwrap();
                assert!(spread(|s| s.1) <= 1 && spread(|s| s.3) <= 1, "uneven blocks for {parts} parts: {seen:?}");
            }
        }
    }
}
