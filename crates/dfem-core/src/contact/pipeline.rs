//! The contact stage of a step, pair by pair: manifold (node to face, or the
//! clipped and parry2d manifolds for comparison), the manifold's dashpot, the
//! force law with the pair's friction history, and the contact points that the
//! force scatter and the energy ledger read afterwards.

use crate::config::NarrowPhase;
use crate::contact::damping::{ManifoldMobility, local_damping, manifold_damping};
use crate::contact::law::{crossing_scale, PairLaw, PointState};
use crate::contact::narrow_phase::{
    polygon_half_plane, polygon_polygon_into, polygon_polygon_nodes_into, polygon_polygon_slab_into, segment_polygon_into, segment_segment_into,
    separated_along_cached,
};
use crate::contact::circle::{circle_circle_into, circle_half_plane, circle_polygon_into, circle_segment_into};
use crate::contact::parry_manifold::polygon_polygon_parry;
use crate::contact::{ContactPoint, EdgeWeights, History, MAX_POINTS, Manifold, NodeWeights, OBSTACLE_BIT, Pair, Polygon};
use crate::error::{Failure, FailureKind};
use crate::math::{Vec2, cross};

/// Contact points (and the first failure) found by one parallel chunk of pairs, in pair order.
#[derive(Debug, Default)]
pub(crate) struct ChunkOut {
    pub(crate) points: Vec<ContactPoint>,
    pub(crate) failure: Option<Failure>,
    /// Deepest overlap over the smaller inradius among these points.
    pub(crate) max_depth_fraction: f64,
    /// Forces on disk grains, in point order (applied to their rigid motion).
    pub(crate) on_disks: Vec<DiskForce>,
    /// The history of the chunk's pairs written this step (each pair's from its
    /// `hist_at`), and the one of the step before, which this step reads.
    pub(crate) hist: Vec<History>,
    pub(crate) hist_prev: Vec<History>,
    /// Sums over the chunk's points.
    pub(crate) sums: ChunkSums,
    /// Force of the chunk's points on each obstacle, and its friction part, N.
    pub(crate) on_obstacles: Vec<(Vec2, Vec2)>,
}

/// What the scatter reads of a chunk's points as a whole, summed in point order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChunkSums {
    /// Energy stored at the points (normal and friction springs), J.
    pub(crate) elastic: f64,
    /// The friction springs' share, J.
    pub(crate) springs: f64,
    /// Deepest overlap, m.
    pub(crate) max_depth: f64,
    /// Lowest and highest node and body the points act on (empty: low above high):
    /// a block of the scatter skips a chunk that acts on none of its own.
    pub(crate) nodes: (u32, u32),
    pub(crate) bodies: (u32, u32),
}

impl Default for ChunkSums {
    fn default() -> Self {
        ChunkSums { elastic: 0.0, springs: 0.0, max_depth: 0.0, nodes: (u32::MAX, 0), bodies: (u32::MAX, 0) }
    }
}

impl ChunkSums {
    /// Adds point `c`, which acts on body `body_a` and on `body_b` (none: an obstacle).
    #[inline(always)]
    fn add(&mut self, c: &ContactPoint, body_a: u32, body_b: Option<u32>) {
        let widen = |r: &mut (u32, u32), i: u32| *r = (r.0.min(i), r.1.max(i));
        self.elastic += c.normal_energy() + c.spring_energy;
        self.springs += c.spring_energy;
        self.max_depth = self.max_depth.max(c.depth);
        for w in [&c.on_a, &c.on_b] {
            for k in 0..2 {
                if w.nodes[k] != u32::MAX {
                    widen(&mut self.nodes, w.nodes[k]);
                }
            }
        }
        widen(&mut self.bodies, body_a);
        if let Some(b) = body_b {
            widen(&mut self.bodies, b);
        }
    }
}

impl ChunkOut {
    /// Empties the chunk's points, disk forces and sums for a new step with `n_obstacles`
    /// obstacles (the history is swapped and cleared by the caller).
    pub(crate) fn clear(&mut self, n_obstacles: usize) {
        self.points.clear();
        self.on_disks.clear();
        self.failure = None;
        self.max_depth_fraction = 0.0;
        self.sums = ChunkSums::default();
        self.on_obstacles.clear();
        self.on_obstacles.resize(n_obstacles, (Vec2::zeros(), Vec2::zeros()));
    }
}

/// A contact's force on a disk grain, applied to its rigid motion (see `contact::circle`).
/// Its point lies on the disk's centre line along the normal, so only friction turns it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DiskForce {
    /// The disk's body.
    pub(crate) body: u32,
    /// Elastic normal force, N.
    pub(crate) normal: Vec2,
    /// Friction force, N, and its torque about the centre, N m.
    pub(crate) friction: Vec2,
    pub(crate) torque: f64,
    /// The local dashpot's reaction (on the other body's ringing nodes), N.
    pub(crate) local: Vec2,
}

/// An obstacle's geometry and velocity at the current time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ObstacleNow {
    /// Solid polygon (polygon obstacles), m.
    pub(crate) polygon: Option<Polygon>,
    /// Position (half-planes: a point of the boundary), m.
    pub(crate) origin: Vec2,
    /// Half-plane normal into the free side (zero for polygons).
    pub(crate) normal: Vec2,
    /// Velocity, m/s.
    pub(crate) velocity: Vec2,
}

/// What the narrow phase needs of a contact shape, packed for locality.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShapeInfo {
    /// Inradius of its element, m.
    pub(crate) inradius: f64,
    /// Material index.
    pub(crate) material: u32,
    /// Element index (for a boundary segment, the element that owns it).
    pub(crate) element: u32,
    /// Body index.
    pub(crate) body: u32,
}

/// What the dashpot needs of a body (see [`crate::contact::damping`]).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct BodyInfo {
    /// 1 / mass, 1/kg.
    pub(crate) inv_mass: f64,
    /// 1 / polar moment of inertia about the centre of mass, 1/(kg m^2).
    pub(crate) inv_inertia: f64,
    /// Rigid body (its nodes have no motion of their own).
    pub(crate) rigid: bool,
    /// Centre of mass now, m.
    pub(crate) centre: Vec2,
    /// Velocity of the centre of mass at the last half step, m/s.
    pub(crate) velocity: Vec2,
    /// Spin (mass-weighted for a deformable body) at the last half step, rad/s.
    pub(crate) spin: f64,
    /// Polar moment `sum m |x - centre|^2` of its nodes now, kg m^2 (the dashpot's torque
    /// is spread with it).
    pub(crate) polar: f64,
}

/// Read-only context of the narrow phase.
pub(crate) struct NarrowContext<'a> {
    /// Current contact shapes.
    pub(crate) shapes: &'a [Polygon],
    /// Their sizes, materials, elements, bodies.
    pub(crate) info: &'a [ShapeInfo],
    /// Bodies now.
    pub(crate) bodies: &'a [BodyInfo],
    /// 1 / lumped mass of each node, 1/kg.
    pub(crate) inv_node_mass: &'a [f64],
    /// Obstacles now.
    pub(crate) obstacles: &'a [ObstacleNow],
    /// Law of each material pair (`rows x rows`, last row obstacles).
    pub(crate) laws: &'a [PairLaw],
    /// Law of each obstacle with each material.
    pub(crate) obstacle_laws: &'a [PairLaw],
    /// Rows of `laws` (materials + 1).
    pub(crate) rows: usize,
    /// Number of materials.
    pub(crate) n_materials: usize,
    /// Node velocities at the last half step, m/s.
    pub(crate) v: &'a [Vec2],
    /// Time increment, s.
    pub(crate) dt: f64,
    /// Contact damping on.
    pub(crate) damping: bool,
    /// Damping ratio of the contact nodes' own ringing (`Config::local_damping`).
    pub(crate) local_damping: f64,
    /// Friction on.
    pub(crate) friction: bool,
    /// Allowed overlap as a fraction of the smaller inradius.
    pub(crate) penetration: f64,
    /// Which narrow phase for polygon pairs.
    pub(crate) kind: NarrowPhase,
}

/// What the points' stage needs of a pair's shapes (see `NarrowContext::points`).
#[derive(Clone, Copy)]
struct PairShapes<'a> {
    sa: &'a Polygon,
    ia: ShapeInfo,
    /// B's shape (an obstacle's polygon, if it is one).
    sb: Option<&'a Polygon>,
    /// B's body (none for an obstacle).
    body_b: Option<&'a BodyInfo>,
    law: &'a PairLaw,
    /// B's size, material, element and body (none for an obstacle).
    ib: Option<ShapeInfo>,
    /// The obstacle's velocity (zero otherwise), m/s.
    v_obstacle: Vec2,
}

const NO_NODES: NodeWeights = NodeWeights { nodes: [u32::MAX; 2], w: [0.0; 2] };

impl NarrowContext<'_> {
    #[inline(always)]
    fn weights(shape: &Polygon, w: &EdgeWeights) -> NodeWeights {
        if w.i == w.j {
            NodeWeights { nodes: [shape.nodes[w.i as usize], u32::MAX], w: [1.0, 0.0] }
        } else {
            NodeWeights { nodes: [shape.nodes[w.i as usize], shape.nodes[w.j as usize]], w: [1.0 - w.t, w.t] }
        }
    }

    /// Where the point lies on `shape`, m.
    #[inline(always)]
    fn location(shape: &Polygon, w: &EdgeWeights) -> Vec2 {
        if w.i == w.j { shape.v[w.i as usize] } else { (1.0 - w.t) * shape.v[w.i as usize] + w.t * shape.v[w.j as usize] }
    }

    /// Velocity at the point at the last half step, m/s.
    #[inline(always)]
    fn velocity(&self, w: &NodeWeights) -> Vec2 {
        let mut s = Vec2::zeros();
        for k in 0..2 {
            if w.w[k] != 0.0 {
                s += w.w[k] * self.v[w.nodes[k] as usize];
            }
        }
        s
    }

    /// Manifold, law and history update of one candidate pair.
    #[inline(always)]
    pub(crate) fn pair(&self, p: &mut Pair, out: &mut ChunkOut) {
        let a = p.a as usize;
        let sa = &self.shapes[a];
        let ia = self.info[a];
        let obstacle = p.with_obstacle();
        let mut manifold = Manifold::new();
        let (law, ib, v_obstacle, sb, body_b);
        if obstacle {
            let o = (p.b & !OBSTACLE_BIT) as usize;
            let on = &self.obstacles[o];
            let limit = self.penetration * ia.inradius;
            match &on.polygon {
                Some(poly) if sa.aabb.overlaps(&poly.aabb) => {
                    if sa.is_circle() {
                        circle_polygon_into(sa, poly, true, &mut manifold)
                    } else if sa.is_segment() {
                        segment_polygon_into(sa, poly, 2.0 * limit, true, &mut manifold)
                    } else {
                        polygon_polygon_into(sa, poly, 1e-3 * ia.inradius, &mut p.axis, &mut manifold)
                    }
                }
                Some(_) => {}
                None if sa.is_circle() => manifold = circle_half_plane(sa, on.origin, on.normal),
                None => manifold = polygon_half_plane(sa, on.origin, on.normal),
            };
            (law, ib, v_obstacle, sb, body_b) = (&self.obstacle_laws[o * self.n_materials + ia.material as usize], None, on.velocity, on.polygon.as_ref(), None);
        } else {
            let b = p.b as usize;
            // Fast exits: boxes apart, or the cached separating axis still separates.
            let sbb = &self.shapes[b];
            if !sa.aabb.overlaps(&sbb.aabb) || separated_along_cached(sa, sbb, p.axis) {
                p.n_hist = 0;
                return;
            }
            let info_b = self.info[b];
            let reach = 2.0 * self.penetration * ia.inradius.min(info_b.inradius);
            match (sa.is_circle(), sbb.is_circle(), sa.is_segment(), sbb.is_segment()) {
                (true, true, ..) => circle_circle_into(sa, sbb, &mut manifold),
                (true, false, _, true) => circle_segment_into(sa, sbb, reach, true, &mut manifold),
                (false, true, true, _) => circle_segment_into(sbb, sa, reach, false, &mut manifold),
                (true, false, _, false) => circle_polygon_into(sa, sbb, true, &mut manifold),
                (false, true, false, _) => circle_polygon_into(sbb, sa, false, &mut manifold),
                (false, false, false, false) => match self.kind {
                    NarrowPhase::Sat => polygon_polygon_into(sa, sbb, 1e-3 * ia.inradius.min(info_b.inradius), &mut p.axis, &mut manifold),
                    NarrowPhase::NodeToFace => polygon_polygon_nodes_into(sa, sbb, &mut p.axis, &mut manifold),
                    NarrowPhase::Slab => polygon_polygon_slab_into(sa, sbb, 1e-3 * ia.inradius.min(info_b.inradius), &mut p.axis, &mut manifold),
                    NarrowPhase::Parry => manifold = polygon_polygon_parry(sa, sbb),
                },
                (false, false, true, false) => segment_polygon_into(sa, sbb, reach, true, &mut manifold),
                (false, false, false, true) => segment_polygon_into(sbb, sa, reach, false, &mut manifold),
                (false, false, true, true) => segment_segment_into(sa, sbb, reach, &mut manifold),
            }
            (law, ib, v_obstacle, sb, body_b) =
                (&self.laws[ia.material as usize * self.rows + info_b.material as usize], Some(info_b), Vec2::zeros(), Some(sbb), Some(&self.bodies[info_b.body as usize]));
        }
        if manifold.is_empty() {
            p.n_hist = 0;
            return;
        }
        // The points' stage, compiled once per kind of pair so that the common one
        // (two polygons) carries no test for circles or obstacles.
        let b_circle = !obstacle && sb.is_some_and(|s| s.is_circle());
        let shapes = PairShapes { sa, ia, sb, body_b, law, ib, v_obstacle };
        match (obstacle, sa.is_circle(), b_circle) {
            (false, false, false) => self.points::<false, false, false>(p, out, &manifold, &shapes),
            (false, true, false) => self.points::<false, true, false>(p, out, &manifold, &shapes),
            (false, false, true) => self.points::<false, false, true>(p, out, &manifold, &shapes),
            (false, true, true) => self.points::<false, true, true>(p, out, &manifold, &shapes),
            (true, false, _) => self.points::<true, false, false>(p, out, &manifold, &shapes),
            (true, true, _) => self.points::<true, true, false>(p, out, &manifold, &shapes),
        }
    }

    /// Dashpots, law, history and contact points of a pair's manifold: `OBSTACLE` if B is an
    /// obstacle, `A_CIRCLE` / `B_CIRCLE` if A / B is a disk grain's circle.
    #[inline(always)]
    fn points<const OBSTACLE: bool, const A_CIRCLE: bool, const B_CIRCLE: bool>(&self, p: &mut Pair, out: &mut ChunkOut, manifold: &Manifold, s: &PairShapes) {
        let PairShapes { sa, ia, sb, body_b, law, ib, v_obstacle } = *s;
        // B's element (or the obstacle's tag) and body (none for an obstacle); an obstacle's
        // overlap is measured against A's inradius alone.
        let (eb, body_index_b, inr) = match ib {
            Some(b) => (b.element, Some(b.body), ia.inradius.min(b.inradius)),
            None => (p.b, None, ia.inradius),
        };
        let limit = self.penetration * inr;
        let friction = self.friction && law.friction > 0.0;
        let inv_kt = if law.kt > 0.0 { 0.5 / law.kt } else { 0.0 };
        let body_a = &self.bodies[ia.body as usize];
        let points = manifold.as_slice();
        let n = points.len();

        // Kinematics of every point: weights, locations, relative velocities, mobility.
        let mut on_a = [NO_NODES; MAX_POINTS];
        let mut on_b = [NO_NODES; MAX_POINTS];
        let mut loc = [(Vec2::zeros(), Vec2::zeros()); MAX_POINTS];
        let mut v_rel = [Vec2::zeros(); MAX_POINTS];
        let (mut vn, mut depth) = ([0.0; MAX_POINTS], [0.0; MAX_POINTS]);
        let mut local = [0.0; MAX_POINTS];
        let mut arm = [(0.0, 0.0); MAX_POINTS];
        let mut mob = ManifoldMobility { n, ..Default::default() };
        let rigid_at = |b: &BodyInfo, p: Vec2| b.velocity + b.spin * crate::math::perp(p - b.centre);
        for (k, pt) in points.iter().enumerate() {
            // Each shape's boundary point (an obstacle's: A's pushed out by the overlap) ...
            let pa = if A_CIRCLE { sa.v[0] - sa.radius * pt.normal } else { Self::location(sa, &pt.on_a) };
            let pb = match sb {
                Some(sb) if B_CIRCLE => sb.v[0] + sb.radius * pt.normal,
                Some(sb) if !OBSTACLE => Self::location(sb, &pt.on_b),
                _ => pa + pt.depth * pt.normal,
            };
            // ... and a circle's force acts at the other's (between two circles, their middle),
            // so the pair's forces share one line of action (see `contact::circle`).
            let (pa, pb) = match (A_CIRCLE, B_CIRCLE) {
                (true, true) => (0.5 * (pa + pb), 0.5 * (pa + pb)),
                (true, false) => (pb, pb),
                (false, true) => (pa, pa),
                (false, false) => (pa, pb),
            };
            let va = if A_CIRCLE {
                rigid_at(body_a, pa)
            } else {
                on_a[k] = Self::weights(sa, &pt.on_a);
                self.velocity(&on_a[k])
            };
            let vb = match sb {
                Some(_) if B_CIRCLE => rigid_at(body_b.expect("a shape's body"), pb),
                Some(sb) if !OBSTACLE => {
                    on_b[k] = Self::weights(sb, &pt.on_b);
                    self.velocity(&on_b[k])
                }
                _ => v_obstacle,
            };
            loc[k] = (pa, pb);
            depth[k] = pt.depth;
            v_rel[k] = va - vb;
            // The dashpot damps the bodies' approach at the point (their rigid motion there),
            // not the contact nodes' own ringing: for a one-element grain the two agree, for
            // the disk only the body's motion carries the impact (see `contact::damping`).
            let vb_body = body_b.map(|b| rigid_at(b, pb)).unwrap_or(v_obstacle);
            vn[k] = (rigid_at(body_a, pa) - vb_body).dot(&pt.normal);
            // What the nodes' approach adds to the bodies' (their own ringing), and the
            // lumped mass it moves: damped at the contact, against the bodies' rigid motion.
            local[k] = v_rel[k].dot(&pt.normal) - vn[k];
            let sa_k = cross(pa - body_a.centre, pt.normal);
            let sb_k = body_b.map(|b| cross(pb - b.centre, pt.normal)).unwrap_or(0.0);
            arm[k] = (sa_k, sb_k);
        }
        let damping = if self.damping && law.damping_ratio > 0.0 {
            for pi in 0..n {
                for qi in 0..n {
                    let nn = points[pi].normal.dot(&points[qi].normal);
                    let mut w = body_a.inv_mass * nn + body_a.inv_inertia * arm[pi].0 * arm[qi].0;
                    if let Some(b) = body_b {
                        w += b.inv_mass * nn + b.inv_inertia * arm[pi].1 * arm[qi].1;
                    }
                    mob.w[pi][qi] = w;
                }
            }
            // A clip end's stiffer point (see `narrow_phase`) raises the manifold's stiffness.
            let stiffness = points.iter().map(|p| p.stiffness).sum::<f64>() / n as f64;
            manifold_damping(&mob, &depth, &vn, law.damping_ratio, law.kn * stiffness, self.dt)
        } else {
            [0.0; MAX_POINTS]
        };

        let hist_at = out.hist.len();
        let mut n_hist = 0;
        // The crossing factor only where the local dashpot damps the contact nodes' own
        // ringing: without it they ring at the elements' highest frequencies, and their
        // overlap's last two changes misfire as crossings (see `docs/contact.md`).
        let local_on = self.damping && self.local_damping > 0.0;
        let crossing_on = local_on;
        for (k, pt) in points.iter().enumerate() {
            // The local dashpot (see `contact::damping`): 2 zeta_local sqrt(k_n m_node) on the
            // nodes' own approach, capped like the bodies' one.
            let mut local_force = 0.0;
            if local_on {
                let mut inv_m = 0.0;
                for (w, rigid) in [(&on_a[k], body_a.rigid), (&on_b[k], body_b.map(|b| b.rigid).unwrap_or(true))] {
                    if !rigid {
                        for j in 0..2 {
                            if w.w[j] != 0.0 {
                                inv_m += w.w[j] * w.w[j] * self.inv_node_mass[w.nodes[j] as usize];
                            }
                        }
                    }
                }
                if inv_m > 0.0 {
                    local_force = local_damping(local[k], inv_m, self.local_damping, law.kn * pt.stiffness, self.dt);
                }
            }
            out.max_depth_fraction = out.max_depth_fraction.max(pt.depth / inr);
            if pt.depth > limit && out.failure.is_none() {
                out.failure = Some(Failure {
                    kind: FailureKind::DeepPenetration,
                    element: Some(ia.element as usize),
                    node: None,
                    quantity: "overlap depth (m)",
                    value: pt.depth,
                    limit,
                });
            }
            let mut xi = Vec2::zeros();
            let mut previous = None;
            let last = if p.n_hist > 0 { &out.hist_prev[p.hist_at as usize..][..p.n_hist as usize] } else { &[] };
            for h in last {
                if h.key == pt.key {
                    xi = h.xi;
                    previous = Some((h.depth, h.rate));
                }
            }
            // The overlap's motion over the last step: measured if the point was there
            // (unknown, NaN, for a state from before version 7), else from the approach.
            let approach = (-v_rel[k].dot(&pt.normal)).max(0.0) * self.dt;
            let crossing = if crossing_on { crossing_scale(pt.depth, approach, previous) } else { 1.0 };
            let state = PointState { depth: pt.depth, normal: pt.normal, v_rel: v_rel[k], damping_force: damping[k], xi, stiffness: pt.stiffness, crossing };
            let f = law.force(&state, self.dt, friction);
            // History only for what uses it: the friction spring, the crossing factor.
            if friction || crossing_on {
                let rate = previous.map_or(approach, |(last, _)| pt.depth - last);
                out.hist.push(History { key: pt.key, xi: f.xi, depth: pt.depth, rate });
                n_hist += 1;
            }
            // The couple that puts the friction force's line of action through one point.
            let (mut couple, mut couple_on_a) = (0.0, false);
            if !OBSTACLE && f.ft != Vec2::zeros() {
                let (face, on_a_face) = if pt.on_a.i != pt.on_a.j { (Some((sa, &pt.on_a)), true) } else { (sb.map(|s| (s, &pt.on_b)), false) };
                if let Some((shape, w)) = face {
                    let (f0, f1) = (shape.v[w.i as usize], shape.v[w.j as usize]);
                    let den = cross(f0 - f1, pt.normal);
                    if den != 0.0 {
                        couple = -cross(loc[k].0 - loc[k].1, f.ft) / den;
                        couple_on_a = on_a_face;
                    }
                }
            }
            // A disk grain takes the force on its rigid motion, at the pair's point.
            if A_CIRCLE || B_CIRCLE {
                let on = |body: u32, centre: Vec2, p: Vec2, sign: f64| DiskForce {
                    body,
                    normal: sign * f.fn_elastic * pt.normal,
                    friction: sign * f.ft,
                    torque: sign * cross(p - centre, f.ft),
                    local: sign * local_force * pt.normal,
                };
                if A_CIRCLE {
                    out.on_disks.push(on(ia.body, body_a.centre, loc[k].0, 1.0));
                }
                if let (true, Some(b)) = (B_CIRCLE, body_b) {
                    out.on_disks.push(on(body_index_b.expect("a shape's body"), b.centre, loc[k].1, -1.0));
                }
            }
            let c = ContactPoint {
                a: ia.element,
                b: eb,
                arm_a: arm[k].0,
                arm_b: arm[k].1,
                on_a: on_a[k],
                on_b: on_b[k],
                normal: pt.normal,
                depth: pt.depth,
                fn_elastic: f.fn_elastic,
                elastic_scale: crossing as f32,
                fn_total: f.fn_total,
                fn_local: local_force,
                ft: f.ft,
                couple,
                couple_on_a,
                spring_energy: f.ft.norm_squared() * inv_kt,
            };
            out.sums.add(&c, ia.body, body_index_b);
            if OBSTACLE {
                let o = &mut out.on_obstacles[(p.b & !OBSTACLE_BIT) as usize];
                o.0 -= c.force();
                o.1 += c.ft;
            }
            out.points.push(c);
        }
        p.hist_at = hist_at as u32;
        p.n_hist = n_hist as u8;
    }
}
