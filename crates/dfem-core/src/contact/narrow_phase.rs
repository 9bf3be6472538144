//! Contact manifolds between colliders (convex polygons, boundary segments,
//! half-planes). Measurements behind the choices: `docs/contact.md`.
//!
//! **Clipping** (the default for polygon pairs, `polygon_polygon_into`): after a
//! separating-axis test, the reference face is the edge of least penetration (the
//! shallow one where corners meet, see `reference_on_b`), the incident edge the
//! other's most opposed edge; clipping it to the reference face's side planes gives
//! at most two points. An incident vertex inside the slab is pushed along the face's
//! normal at its depth below it. A clip end is the reference vertex at that side
//! plane, pushed out of the incident edge along the edge's normal at its depth `d`
//! below it, with the penalty raised by `1 / cos^2` of the angle between edge and
//! face (up to 37 degrees). Its energy `k (d / cos)^2 / 2` is that of the depth along
//! the face's normal where the edge crosses the side plane, so nothing jumps when an
//! incident vertex leaves the slab and the clip end takes over; its force is the
//! gradient of that energy at a fixed angle (exact for sliding; the angle's own
//! change is neglected). Robust on every hard case; its stored energy can jump when
//! the incident edge changes.
//!
//! **Node to face** (`polygon_polygon_nodes_into`; always for boundary
//! segments): every vertex of one shape inside the other is a contact point,
//! pushed out along the outward normal of the face it is nearest to, at its
//! depth below that face. Its energy `k d^2 / 2` is continuous (zero where the
//! vertex crosses the boundary, equal depths where the nearest face changes),
//! and spread to the face's nodes by its shape functions `(1 - t, t)` (t
//! unclamped) the force is the exact gradient of that energy, so it exerts no
//! net torque either. Its weakness: where corners meet (flush faces with
//! coincident corners, a vertex within its depth of the other's corner) the
//! nearest face is the side face there, far shallower than the overlap, so a
//! perfectly aligned stack sinks through itself.
//!
//! **Slab** (`polygon_polygon_slab_into`): the whole incident polygon clipped to
//! the reference face's slab; continuous from one point to two, but its clip
//! points' forces are not gradients.
//!
//! A boundary segment of a multi-element body (see [`Polygon::segment`]) takes
//! its own start node inside the other shape, and a vertex of the other shape
//! that lies behind it, projects onto it and is nearer to it than to either
//! neighbouring segment (ties to the previous one), or sits behind a concave
//! corner at its start node: each node of either side makes one contact, never
//! two, and an element's inner edges make none.
//!
//! Keys: a point is keyed by the vertex that makes it (`owner << 3 | index`,
//! owner 0 = A, 1 = B), so the friction history follows that corner.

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
    // (faces of p, vertices of q): a segment has one face and two vertices.
    match (p.n, q.n) {
        (3, 3) => max_separation_n::<3, 3>(p, q),
        (3, 4) => max_separation_n::<3, 4>(p, q),
        (4, 3) => max_separation_n::<4, 3>(p, q),
        (4, 4) => max_separation_n::<4, 4>(p, q),
        (2, 2) => max_separation_n::<1, 2>(p, q),
        (2, 3) => max_separation_n::<1, 3>(p, q),
        (2, 4) => max_separation_n::<1, 4>(p, q),
        (3, 2) => max_separation_n::<3, 2>(p, q),
        _ => max_separation_n::<4, 2>(p, q),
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
    let mut s = n.dot(&(q.v[0] - o)).min(n.dot(&(q.v[1] - o)));
    if q.n >= 3 {
        s = s.min(n.dot(&(q.v[2] - o)));
    }
    if q.n == 4 {
        s = s.min(n.dot(&(q.v[3] - o)));
    }
    s
}

/// Largest separation of the two polygons over both shapes' edge normals, m (a lower
/// bound of their distance; positive means separated), and the axis that gives it
/// (`owner << 2 | edge`, owner 0 = A, 1 = B).
pub fn separation(a: &Polygon, b: &Polygon) -> (f64, u8) {
    if a.is_circle() {
        return (crate::contact::circle::separation(a, b), NO_AXIS);
    }
    if b.is_circle() {
        return (crate::contact::circle::separation(b, a), NO_AXIS);
    }
    // A segment bounds a body on one side only: an edge of the other shape separates
    // nothing (the body goes on behind the segment), so only its own normal counts, and
    // two segments are apart only if each lies in front of the other.
    match (a.is_segment(), b.is_segment()) {
        (true, true) => return (max_separation(a, b).1.min(max_separation(b, a).1), NO_AXIS),
        (true, false) => return (max_separation(a, b).1, 0),
        (false, true) => return (max_separation(b, a).1, 4),
        (false, false) => {}
    }
    let (ea, sa) = max_separation(a, b);
    if sa > 0.0 {
        return (sa, ea as u8);
    }
    let (eb, sb) = max_separation(b, a);
    if sb > sa { (sb, 4 | eb as u8) } else { (sa, ea as u8) }
}

/// Clipped contact manifold of two overlapping convex polygons (empty if separated).
///
/// `tol` (m) bounds how much deeper A's best face may be than B's and still be
/// preferred as the reference face (see `reference_on_b`).
pub fn polygon_polygon(a: &Polygon, b: &Polygon, tol: f64) -> Manifold {
    polygon_polygon_cached(a, b, tol, &mut NO_AXIS.clone())
}

/// Depth of `p` behind the line from `o` to `e` whose outward normal is `n` (positive
/// inside), and the parameter of its projection on that edge (0 at `o`, 1 at `e`).
#[inline(always)]
fn behind(o: Vec2, e: Vec2, n: Vec2, p: Vec2) -> (f64, f64) {
    let ed = e - o;
    (n.dot(&(o - p)), (p - o).dot(&ed) / ed.norm_squared())
}

/// The face of convex polygon `q` nearest to `p` and `p`'s depth under it (positive
/// when `p` is inside `q`).
#[inline(always)]
fn inside_depth(q: &Polygon, p: Vec2) -> (f64, usize) {
    let mut best = (f64::INFINITY, 0);
    for i in 0..q.n {
        let d = q.normal[i].dot(&(q.v[i] - p));
        if d < best.0 {
            best = (d, i);
        }
    }
    best
}

/// Appends the contact of a vertex inside the other shape: the vertex pushed out along
/// the outward normal `n` of the face it is nearest to, at depth `d`. `vertex_on_a` says
/// which shape owns the vertex.
#[inline(always)]
fn push_node_face(out: &mut Manifold, vertex_on_a: bool, vertex: u8, face: EdgeWeights, n: Vec2, d: f64) {
    let at_vertex = EdgeWeights { i: vertex, j: vertex, t: 0.0 };
    let (normal, on_a, on_b) = if vertex_on_a { (n, at_vertex, face) } else { (-n, face, at_vertex) };
    out.push(ManifoldPoint { normal, depth: d, on_a, on_b, key: ((!vertex_on_a as u8) << 3) | vertex, stiffness: 1.0 });
}

/// Whether B's best face is the reference: when it is shallower than A's by more than
/// `tol` (m) and by more than a tenth of its own depth. The hysteresis keeps the
/// reference from flipping between two faces of nearly equal depth (flush faces); it is
/// relative so that where corners meet, and one face's depth is far below the other's
/// (a corner just past the other's corner), the shallow face always wins: an absolute
/// tolerance larger than the overlap itself took the deep face and stored up to 30
/// times the contact's energy in one step.
#[inline(always)]
fn reference_on_b(sa: f64, sb: f64, tol: f64) -> bool {
    sb > sa + tol.min(-0.1 * sb)
}

/// The separating-axis test of two polygons with the cached axis: `None` if an axis
/// separates them (cached for the next call), else their best faces and separations
/// `(edge of A, its separation, edge of B, its separation)`, both <= 0.
#[inline(always)]
fn overlapping(a: &Polygon, b: &Polygon, axis: &mut u8) -> Option<(usize, f64, usize, f64)> {
    if separated_along_cached(a, b, *axis) {
        return None;
    }
    let (ea, sa) = max_separation(a, b);
    if sa > 0.0 {
        *axis = ea as u8;
        return None;
    }
    let (eb, sb) = max_separation(b, a);
    if sb > 0.0 {
        *axis = 4 | eb as u8;
        return None;
    }
    *axis = NO_AXIS;
    Some((ea, sa, eb, sb))
}

/// Node-to-face manifold of two convex polygons (see the module docs), written into
/// `out` (which must be empty), with the separating-axis cache of [`polygon_polygon_cached`].
#[inline(always)]
pub fn polygon_polygon_nodes_into(a: &Polygon, b: &Polygon, axis: &mut u8, out: &mut Manifold) {
    if overlapping(a, b, axis).is_none() {
        return;
    }
    for i in 0..a.n {
        let (d, f) = inside_depth(b, a.v[i]);
        if d > 0.0 {
            let (_, t) = behind(b.v[f], b.v[next(f, b.n)], b.normal[f], a.v[i]);
            push_node_face(out, true, i as u8, EdgeWeights { i: f as u8, j: next(f, b.n) as u8, t }, b.normal[f], d);
        }
    }
    for j in 0..b.n {
        let (d, f) = inside_depth(a, b.v[j]);
        if d > 0.0 {
            let (_, t) = behind(a.v[f], a.v[next(f, a.n)], a.normal[f], b.v[j]);
            push_node_face(out, false, j as u8, EdgeWeights { i: f as u8, j: next(f, a.n) as u8, t }, a.normal[f], d);
        }
    }
}

/// Slab manifold of two convex polygons, written into `out` (which must be empty), with
/// the separating-axis cache of [`polygon_polygon_cached`] (an option for polygon pairs).
///
/// The reference face is the edge of least penetration (A's preferred within `tol`, m).
/// The whole incident polygon is clipped to the reference face's slab (between the
/// planes through its ends, normal to it): every incident vertex inside the slab and
/// behind the face is a point (depth below the face, force spread on the face at its
/// unclamped projection, so it is the gradient of `k d^2 / 2`), and so is every point
/// where an incident edge crosses a side plane behind the face (spread on that edge,
/// and on the reference vertex there). A vertex crossing a side plane hands over to the
/// crossing point at the same depth, and a vertex crossing the face starts at zero, so
/// the stored energy has no jump when a contact goes from one point to two; where both
/// shapes' corners meet (flush faces, a vertex near the other's corner) the points
/// carry the face's full depth, unlike a vertex's nearest-face depth there.
#[inline(always)]
pub fn polygon_polygon_slab_into(a: &Polygon, b: &Polygon, tol: f64, axis: &mut u8, out: &mut Manifold) {
    let Some((ea, sa, eb, sb)) = overlapping(a, b, axis) else {
        return;
    };
    let flip = reference_on_b(sa, sb, tol);
    let (rp, ip, re) = if flip { (b, a, eb) } else { (a, b, ea) };
    let n = rp.normal[re];
    let (ri, rj) = (re, next(re, rp.n));
    let r1 = rp.v[ri];
    let t = Vec2::new(-n.y, n.x);
    let len = (rp.v[rj] - r1).dot(&t);
    let inv_len = 1.0 / len;
    // Incident vertices in the reference frame: along the face s, above it h.
    let mut sv = [0.0; 4];
    let mut hv = [0.0; 4];
    for k in 0..ip.n {
        let d = ip.v[k] - r1;
        sv[k] = d.dot(&t);
        hv[k] = d.dot(&n);
    }
    let inc_owner_b = !flip;
    let push = |out: &mut Manifold, on_inc: EdgeWeights, on_ref: EdgeWeights, key: u8, depth: f64| {
        let (normal, on_a, on_b) = if flip { (n, on_inc, on_ref) } else { (-n, on_ref, on_inc) };
        out.push(ManifoldPoint { normal, depth, on_a, on_b, key, stiffness: 1.0 });
    };
    for k in 0..ip.n {
        let k1 = next(k, ip.n);
        if hv[k] < 0.0 && sv[k] >= 0.0 && sv[k] <= len {
            let on_ref = EdgeWeights { i: ri as u8, j: rj as u8, t: sv[k] * inv_len };
            push(out, EdgeWeights { i: k as u8, j: k as u8, t: 0.0 }, on_ref, ((inc_owner_b as u8) << 3) | k as u8, -hv[k]);
        }
        // Crossings of this edge with the side planes s = 0 (at ri) and s = len (at rj).
        for (plane, r) in [(0.0, ri), (len, rj)] {
            let (a0, a1) = (sv[k] - plane, sv[k1] - plane);
            if (a0 < 0.0) != (a1 < 0.0) && a0 != a1 {
                let lambda = a0 / (a0 - a1);
                let h = hv[k] + lambda * (hv[k1] - hv[k]);
                if h < 0.0 {
                    let on_inc = EdgeWeights { i: k as u8, j: k1 as u8, t: lambda };
                    let on_ref = EdgeWeights { i: r as u8, j: r as u8, t: 0.0 };
                    push(out, on_inc, on_ref, ((!inc_owner_b as u8) << 3) | r as u8, -h);
                }
            }
        }
    }
    if out.is_empty() {
        // The overlap lies beside the face's slab (corner against corner): the deepest
        // incident vertex, on the face's nearest end.
        let (mut k, mut d) = (0, f64::INFINITY);
        for i in 0..ip.n {
            if hv[i] < d {
                d = hv[i];
                k = i;
            }
        }
        if d < 0.0 {
            let on_ref = EdgeWeights { i: ri as u8, j: rj as u8, t: (sv[k] * inv_len).clamp(0.0, 1.0) };
            push(out, EdgeWeights { i: k as u8, j: k as u8, t: 0.0 }, on_ref, ((inc_owner_b as u8) << 3) | k as u8, -d);
        }
    }
}

/// Whether boundary segment `s` claims point `p` of another shape, and if so its depth,
/// the outward normal that pushes it out, and where it lies on `s`: `p` lies behind `s`
/// by at most `reach` (m), projects onto it, and is not nearer to a neighbouring
/// segment (see the module docs); or it lies in the gap behind a concave corner at
/// `s`'s start node (behind both segments, projecting onto neither), where the node
/// itself is nearest. The tests are the same arithmetic a neighbour does, so exactly
/// one segment claims a point, and the depth is continuous from one region to the next.
#[inline(always)]
fn segment_claims(s: &Polygon, p: Vec2, reach: f64) -> Option<(f64, Vec2, EdgeWeights)> {
    let ok = |(d, t): (f64, f64)| d > 0.0 && d <= reach && (0.0..=1.0).contains(&t);
    let own = behind(s.v[0], s.v[1], s.normal[0], p);
    let prev = behind(s.v[2], s.v[0], s.normal[1], p);
    if !ok(own) {
        // The gap of a concave corner at the start node.
        if own.0 > 0.0 && own.1 < 0.0 && prev.0 > 0.0 && prev.1 > 1.0 {
            let r = s.v[0] - p;
            let d = r.norm();
            if d > 0.0 && d <= reach {
                return Some((d, r / d, EdgeWeights { i: 0, j: 0, t: 0.0 }));
            }
        }
        return None;
    }
    if ok(prev) && prev.0 <= own.0 {
        return None;
    }
    let next = behind(s.v[1], s.v[3], s.normal[2], p);
    if ok(next) && next.0 < own.0 {
        return None;
    }
    Some((own.0, s.normal[0], EdgeWeights { i: 0, j: 1, t: own.1 }))
}

/// Node-to-face manifold of boundary segment `s` and convex polygon `p` (a collider or a
/// polygon obstacle): `s`'s start node inside `p`, and `p`'s vertices claimed by `s`
/// (within `reach`, m). `s_is_a` says which of the pair `s` is.
#[inline(always)]
pub fn segment_polygon_into(s: &Polygon, p: &Polygon, reach: f64, s_is_a: bool, out: &mut Manifold) {
    // Apart only if `p` lies wholly in front of the segment (see `separation`).
    if max_separation(s, p).1 > 0.0 {
        return;
    }
    let (d, f) = inside_depth(p, s.v[0]);
    if d > 0.0 {
        let (_, t) = behind(p.v[f], p.v[next(f, p.n)], p.normal[f], s.v[0]);
        push_node_face(out, s_is_a, 0, EdgeWeights { i: f as u8, j: next(f, p.n) as u8, t }, p.normal[f], d);
    }
    for i in 0..p.n {
        if let Some((d, n, on_s)) = segment_claims(s, p.v[i], reach) {
            push_node_face(out, !s_is_a, i as u8, on_s, n, d);
        }
    }
}

/// Node-to-face manifold of two boundary segments (of different bodies): each one's
/// start node, if the other claims it (within `reach`, m).
#[inline(always)]
pub fn segment_segment_into(a: &Polygon, b: &Polygon, reach: f64, out: &mut Manifold) {
    if let Some((d, n, on_b)) = segment_claims(b, a.v[0], reach) {
        push_node_face(out, true, 0, on_b, n, d);
    }
    if let Some((d, n, on_a)) = segment_claims(a, b.v[0], reach) {
        push_node_face(out, false, 0, on_a, n, d);
    }
}

/// Whether the cached axis (see [`polygon_polygon_cached`]) still separates the polygons.
#[inline]
pub fn separated_along_cached(a: &Polygon, b: &Polygon, axis: u8) -> bool {
    if axis == NO_AXIS {
        return false;
    }
    // Only a segment's own normal separates it from anything (see `separation`).
    if (a.is_segment() || b.is_segment()) && !(if axis & 4 == 0 { a.is_segment() && !b.is_segment() } else { b.is_segment() && !a.is_segment() }) {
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
    let Some((ea, sa, eb, sb)) = overlapping(a, b, axis) else {
        return;
    };
    let flip = reference_on_b(sa, sb, tol);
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
        // Owner of the keyed vertex: the reference shape or the incident one.
        let owner_is_b = if ref_vertex { flip } else { !flip };
        let key = ((owner_is_b as u8) << 3) | vertex as u8;
        if ref_vertex {
            // A clip end: the reference vertex behind the incident edge, pushed out along
            // that edge's normal at its depth below it, spread on the edge at its unclamped
            // projection (see the module docs).
            let m = ip.normal[ii];
            let r = rp.v[vertex];
            let e = v2 - v1;
            let d = -(r - v1).dot(&m);
            if d <= 0.0 {
                return;
            }
            let on_inc = EdgeWeights { i: ii as u8, j: ij as u8, t: (r - v1).dot(&e) / e.norm_squared() };
            let on_ref = EdgeWeights { i: vertex as u8, j: vertex as u8, t: 0.0 };
            let (normal, on_a, on_b) = if flip { (-m, on_inc, on_ref) } else { (m, on_ref, on_inc) };
            // Stiffer by 1 / cos^2 of the angle between the edge and the face: the energy
            // k (d / cos)^2 / 2 is the clip end's (continuous where an incident vertex
            // hands over to it), and its force the gradient of that energy at fixed angle.
            // The angle is capped at 37 degrees: the factor stays within 1 / 0.8^2, the
            // margin the default safety factor leaves the contact's stable step.
            let c = (-n.dot(&m)).max(0.8);
            out.push(ManifoldPoint { normal, depth: d, on_a, on_b, key, stiffness: 1.0 / (c * c) });
            return;
        }
        let mu = ((s1 + lambda * ds) * inv_len).clamp(0.0, 1.0);
        let on_inc = EdgeWeights { i: ii as u8, j: ij as u8, t: lambda.clamp(0.0, 1.0) };
        let on_ref = EdgeWeights { i: ri as u8, j: rj as u8, t: mu };
        let (normal, on_a, on_b) = if flip { (n, on_inc, on_ref) } else { (-n, on_ref, on_inc) };
        out.push(ManifoldPoint { normal, depth: -sep, on_a, on_b, key, stiffness: 1.0 });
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
            out.push(ManifoldPoint { normal, depth: -d, on_a, on_b, key, stiffness: 1.0 });
        }
    }
}

/// Contact of collider A with the half-plane `{x : (x - origin) . normal >= 0}` (B): every
/// vertex below the boundary (a segment: its start node only).
#[inline(always)]
pub fn polygon_half_plane(a: &Polygon, origin: Vec2, normal: Vec2) -> Manifold {
    let mut out = Manifold::new();
    let count = if a.is_segment() { 1 } else { a.n };
    for i in 0..count {
        let s = (a.v[i] - origin).dot(&normal);
        if s >= 0.0 {
            continue;
        }
        out.push(ManifoldPoint {
            normal,
            depth: -s,
            on_a: EdgeWeights { i: i as u8, j: i as u8, t: 0.0 },
            on_b: EdgeWeights::default(),
            key: i as u8,
            stiffness: 1.0,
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
    fn node_to_face_depth_is_continuous_from_one_point_to_two() {
        // B's bottom face turns flat onto A's top face: as the second corner enters, its
        // depth starts from zero, so the energy sum of k d^2 / 2 has no jump.
        let a = Polygon::new(&[Vec2::new(-2.0, -1.0), Vec2::new(2.0, -1.0), Vec2::new(2.0, 0.0), Vec2::new(-2.0, 0.0)]);
        let mut last: Option<f64> = None;
        for k in 0..=200 {
            let tilt = 1e-3 * (1.0 - k as f64 / 100.0); // through flat at k = 100
            let b = tri([(-0.5, -1e-3), (0.5, -1e-3 + tilt), (0.0, 1.0)]);
            let mut m = Manifold::new();
            let mut axis = NO_AXIS;
            polygon_polygon_nodes_into(&a, &b, &mut axis, &mut m);
            let energy: f64 = m.as_slice().iter().map(|p| p.depth * p.depth).sum();
            if let Some(e) = last {
                assert!((energy - e).abs() < 0.05 * e.max(1e-12), "step {k}: {e} -> {energy}");
            }
            last = Some(energy);
        }
    }

    #[test]
    fn each_point_of_a_boundary_is_claimed_by_one_segment() {
        // A square boundary (body on the left of each segment), points just inside it
        // near a corner: exactly one of the four segments claims each.
        let c = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        let seg = |i: usize| Polygon::segment(c[i], c[(i + 1) % 4], c[(i + 3) % 4], c[(i + 2) % 4]);
        for (x, y) in [(0.05, 0.02), (0.02, 0.05), (0.03, 0.03), (0.5, 0.01), (0.97, 0.99), (0.999, 0.5)] {
            let claims = (0..4).filter(|&i| segment_claims(&seg(i), Vec2::new(x, y), 0.1).is_some()).count();
            assert_eq!(claims, 1, "point ({x}, {y})");
        }
        // Beyond the reach nothing claims it.
        assert!((0..4).all(|i| segment_claims(&seg(i), Vec2::new(0.5, 0.5), 0.1).is_none()));
        // A concave corner (an L-shaped boundary, the body on the left): the point in
        // the gap behind both segments is the corner node's, at its distance from it.
        let l = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(2.0, 1.0), Vec2::new(1.0, 1.0), Vec2::new(1.0, 2.0), Vec2::new(0.0, 2.0)];
        let seg6 = |i: usize| Polygon::segment(l[i], l[(i + 1) % 6], l[(i + 5) % 6], l[(i + 2) % 6]);
        for (x, y) in [(0.95, 0.95), (0.97, 0.92), (0.92, 0.97), (0.95, 1.05), (1.05, 0.95)] {
            let p = Vec2::new(x, y);
            let claims: Vec<_> = (0..6).filter_map(|i| segment_claims(&seg6(i), p, 0.2).map(|c| (i, c.0))).collect();
            assert_eq!(claims.len(), 1, "point ({x}, {y}): {claims:?}");
        }
        let gap = (0..6).find_map(|i| segment_claims(&seg6(i), Vec2::new(0.97, 0.96), 0.2)).unwrap();
        assert!((gap.0 - 0.05).abs() < 1e-12, "depth {} at the corner node", gap.0);
    }

    #[test]
    fn half_plane_takes_the_vertices_below() {
        let a = tri([(0.0, -0.1), (1.0, -0.3), (0.5, 1.0)]);
        let m = polygon_half_plane(&a, Vec2::zeros(), Vec2::new(0.0, 1.0));
        assert_eq!(m.len(), 2);
        assert!(m.as_slice().iter().all(|p| p.depth > 0.0));
        assert!((m.as_slice()[0].depth - 0.1).abs() < 1e-15 && (m.as_slice()[1].depth - 0.3).abs() < 1e-15);
    }
}
