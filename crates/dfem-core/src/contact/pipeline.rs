//! The contact stage of a step, pair by pair: manifold (separating axis or
//! parry2d), force law with the pair's friction history, and the contact points
//! that the force scatter and the energy ledger read afterwards.

use crate::config::NarrowPhase;
use crate::contact::law::{PairLaw, PointState};
use crate::contact::narrow_phase::{polygon_half_plane, polygon_polygon_cached, polygon_polygon_into, separated_along_cached};
use crate::contact::parry_manifold::polygon_polygon_parry;
use crate::contact::{ContactPoint, EdgeWeights, History, MAX_POINTS, Manifold, NodeWeights, OBSTACLE_BIT, Pair, Polygon};
use crate::error::{Failure, FailureKind};
use crate::math::Vec2;

/// Contact points (and the first failure) found by one parallel chunk of pairs, in pair order.
#[derive(Debug, Default)]
pub(crate) struct ChunkOut {
    pub(crate) points: Vec<ContactPoint>,
    pub(crate) failure: Option<Failure>,
    /// Deepest overlap over the smaller inradius among these points.
    pub(crate) max_depth_fraction: f64,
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
    /// Mass of its body, kg.
    pub(crate) mass: f64,
    /// Inradius of its element, m.
    pub(crate) inradius: f64,
    /// Material index.
    pub(crate) material: u32,
    /// Element index.
    pub(crate) element: u32,
}

/// Read-only context of the narrow phase.
pub(crate) struct NarrowContext<'a> {
    /// Current contact shapes.
    pub(crate) shapes: &'a [Polygon],
    /// Their masses, sizes, materials, elements.
    pub(crate) info: &'a [ShapeInfo],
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
    /// Node velocities at the half step before, m/s.
    pub(crate) v_prev: &'a [Vec2],
    /// Time increment, s.
    pub(crate) dt: f64,
    /// Contact damping on.
    pub(crate) damping: bool,
    /// Friction on.
    pub(crate) friction: bool,
    /// Allowed overlap as a fraction of the smaller inradius.
    pub(crate) penetration: f64,
    /// Which narrow phase.
    pub(crate) kind: NarrowPhase,
}

impl NarrowContext<'_> {
    #[inline(always)]
    fn weights(shape: &Polygon, w: &EdgeWeights) -> NodeWeights {
        if w.i == w.j {
            NodeWeights { nodes: [shape.nodes[w.i as usize], u32::MAX], w: [1.0, 0.0] }
        } else {
            NodeWeights { nodes: [shape.nodes[w.i as usize], shape.nodes[w.j as usize]], w: [1.0 - w.t, w.t] }
        }
    }

    /// Velocity at the point at the last half step, and predicted at the current
    /// time, `v_n ~ (3 v_{n-1/2} - v_{n-3/2}) / 2` (for the dashpot: second order).
    #[inline(always)]
    fn velocity(&self, w: &NodeWeights) -> (Vec2, Vec2) {
        let (mut s, mut p) = (Vec2::zeros(), Vec2::zeros());
        for k in 0..2 {
            if w.w[k] != 0.0 {
                let n = w.nodes[k] as usize;
                s += w.w[k] * self.v[n];
                p += w.w[k] * self.v_prev[n];
            }
        }
        (s, 1.5 * s - 0.5 * p)
    }

    /// Manifold, law and history update of one candidate pair.
    #[inline(always)]
    pub(crate) fn pair(&self, p: &mut Pair, out: &mut ChunkOut) {
        let a = p.a as usize;
        let sa = &self.shapes[a];
        let ia = self.info[a];
        let obstacle = p.with_obstacle();
        let manifold;
        let (law, inr_b, v_obstacle, sb);
        if obstacle {
            let o = (p.b & !OBSTACLE_BIT) as usize;
            let on = &self.obstacles[o];
            manifold = match &on.polygon {
                Some(poly) if sa.aabb.overlaps(&poly.aabb) => polygon_polygon_cached(sa, poly, 1e-3 * ia.inradius, &mut p.axis),
                Some(_) => Manifold::new(),
                None => polygon_half_plane(sa, on.origin, on.normal),
            };
            (law, inr_b, v_obstacle, sb) = (&self.obstacle_laws[o * self.n_materials + ia.material as usize], ia.inradius, on.velocity, sa);
        } else {
            let b = p.b as usize;
            sb = &self.shapes[b];
            // Fast exits: boxes apart, or the cached separating axis still separates.
            if !sa.aabb.overlaps(&sb.aabb) || separated_along_cached(sa, sb, p.axis) {
                p.n_hist = 0;
                return;
            }
            let ib = self.info[b];
            manifold = match self.kind {
                NarrowPhase::Sat => {
                    let mut m = Manifold::new();
                    polygon_polygon_into(sa, sb, 1e-3 * ia.inradius.min(ib.inradius), &mut p.axis, &mut m);
                    m
                }
                NarrowPhase::Parry => polygon_polygon_parry(sa, sb),
            };
            (law, inr_b, v_obstacle) = (&self.laws[ia.material as usize * self.rows + ib.material as usize], ib.inradius, Vec2::zeros());
        }
        if manifold.is_empty() {
            p.n_hist = 0;
            return;
        }
        const INV_SQRT: [f64; 3] = [0.0, 1.0, std::f64::consts::FRAC_1_SQRT_2];
        // m_eff = reduced mass / points: the dashpot 2 zeta sqrt(k_n m_eff).
        let dashpot = if self.damping { law.dashpot_factor() * p.sqrt_reduced_mass as f64 * INV_SQRT[manifold.len()] } else { 0.0 };
        let eb = if obstacle { p.b } else { self.info[p.b as usize].element };
        let inr = ia.inradius.min(inr_b);
        let limit = self.penetration * inr;
        let friction = self.friction && law.friction > 0.0;
        let inv_kt = if law.kt > 0.0 { 0.5 / law.kt } else { 0.0 };
        let mut hist = [History::default(); MAX_POINTS];
        let mut n_hist = 0;
        for pt in manifold.as_slice() {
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
            let on_a = Self::weights(sa, &pt.on_a);
            let (on_b, vb) = if obstacle {
                (NodeWeights { nodes: [u32::MAX; 2], w: [0.0; 2] }, (v_obstacle, v_obstacle))
            } else {
                let w = Self::weights(sb, &pt.on_b);
                (w, self.velocity(&w))
            };
            let va = self.velocity(&on_a);
            let mut xi = Vec2::zeros();
            for k in 0..p.n_hist as usize {
                if p.hist[k].key == pt.key {
                    xi = p.hist[k].xi;
                }
            }
            let v_rel = va.0 - vb.0;
            let state = PointState { depth: pt.depth, normal: pt.normal, v_rel, vn_now: (va.1 - vb.1).dot(&pt.normal), dashpot, xi };
            let f = law.force(&state, self.dt, self.damping, friction);
            if friction {
                hist[n_hist] = History { key: pt.key, xi: f.xi };
                n_hist += 1;
            }
            let vn = v_rel.dot(&pt.normal);
            out.points.push(ContactPoint {
                a: ia.element,
                b: eb,
                on_a,
                on_b,
                normal: pt.normal,
                depth: pt.depth,
                fn_elastic: f.fn_elastic,
                fn_total: f.fn_total,
                ft: f.ft,
                spring_energy: f.ft.norm_squared() * inv_kt,
                work: [-self.dt * (f.fn_total - f.fn_elastic) * vn, -self.dt * f.ft.dot(&(v_rel - vn * pt.normal))],
            });
        }
        p.hist = hist;
        p.n_hist = n_hist as u8;
    }
}
