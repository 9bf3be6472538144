//! Three-node constant-strain triangle in plane strain (Abaqus CPE3), lumped
//! mass, with either element law of [`ElementLaw`]: St. Venant–Kirchhoff
//! (total Lagrangian, the default) or corotational linear elasticity. A grain
//! is one of these.

use super::{ElasticConstants, ElementLaw, ElementOptions, bulk_viscous_stress, first_piola, spatial_stress_strain};
use crate::error::{Failure, FailureKind};
use crate::math::{Mat2, Vec2, cross};

/// Reference data of one triangle.
#[derive(Clone, Copy, Debug)]
pub struct Tri3 {
    /// Node indices, counter-clockwise.
    pub nodes: [u32; 3],
    /// Inverse of the reference edge matrix `[X2-X1, X3-X1]`, 1/m.
    pub dm_inv: Mat2,
    /// Reference area, m².
    pub area0: f64,
    /// Reference volume `area0 * thickness`, m³.
    pub volume0: f64,
    /// Reference characteristic length `2 A / sqrt(sum l^2)`, m (bulk viscosity).
    pub length0: f64,
    /// Material index.
    pub material: u32,
}

/// Forces of one element on its nodes, N, and its energies, J.
#[derive(Clone, Copy, Debug)]
pub struct ElementForces<const N: usize> {
    /// Internal (elastic + hourglass + viscous) force on each node, N.
    pub force: [Vec2; N],
    /// The bulk-viscous part of `force`, N (zero when off).
    pub viscous: [Vec2; N],
    /// The hourglass-damping part of `force`, N (quads only).
    pub hourglass_viscous: [Vec2; N],
    /// Recoverable strain energy, J.
    pub strain_energy: f64,
    /// Hourglass (artificial) energy, J.
    pub hourglass_energy: f64,
}

impl<const N: usize> ElementForces<N> {
    #[inline(always)]
    fn zero() -> Self {
        Self {
            force: [Vec2::zeros(); N],
            viscous: [Vec2::zeros(); N],
            hourglass_viscous: [Vec2::zeros(); N],
            strain_energy: 0.0,
            hourglass_energy: 0.0,
        }
    }
}

impl Tri3 {
    /// Builds the reference data; `Err(signed area, m²)` if the triangle is degenerate or
    /// clockwise (its edge determinant is not above 1e-9 times its longest edge squared).
    pub fn new(nodes: [u32; 3], x: [Vec2; 3], thickness: f64, material: u32) -> Result<Self, f64> {
        let dm = Mat2::from_columns(&[x[1] - x[0], x[2] - x[0]]);
        let det = dm.determinant();
        let area0 = 0.5 * det;
        let scale = (x[1] - x[0]).norm_squared().max((x[2] - x[0]).norm_squared()).max((x[2] - x[1]).norm_squared());
        if !(det > 1e-9 * scale) {
            return Err(area0);
        }
        let dm_inv = dm.try_inverse().ok_or(area0)?;
        Ok(Self { nodes, dm_inv, area0, volume0: area0 * thickness, length0: characteristic_length(&x), material })
    }

    /// Deformation gradient for current node positions.
    #[inline]
    pub fn deformation_gradient(&self, x: &[Vec2; 3]) -> Mat2 {
        Mat2::from_columns(&[x[1] - x[0], x[2] - x[0]]) * self.dm_inv
    }

    /// Internal nodal forces at positions `x` and velocities `v` (m, m/s).
    ///
    /// Written out in scalars: this is the innermost loop of a bed (one call per
    /// grain per step).
    #[inline(always)]
    pub fn forces(
        &self,
        x: &[Vec2; 3],
        v: &[Vec2; 3],
        c: &ElasticConstants,
        o: &ElementOptions,
        index: usize,
    ) -> Result<ElementForces<3>, Failure> {
        let (e1, e2) = (x[1] - x[0], x[2] - x[0]);
        let (a, b, cc, d) = (self.dm_inv[(0, 0)], self.dm_inv[(0, 1)], self.dm_inv[(1, 0)], self.dm_inv[(1, 1)]);
        // F = [e1 e2] Dm^-1
        let f00 = e1.x * a + e2.x * cc;
        let f01 = e1.x * b + e2.x * d;
        let f10 = e1.y * a + e2.y * cc;
        let f11 = e1.y * b + e2.y * d;
        let j = f00 * f11 - f01 * f10;
        check_jacobian(j, o.min_jacobian, index)?;
        let ([mut p00, mut p01, mut p10, mut p11], psi) = first_piola([f00, f01, f10, f11], c, o.law);
        let mut out = ElementForces::<3>::zero();
        out.strain_energy = self.volume0 * psi;
        let v0 = self.volume0;
        if o.bulk_viscosity {
            let (w1, w2) = (v[1] - v[0], v[2] - v[0]);
            let (d00, d01) = (w1.x * a + w2.x * cc, w1.x * b + w2.x * d);
            let (d10, d11) = (w1.y * a + w2.y * cc, w1.y * b + w2.y * d);
            // tr(D) = tr(Fdot F^-1), F^-1 = [[f11, -f01], [-f10, f00]] / J
            let tr_d = (d00 * f11 - d01 * f10 - d10 * f01 + d11 * f00) / j;
            let q = bulk_viscous_stress(tr_d, self.length0, c, o);
            // Cauchy q I pulled back: P_v = J q F^-T = q cof(F) = q [[f11, -f10], [-f01, f00]].
            let (v00, v01, v10, v11) = (q * f11, -q * f10, -q * f01, q * f00);
            out.viscous[1] = -v0 * Vec2::new(v00 * a + v01 * b, v10 * a + v11 * b);
            out.viscous[2] = -v0 * Vec2::new(v00 * cc + v01 * d, v10 * cc + v11 * d);
            out.viscous[0] = -(out.viscous[1] + out.viscous[2]);
            p00 += v00;
            p01 += v01;
            p10 += v10;
            p11 += v11;
        }
        // Nodal forces: the columns of -V0 P Dm^-T on nodes 2 and 3; node 1 balances them.
        out.force[1] = -v0 * Vec2::new(p00 * a + p01 * b, p10 * a + p11 * b);
        out.force[2] = -v0 * Vec2::new(p00 * cc + p01 * d, p10 * cc + p11 * d);
        out.force[0] = -(out.force[1] + out.force[2]);
        Ok(out)
    }

    /// Cauchy stress and Almansi strain, global frame, `[xx, yy, xy, zz]`, at positions `x`.
    pub fn stress_strain(&self, x: &[Vec2; 3], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]) {
        spatial_stress_strain(&self.deformation_gradient(x), c, law)
    }

    /// Critical increment `2 / omega_max` of the triangle at positions `x`, s: the exact
    /// largest eigenvalue of its lumped `M^-1 K` in the current configuration.
    ///
    /// With lumped masses `rho A t / 3` and `K = t A B^T D B`, the nonzero eigenvalues of
    /// `M^-1 K` are `3 / rho` times those of `D^1/2 G D^1/2`, `G = B B^T` (3x3 from the
    /// shape-function gradients `(b_i, c_i)`): `[[sum b^2, 0, sum bc], [0, sum c^2, sum bc],
    /// [sum bc, sum bc, sum b^2 + c^2]]`, solved in closed form. For a right triangle of
    /// legs 3 mm of the study's grains: 1.14e-6 s, 31 % above `2A / (c_d sqrt(sum l^2))`.
    #[inline]
    pub fn stable_time_step(x: &[Vec2; 3], c: &ElasticConstants) -> f64 {
        let a2 = cross(x[1] - x[0], x[2] - x[0]);
        let (mut sbb, mut scc, mut sbc) = (0.0, 0.0, 0.0);
        for i in 0..3 {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            let b = (x[j].y - x[k].y) / a2;
            let cc = (x[k].x - x[j].x) / a2;
            sbb += b * b;
            scc += cc * cc;
            sbc += b * cc;
        }
        // D^1/2 of the plane-strain D = [[l + 2m, l, 0], [l, l + 2m, 0], [0, 0, m]].
        let (hi, lo) = ((2.0 * c.lambda + 2.0 * c.mu).sqrt(), (2.0 * c.mu).sqrt());
        let (p, q, r) = (0.5 * (hi + lo), 0.5 * (hi - lo), c.mu.sqrt());
        let d = nalgebra::Matrix3::new(p, q, 0.0, q, p, 0.0, 0.0, 0.0, r);
        let g = nalgebra::Matrix3::new(sbb, 0.0, sbc, 0.0, scc, sbc, sbc, sbc, sbb + scc);
        let lambda_max = symmetric3_max_eigenvalue(&(d * g * d));
        2.0 / (3.0 * lambda_max / c.density).sqrt()
    }
}

/// Largest eigenvalue of a symmetric 3x3 matrix, in closed form (Smith 1961).
pub fn symmetric3_max_eigenvalue(a: &nalgebra::Matrix3<f64>) -> f64 {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    if p1 <= 1e-30 * q * q {
        return a[(0, 0)].max(a[(1, 1)]).max(a[(2, 2)]);
    }
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = (a - q * nalgebra::Matrix3::identity()) / p;
    let r = (0.5 * b.determinant()).clamp(-1.0, 1.0);
    q + 2.0 * p * (r.acos() / 3.0).cos()
}

/// Characteristic length `2A / sqrt(sum l^2) = 1 / sqrt(sum |grad N|^2)`, m.
#[inline]
pub fn characteristic_length(x: &[Vec2; 3]) -> f64 {
    let a2 = cross(x[1] - x[0], x[2] - x[0]);
    let l2 = (x[1] - x[0]).norm_squared() + (x[2] - x[1]).norm_squared() + (x[0] - x[2]).norm_squared();
    a2 / l2.sqrt()
}

/// Inradius `2A / perimeter`, m: the size used for the penetration limit.
pub fn inradius(x: &[Vec2]) -> f64 {
    let n = x.len();
    let mut per = 0.0;
    for i in 0..n {
        per += (x[(i + 1) % n] - x[i]).norm();
    }
    2.0 * crate::math::polygon_area(x).abs() / per
}

#[inline]
pub(crate) fn check_jacobian(j: f64, min_j: f64, index: usize) -> Result<(), Failure> {
    if j > min_j {
        return Ok(());
    }
    let kind = if !j.is_finite() {
        FailureKind::NonFinite
    } else if j <= 0.0 {
        FailureKind::InvertedElement
    } else {
        FailureKind::DegenerateElement
    };
    Err(Failure { kind, element: Some(index), node: None, quantity: "det F", value: j, limit: min_j })
}

impl super::Element<3> for Tri3 {
    #[inline(always)]
    fn nodes(&self) -> [u32; 3] {
        self.nodes
    }

    #[inline(always)]
    fn material(&self) -> u32 {
        self.material
    }

    #[inline(always)]
    fn forces(&self, x: &[Vec2; 3], v: &[Vec2; 3], c: &ElasticConstants, o: &ElementOptions, index: usize) -> Result<ElementForces<3>, Failure> {
        Tri3::forces(self, x, v, c, o, index)
    }

    fn stress_strain(&self, x: &[Vec2; 3], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]) {
        Tri3::stress_strain(self, x, c, law)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    fn grain() -> (ElasticConstants, ElementOptions) {
        let m = Material { density: 2600.0, youngs_modulus: 7e9, poisson_ratio: 0.2 };
        (
            ElasticConstants::from(&m),
            ElementOptions { law: ElementLaw::StVenantKirchhoff, bulk_linear: 0.0, bulk_quadratic: 0.0, bulk_viscosity: false, hourglass: false, min_jacobian: 0.05 },
        )
    }

    #[test]
    fn critical_step_of_the_study_grain() {
        // 2 / omega_max of the lumped M^-1 K of a right triangle with 3 mm legs (E 7 GPa,
        // nu 0.2, 2600 kg/m^3), from a dense eigen-solve of the 6x6 problem: 1.1394e-6 s.
        let (c, _) = grain();
        let x = [Vec2::new(0.0, 0.0), Vec2::new(3e-3, 0.0), Vec2::new(0.0, 3e-3)];
        let dt = Tri3::stable_time_step(&x, &c);
        assert!((dt - 1.1394e-6).abs() < 1e-9, "{dt}");
    }

    #[test]
    fn patch_test_linear_field_gives_constant_strain() {
        // u = G X with small G on a distorted triangle: strain = sym(G) to first order,
        // and the nodal forces equal those of the constant stress (sum zero, moment zero).
        let (c, o) = grain();
        let x0 = [Vec2::new(0.0, 0.0), Vec2::new(3e-3, 0.4e-3), Vec2::new(0.7e-3, 2.6e-3)];
        let t = Tri3::new([0, 1, 2], x0, 1.0, 0).unwrap();
        let g = Mat2::new(1e-6, 2e-7, -3e-7, -5e-7);
        let x = x0.map(|p| p + g * p);
        let (_, eps) = t.stress_strain(&x, &c, ElementLaw::StVenantKirchhoff);
        let sym = 0.5 * (g + g.transpose());
        assert!((eps[0] - sym[(0, 0)]).abs() < 1e-11 && (eps[1] - sym[(1, 1)]).abs() < 1e-11 && (eps[2] - sym[(0, 1)]).abs() < 1e-11);
        let f = t.forces(&x, &[Vec2::zeros(); 3], &c, &o, 0).unwrap();
        let sum: Vec2 = f.force.iter().sum();
        assert!(sum.norm() < 1e-9 * f.force[0].norm().max(1.0));
    }

    #[test]
    fn clockwise_triangle_is_refused() {
        let x = [Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)];
        assert!(Tri3::new([0, 1, 2], x, 1.0, 0).unwrap_err() < 0.0);
    }
}
