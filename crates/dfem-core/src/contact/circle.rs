//! Contact of disk grains: a circle against a circle, a convex polygon (a grain or a
//! polygon obstacle), a boundary segment of a multi-element body, or a half-plane.
//!
//! Each pair makes one point, the nearest points of the two boundaries: its overlap
//! is the circle's radius less the distance from its centre to the other shape, so it
//! is continuous as that point moves from a face to a vertex. On the circle the point
//! carries no node weights ([`EdgeWeights`] `0, 0`): the solver applies its force to
//! the disk's rigid motion at the point of the other shape's boundary (the midpoint of
//! the overlap between two circles), so the two forces of a pair share one line of
//! action. The key of the point is 0: its friction history follows it round the disk.

use crate::contact::{EdgeWeights, Manifold, ManifoldPoint, Polygon};
use crate::math::Vec2;

const AT_CENTRE: EdgeWeights = EdgeWeights { i: 0, j: 0, t: 0.0 };

#[inline(always)]
fn point(normal: Vec2, depth: f64, on_a: EdgeWeights, on_b: EdgeWeights) -> ManifoldPoint {
    ManifoldPoint { normal, depth, on_a, on_b, key: 0, stiffness: 1.0 }
}

/// Lower bound of the distance between a circle `c` and shape `s` (circle, segment or
/// convex polygon), m (positive: apart), for the Verlet list.
pub fn separation(c: &Polygon, s: &Polygon) -> f64 {
    if s.is_circle() {
        return (c.v[0] - s.v[0]).norm() - c.radius - s.radius;
    }
    // A segment bounds its body on one side only: its own normal alone separates.
    (0..s.faces()).map(|i| s.normal[i].dot(&(c.v[0] - s.v[i]))).fold(f64::NEG_INFINITY, f64::max) - c.radius
}

/// Two circles: A `a`, B `b`.
#[inline(always)]
pub fn circle_circle_into(a: &Polygon, b: &Polygon, out: &mut Manifold) {
    let r = a.v[0] - b.v[0];
    let d = r.norm();
    let depth = a.radius + b.radius - d;
    if depth > 0.0 {
        // Coincident centres have no normal: any one, with the full overlap (the solver's
        // penetration limit then stops the run by name).
        out.push(point(if d > 0.0 { r / d } else { Vec2::new(0.0, 1.0) }, depth, AT_CENTRE, AT_CENTRE));
    }
}

/// Circle `c` and convex polygon `p` (`c_is_a`: which of the pair the circle is): the
/// nearest point of `p`'s boundary to the centre, or its nearest face if the centre is
/// inside.
#[inline(always)]
pub fn circle_polygon_into(c: &Polygon, p: &Polygon, c_is_a: bool, out: &mut Manifold) {
    let x = c.v[0];
    let (mut best, mut k) = (f64::NEG_INFINITY, 0);
    for i in 0..p.n {
        let s = p.normal[i].dot(&(x - p.v[i]));
        if s > best {
            (best, k) = (s, i);
        }
    }
    if best >= c.radius {
        return;
    }
    let edge = |i: usize| {
        let j = if i + 1 == p.n { 0 } else { i + 1 };
        let e = p.v[j] - p.v[i];
        (j, ((x - p.v[i]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0))
    };
    let (normal, depth, on_p) = if best <= 0.0 {
        // Centre inside: out through the nearest face.
        let (j, t) = edge(k);
        (p.normal[k], c.radius - best, EdgeWeights { i: k as u8, j: j as u8, t })
    } else {
        // The nearest boundary point (a face's interior or a vertex).
        let (mut d2, mut q, mut on) = (f64::INFINITY, Vec2::zeros(), AT_CENTRE);
        for i in 0..p.n {
            let (j, t) = edge(i);
            let y = (1.0 - t) * p.v[i] + t * p.v[j];
            let e2 = (x - y).norm_squared();
            if e2 < d2 {
                let w = if t == 0.0 { (i, i, 0.0) } else if t == 1.0 { (j, j, 0.0) } else { (i, j, t) };
                (d2, q, on) = (e2, y, EdgeWeights { i: w.0 as u8, j: w.1 as u8, t: w.2 });
            }
        }
        let d = d2.sqrt();
        if d >= c.radius || d == 0.0 {
            return;
        }
        ((x - q) / d, c.radius - d, on)
    };
    // `normal` points from the polygon to the circle.
    out.push(if c_is_a { point(normal, depth, AT_CENTRE, on_p) } else { point(-normal, depth, on_p, AT_CENTRE) });
}

/// Circle `c` and boundary segment `s` of a multi-element body (`c_is_a`: which of the
/// pair the circle is), within `reach` (m) behind it: the segment's interior or its
/// start node, if that is the boundary's nearest feature to the centre (its end node
/// is the next segment's start), so each point of a boundary is claimed once.
#[inline(always)]
pub fn circle_segment_into(c: &Polygon, s: &Polygon, reach: f64, c_is_a: bool, out: &mut Manifold) {
    let x = c.v[0];
    let (a, b, prev) = (s.v[0], s.v[1], s.v[2]);
    let e = b - a;
    let t = (x - a).dot(&e) / e.norm_squared();
    let (normal, depth, on_s) = if (0.0..1.0).contains(&t) {
        let h = s.normal[0].dot(&(x - a));
        if h >= c.radius || h < -reach {
            return;
        }
        (s.normal[0], c.radius - h, EdgeWeights { i: 0, j: 1, t })
    } else if t < 0.0 {
        // The start node, if the centre lies past the previous segment's end as well.
        let ep = a - prev;
        if (x - prev).dot(&ep) < ep.norm_squared() {
            return;
        }
        let r = x - a;
        let d = r.norm();
        if d >= c.radius || s.normal[0].dot(&r) < -reach {
            return;
        }
        (if d > 0.0 { r / d } else { s.normal[0] }, c.radius - d, AT_CENTRE)
    } else {
        return;
    };
    out.push(if c_is_a { point(normal, depth, AT_CENTRE, on_s) } else { point(-normal, depth, on_s, AT_CENTRE) });
}

/// Circle A `a` and the half-plane `{x : (x - origin) . normal >= 0}` (B).
#[inline(always)]
pub fn circle_half_plane(a: &Polygon, origin: Vec2, normal: Vec2) -> Manifold {
    let mut out = Manifold::new();
    let depth = a.radius - (a.v[0] - origin).dot(&normal);
    if depth > 0.0 {
        out.push(point(normal, depth, AT_CENTRE, EdgeWeights::default()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(c: Vec2, h: f64) -> Polygon {
        Polygon::new(&[c + Vec2::new(-h, -h), c + Vec2::new(h, -h), c + Vec2::new(h, h), c + Vec2::new(-h, h)])
    }

    #[test]
    fn a_circle_on_a_face_and_on_a_corner() {
        let sq = square(Vec2::zeros(), 1.0);
        // Above the top face, overlapping by 0.1.
        let mut m = Manifold::new();
        circle_polygon_into(&Polygon::circle(Vec2::new(0.3, 1.4), 0.5), &sq, true, &mut m);
        let p = m.as_slice()[0];
        assert!((p.depth - 0.1).abs() < 1e-12 && (p.normal - Vec2::new(0.0, 1.0)).norm() < 1e-12);
        assert_eq!((p.on_b.i, p.on_b.j), (2, 3));
        // Off the corner (1, 1) along the diagonal; B's side: the normal flips.
        let mut m = Manifold::new();
        let x = Vec2::new(1.0, 1.0) + 0.4 * Vec2::new(1.0, 1.0).normalize();
        circle_polygon_into(&Polygon::circle(x, 0.5), &sq, false, &mut m);
        let p = m.as_slice()[0];
        assert!((p.depth - 0.1).abs() < 1e-12 && (p.normal + Vec2::new(1.0, 1.0).normalize()).norm() < 1e-12);
        assert_eq!((p.on_a.i, p.on_a.j), (2, 2));
        // Apart.
        let mut m = Manifold::new();
        circle_polygon_into(&Polygon::circle(Vec2::new(1.36, 1.36), 0.5), &sq, true, &mut m);
        assert!(m.is_empty());
    }

    #[test]
    fn the_overlap_is_continuous_from_face_to_corner() {
        let sq = square(Vec2::zeros(), 1.0);
        let depth = |x: f64| {
            let mut m = Manifold::new();
            circle_polygon_into(&Polygon::circle(Vec2::new(x, 1.45), 0.5), &sq, true, &mut m);
            m.as_slice().first().map_or(0.0, |p| p.depth)
        };
        assert!((depth(1.0 - 1e-9) - depth(1.0 + 1e-9)).abs() < 1e-8);
        assert!((depth(0.9) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn coincident_centres_still_overlap() {
        let mut m = Manifold::new();
        circle_circle_into(&Polygon::circle(Vec2::zeros(), 1.0), &Polygon::circle(Vec2::zeros(), 0.5), &mut m);
        assert_eq!(m.len(), 1);
        assert!((m.as_slice()[0].depth - 1.5).abs() < 1e-15);
    }

    #[test]
    fn each_point_of_a_boundary_is_claimed_once() {
        // A square body's boundary as four segments, counter-clockwise; a circle round it.
        let v = [Vec2::new(-1.0, -1.0), Vec2::new(1.0, -1.0), Vec2::new(1.0, 1.0), Vec2::new(-1.0, 1.0)];
        let seg = |i: usize| Polygon::segment(v[i], v[(i + 1) % 4], v[(i + 3) % 4], v[(i + 2) % 4]);
        for k in 0..400 {
            let th = k as f64 * std::f64::consts::TAU / 400.0;
            let x = Vec2::new(th.cos(), th.sin()) * 1.5;
            let mut claims = 0;
            for i in 0..4 {
                let mut m = Manifold::new();
                circle_segment_into(&Polygon::circle(x, 0.8), &seg(i), 0.1, true, &mut m);
                claims += m.len();
            }
            let mut m = Manifold::new();
            circle_polygon_into(&Polygon::circle(x, 0.8), &square(Vec2::zeros(), 1.0), true, &mut m);
            assert_eq!(claims, m.len(), "angle {th}");
        }
    }
}
