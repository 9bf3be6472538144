//! Contact manifolds from parry2d's general path (GJK distance/penetration
//! plus polygonal-feature clipping, `contact_manifold_pfm_pfm`), converted to
//! dfem's [`Manifold`]. Kept for general shapes, for cross-checking the
//! separating-axis narrow phase, and for the benchmark that compares the two.
//!
//! Pitfalls designed around: a manifold is created fresh for each query (parry's
//! early-exit update would keep stale points of shapes rebuilt at an identity
//! pose); predictive points (distance >= 0) are dropped; shapes are expressed
//! relative to a nearby origin for precision; parry's feature ids are not used
//! as keys (they change as points slide): the key is the nearest vertex.

use super::{EdgeWeights, Manifold, ManifoldPoint, Polygon};
use crate::math::Vec2;
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::query::{ContactManifold, details::contact_manifold_pfm_pfm};
use parry2d_f64::shape::{PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, SupportMap};

/// A small convex polygon as a parry support map with polygonal features.
struct ParryPolygon {
    n: usize,
    v: [Vector; 4],
    normal: [Vector; 4],
}

impl ParryPolygon {
    fn new(p: &Polygon, origin: Vec2) -> Self {
        let mut s = ParryPolygon { n: p.n, v: [Vector::ZERO; 4], normal: [Vector::ZERO; 4] };
        for i in 0..p.n {
            let x = p.v[i] - origin;
            s.v[i] = Vector::new(x.x, x.y);
            s.normal[i] = Vector::new(p.normal[i].x, p.normal[i].y);
        }
        s
    }
}

impl SupportMap for ParryPolygon {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let mut best = self.v[0];
        let mut d = best.dot(dir);
        for i in 1..self.n {
            let di = self.v[i].dot(dir);
            if di > d {
                d = di;
                best = self.v[i];
            }
        }
        best
    }
}

impl PolygonalFeatureMap for ParryPolygon {
    fn local_support_feature(&self, dir: Vector, out: &mut PolygonalFeature) {
        let mut best = 0;
        let mut d = self.normal[0].dot(dir);
        for i in 1..self.n {
            let di = self.normal[i].dot(dir);
            if di > d {
                d = di;
                best = i;
            }
        }
        let j = (best + 1) % self.n;
        *out = PolygonalFeature {
            vertices: [self.v[best], self.v[j]],
            vids: [PackedFeatureId::vertex(2 * best as u32), PackedFeatureId::vertex(2 * j as u32)],
            fid: PackedFeatureId::face(2 * best as u32 + 1),
            num_vertices: 2,
        };
    }
}

/// Closest point of `p`'s boundary to `x`: the edge and the weight along it, and the distance.
fn locate_on_boundary(p: &Polygon, x: Vec2) -> (EdgeWeights, f64) {
    let mut best = (EdgeWeights::default(), f64::INFINITY);
    for i in 0..p.n {
        let j = (i + 1) % p.n;
        let e = p.v[j] - p.v[i];
        let t = ((x - p.v[i]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
        let d = (p.v[i] + t * e - x).norm();
        if d < best.1 {
            best = (EdgeWeights { i: i as u8, j: j as u8, t }, d);
        }
    }
    best
}

/// Nearest vertex of `p` to `x`, and its distance.
fn nearest_vertex(p: &Polygon, x: Vec2) -> (usize, f64) {
    (0..p.n).map(|i| (i, (p.v[i] - x).norm())).fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
}

/// Contact manifold of two convex polygons computed by parry2d (shape 1 = B, shape 2 = A).
pub fn polygon_polygon_parry(a: &Polygon, b: &Polygon) -> Manifold {
    let origin = b.v[0];
    let (sa, sb) = (ParryPolygon::new(a, origin), ParryPolygon::new(b, origin));
    let mut m = ContactManifold::<(), ()>::new();
    contact_manifold_pfm_pfm(&Pose::IDENTITY, &sb, 0.0, None, &sa, 0.0, None, 0.0, &mut m);
    let n1 = Vec2::new(m.local_n1.x, m.local_n1.y);
    let mut out = Manifold::new();
    for c in m.points.iter().filter(|c| c.dist < 0.0) {
        let p_b = Vec2::new(c.local_p1.x, c.local_p1.y) + origin;
        let p_a = Vec2::new(c.local_p2.x, c.local_p2.y) + origin;
        let (on_a, _) = locate_on_boundary(a, p_a);
        let (on_b, _) = locate_on_boundary(b, p_b);
        let (va, da) = nearest_vertex(a, p_a);
        let (vb, db) = nearest_vertex(b, p_b);
        let key = if da <= db { va as u8 } else { (1 << 3) | vb as u8 };
        out.push(ManifoldPoint { normal: n1, depth: -c.dist, on_a, on_b, key, stiffness: 1.0 });
    }
    out
}
