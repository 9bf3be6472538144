//! Exact contact manifolds between convex polygons by the separating-axis test
//! with reference-face clipping, and between a polygon and a half-plane.
//!
//! The reference face is the edge of least penetration (A's preferred within a
//! small tolerance, for stable choices); the incident edge is the other shape's
//! edge most opposed to it; clipping the incident edge to the reference face's
//! side planes gives at most two points, each either an incident vertex or the
//! image of a reference vertex. That vertex is the point's key, so the friction
//! history follows the corner that makes the contact even when the reference
//! face switches between the shapes.

use super::{EdgeWeights, Manifold, ManifoldPoint, Polygon};
use crate::math::Vec2;

/// The vertex after `i` in a polygon of `n` (no integer division: this is a hot path).
#[inline(always)]
fn next(i: usize, n: usize) -> usize {
    if i + 1 == n { 0 } else { i + 1 }
}

/// Largest over `p`'s edges of the smallest signed distance of `q`'s vertices
/// to that edge's line: positive means separated. Returns (edge, distance).
#[inline(always)]
fn max_separation(p: &Polygon, q: &Polygon) -> (usize, f64) {
    // Unrolled for the vertex counts that occur (triangles and quads).
    match (p.n, q.n) {
        (3, 3) => max_separation_n::<3, 3>(p, q),
        (3, 4) => max_separation_n::<3, 4>(p, q),
        (4, 3) => max_separation_n::<4, 3>(p, q),
        _ => max_separation_n::<4, 4>(p, q),
    }
}

#[inline(always)]
fn max_separation_n<const NP: usize, const NQ: usize>(p: &Polygon, q: &Polygon) -> (usize, f64) {
    let mut best = (0usize, f64::NEG_INFINITY);
    for i in 0..NP {
        let (n, o) = (p.normal[i], p.v[i]);
        let mut s = f64::INFINITY;
        for j in 0..NQ {
            let d = n.dot(&(q.v[j] - o));
            if d < s {
                s = d;
            }
        }
        if s > best.1 {
            best = (i, s);
            if s > 0.0 {
                break;
            }
        }
    }
    best
}

/// No cached separating axis (see [`polygon_polygon_cached`]).
pub const NO_AXIS: u8 = u8::MAX;

/// Smallest signed distance of `q`'s vertices to the line of `p`'s edge `e`.
#[inline]
fn separation_along(p: &Polygon, e: usize, q: &Polygon) -> f64 {
    let (n, o) = (p.normal[e], p.v[e]);
    let mut s = n.dot(&(q.v[0] - o)).min(n.dot(&(q.v[1] - o))).min(n.dot(&(q.v[2] - o)));
    if q.n == 4 {
        s = s.min(n.dot(&(q.v[3] - o)));
    }
    s
}

/// Largest separation of the two polygons over both shapes' edge normals, m (a lower
/// bound of their distance; positive means separated), and the axis that gives it
/// (`owner << 2 | edge`, owner 0 = A, 1 = B).
pub fn separation(a: &Polygon, b: &Polygon) -> (f64, u8) {
    let (ea, sa) = max_separation(a, b);
    if sa > 0.0 {
        return (sa, ea as u8);
    }
    let (eb, sb) = max_separation(b, a);
    if sb > sa { (sb, 4 | eb as u8) } else { (sa, ea as u8) }
}

/// Contact manifold of two overlapping convex polygons (empty if separated).
///
/// `tol` (m) is how much deeper A's best face may be than B's and still be
/// preferred as the reference face.
pub fn polygon_polygon(a: &Polygon, b: &Polygon, tol: f64) -> Manifold {
    polygon_polygon_cached(a, b, tol, &mut NO_AXIS.clone())
}

/// Whether the cached axis (see [`polygon_polygon_cached`]) still separates the polygons.
#[inline]
pub fn separated_along_cached(a: &Polygon, b: &Polygon, axis: u8) -> bool {
    if axis == NO_AXIS {
        return false;
    }
    let e = (axis & 3) as usize;
    (if axis & 4 == 0 { separation_along(a, e, b) } else { separation_along(b, e, a) }) > 0.0
}

/// [`polygon_polygon`] with a cache of the last separating axis: pairs that stay
/// apart are dismissed by one edge test. The result does not depend on the cache.
#[inline(always)]
pub fn polygon_polygon_cached(a: &Polygon, b: &Polygon, tol: f64, axis: &mut u8) -> Manifold {
    let mut out = Manifold::new();
    polygon_polygon_into(a, b, tol, axis, &mut out);
    out
}

/// [`polygon_polygon_cached`] writing into `out` (which must be empty): the hot path.
#[inline(always)]
pub fn polygon_polygon_into(a: &Polygon, b: &Polygon, tol: f64, axis: &mut u8, out: &mut Manifold) {
    if separated_along_cached(a, b, *axis) {
        return;
    }
    let (ea, sa) = max_separation(a, b);
    if sa > 0.0 {
        *axis = ea as u8;
        return;
    }
    let (eb, sb) = max_separation(b, a);
    if sb > 0.0 {
        *axis = 4 | eb as u8;
        return;
    }
    *axis = NO_AXIS;
    // Reference on B when B's face is clearly shallower.
    let flip = sb > sa + tol;
    let (rp, ip, re) = if flip { (b, a, eb) } else { (a, b, ea) };
    let n = rp.normal[re];
    let mut ie = 0;
    let mut most = f64::INFINITY;
    for i in 0..ip.n {
        let d = ip.normal[i].dot(&n);
        if d < most {
            most = d;
            ie = i;
        }
    }
    let (ri, rj) = (re, next(re, rp.n));
    let r1 = rp.v[ri];
    let (ii, ij) = (ie, next(ie, ip.n));
    let (v1, v2) = (ip.v[ii], ip.v[ij]);
    // Reference edge direction (counter-clockwise) from its outward normal, and length.
    let t = Vec2::new(-n.y, n.x);
    let len = (rp.v[rj] - r1).dot(&t);
    // Incident edge in the reference frame: tangential s(lambda), separation h(lambda).
    let (d1, d2) = (v1 - r1, v2 - r1);
    let (s1, s2) = (d1.dot(&t), d2.dot(&t));
    let (h1, h2) = (d1.dot(&n), d2.dot(&n));
    let ds = s2 - s1;
    // Clipped range of the incident edge parameter, with the vertex behind each end:
    // (parameter, is_reference_vertex, local vertex index).
    let mut ends = [(0.0, false, ii), (1.0, false, ij)];
    let mut count = 2;
    if ds.abs() > 1e-12 * len {
        let inv = 1.0 / ds;
        let l0 = -s1 * inv; // reaches r1's side plane
        let ll = (len - s1) * inv; // reaches r2's side plane
        let (lo, lo_v, hi, hi_v) = if l0 < ll { (l0, ri, ll, rj) } else { (ll, rj, l0, ri) };
        if lo > 0.0 {
            ends[0] = (lo, true, lo_v);
        }
        if hi < 1.0 {
            ends[1] = (hi, true, hi_v);
        }
        if ends[0].0 > ends[1].0 {
            count = 0;
        }
    } else if !(s1 >= 0.0 && s1 <= len) {
        count = 0;
    }
    let inv_len = 1.0 / len;
    let push = |lambda: f64, ref_vertex: bool, vertex: usize, out: &mut Manifold| {
        let sep = h1 + lambda * (h2 - h1);
        if sep >= 0.0 {
            return;
        }
        let mu = ((s1 + lambda * ds) * inv_len).clamp(0.0, 1.0);
        let on_inc = EdgeWeights { i: ii as u8, j: ij as u8, t: lambda.clamp(0.0, 1.0) };
        let on_ref = EdgeWeights { i: ri as u8, j: rj as u8, t: mu };
        // Owner of the keyed vertex: the reference shape or the incident one.
        let owner_is_b = if ref_vertex { flip } else { !flip };
        let key = ((owner_is_b as u8) << 3) | vertex as u8;
        let (normal, on_a, on_b) = if flip { (n, on_inc, on_ref) } else { (-n, on_ref, on_inc) };
        out.push(ManifoldPoint { normal, depth: -sep, on_a, on_b, key });
    };
    if count == 2 {
        push(ends[0].0, ends[0].1, ends[0].2, out);
        if ends[1].0 > ends[0].0 {
            push(ends[1].0, ends[1].1, ends[1].2, out);
        }
    }
    if out.is_empty() {
        // Corner cases where the incident edge misses the reference face: the
        // deepest incident vertex, projected onto the face.
        let (mut k, mut d) = (0, f64::INFINITY);
        for i in 0..ip.n {
            let s = (ip.v[i] - r1).dot(&n);
            if s < d {
                d = s;
                k = i;
            }
        }
        if d < 0.0 {
            let p = ip.v[k];
            let mu = ((p - r1).dot(&t) * inv_len).clamp(0.0, 1.0);
            let on_inc = EdgeWeights { i: k as u8, j: k as u8, t: 0.0 };
            let on_ref = EdgeWeights { i: ri as u8, j: rj as u8, t: mu };
            let key = (((!flip) as u8) << 3) | k as u8;
            let (normal, on_a, on_b) = if flip { (n, on_inc, on_ref) } else { (-n, on_ref, on_inc) };
            out.push(ManifoldPoint { normal, depth: -d, on_a, on_b, key });
        }
    }
}

/// Contact of polygon A with the half-plane `{x : (x - origin) . normal >= 0}` (B):
/// the (at most two) deepest vertices below the boundary.
#[inline(always)]
pub fn polygon_half_plane(a: &Polygon, origin: Vec2, normal: Vec2) -> Manifold {
    let mut out = Manifold::new();
    let mut deepest = [(0usize, 0.0f64); 2];
    let mut count = 0;
    for i in 0..a.n {
        let s = (a.v[i] - origin).dot(&normal);
        if s < 0.0 {
            if count < 2 {
                deepest[count] = (i, s);
                count += 1;
            } else {
                let w = if deepest[0].1 > deepest[1].1 { 0 } else { 1 };
                if s < deepest[w].1 {
                    deepest[w] = (i, s);
                }
            }
        }
    }
    if count == 2 && deepest[1].0 < deepest[0].0 {
        deepest.swap(0, 1);
    }
    for &(i, s) in &deepest[..count] {
        out.push(ManifoldPoint {
            normal,
            depth: -s,
            on_a: EdgeWeights { i: i as u8, j: i as u8, t: 0.0 },
            on_b: EdgeWeights::default(),
            key: i as u8,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri(p: [(f64, f64); 3]) -> Polygon {
        Polygon::new(&p.map(|(x, y)| Vec2::new(x, y)))
    }

    #[test]
    fn separated_polygons_have_no_points() {
        let a = tri([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]);
        let b = tri([(1.1, 0.0), (2.0, 0.0), (1.1, 1.0)]);
        assert_eq!(polygon_polygon(&a, &b, 1e-6).len(), 0);
    }

    #[test]
    fn face_on_face_overlap_gives_two_points_of_exact_depth() {
        // Unit right triangle A; triangle B resting on A's hypotenuse... use a flat case:
        // A below the line y = 0, B above, overlapping by d.
        let d = 1e-4;
        let a = Polygon::new(&[Vec2::new(0.0, -1.0), Vec2::new(2.0, -1.0), Vec2::new(2.0, 0.0), Vec2::new(0.0, 0.0)]);
        let b = tri([(0.5, -d), (1.5, -d), (1.0, 1.0)]);
        let m = polygon_polygon(&a, &b, 1e-9);
        assert_eq!(m.len(), 2);
        for p in m.as_slice() {
            assert!((p.depth - d).abs() < 1e-15);
            // normal from B to A points down.
            assert!((p.normal - Vec2::new(0.0, -1.0)).norm() < 1e-15);
        }
        // The keys name B's two bottom vertices (owner B = 1).
        let mut keys: Vec<u8> = m.as_slice().iter().map(|p| p.key).collect();
        keys.sort();
        assert_eq!(keys, vec![8, 9]);
    }

    #[test]
    fn half_plane_takes_the_two_deepest_vertices() {
        let a = tri([(0.0, -0.1), (1.0, -0.3), (0.5, 1.0)]);
        let m = polygon_half_plane(&a, Vec2::zeros(), Vec2::new(0.0, 1.0));
        assert_eq!(m.len(), 2);
        assert!((m.as_slice()[0].depth - 0.1).abs() < 1e-15 && (m.as_slice()[1].depth - 0.3).abs() < 1e-15);
    }
}
