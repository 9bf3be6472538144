//! Small 2D linear-algebra helpers on top of nalgebra.

/// A 2D vector (metres, m/s, newtons… depending on use).
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 2x2 matrix (deformation gradients, stresses).
pub type Mat2 = nalgebra::Matrix2<f64>;

/// The z component of the cross product `a x b`.
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `a` rotated by +90 degrees.
#[inline]
pub fn perp(a: Vec2) -> Vec2 {
    Vec2::new(-a.y, a.x)
}

/// Rotation part `R` of the polar decomposition `F = R U` of a 2x2 matrix
/// with positive determinant, in closed form: `R` is the rotation by
/// `atan2(F10 - F01, F00 + F11)`, returned as `(cos, sin)` without trigonometry.
#[inline]
pub fn polar_rotation(f: &Mat2) -> (f64, f64) {
    let a = f[(0, 0)] + f[(1, 1)];
    let b = f[(1, 0)] - f[(0, 1)];
    let n = (a * a + b * b).sqrt();
    if n > 0.0 { (a / n, b / n) } else { (1.0, 0.0) }
}

/// The rotation matrix of angle with cosine `c` and sine `s`.
#[inline]
pub fn rotation(c: f64, s: f64) -> Mat2 {
    Mat2::new(c, -s, s, c)
}

/// Signed area of the polygon `p` (positive when counter-clockwise), m².
pub fn polygon_area(p: &[Vec2]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for i in 0..n {
        a += cross(p[i], p[(i + 1) % n]);
    }
    0.5 * a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polar_rotation_recovers_rotation_of_stretch() {
        // F = R(θ) U with U symmetric positive definite: the closed form must return θ.
        let theta: f64 = 2.1;
        let u = Mat2::new(1.3, 0.2, 0.2, 0.8);
        let f = rotation(theta.cos(), theta.sin()) * u;
        let (c, s) = polar_rotation(&f);
        assert!((c - theta.cos()).abs() < 1e-14 && (s - theta.sin()).abs() < 1e-14);
    }
}
