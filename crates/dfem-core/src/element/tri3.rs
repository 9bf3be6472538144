//! Three-node constant-strain triangle in plane strain (Abaqus CPE3),
//! corotational, lumped mass. A grain is one of these.

use super::{Corotated, ElasticConstants, ElementOptions, bulk_viscous_stress, cofactor};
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
    /// Builds the reference data; `None` if the triangle is degenerate (returns its signed area otherwise).
    pub fn new(nodes: [u32; 3], x: [Vec2; 3], thickness: f64, material: u32) -> Result<Self, f64> {
        let dm = Mat2::from_columns(&[x[1] - x[0], x[2] - x[0]]);
        let det = dm.determinant();
        let area0 = 0.5 * det;
        let scale = (x[1] - x[0]).norm_squared().max((x[2] - x[0]).norm_squared()).max((x[2] - x[1]).norm_squared());
        if !(det > 1e-9 * scale) {
            return Err(area0);
        }
        let dm_inv = dm.try_inverse().ok_or(area0)?;
        Ok(Self { nodes, dm_inv, area0, volume0: area0 * thickness, material })
    }

    /// Deformation gradient for current node positions.
    #[inline]
    pub fn deformation_gradient(&self, x: &[Vec2; 3]) -> Mat2 {
        Mat2::from_columns(&[x[1] - x[0], x[2] - x[0]]) * self.dm_inv
    }

    /// Internal nodal forces at positions `x` and velocities `v` (m, m/s).
    #[inline]
    pub fn forces(
        &self,
        x: &[Vec2; 3],
        v: &[Vec2; 3],
        c: &ElasticConstants,
        o: &ElementOptions,
        index: usize,
    ) -> Result<ElementForces<3>, Failure> {
        let f = self.deformation_gradient(x);
        let j = f.determinant();
        check_jacobian(j, o.min_jacobian, index)?;
        let k = Corotated::new(&f, c);
        let mut p = k.piola();
        let mut out = ElementForces::<3>::zero();
        out.strain_energy = self.volume0 * k.energy_density;
        let dm_t = self.dm_inv.transpose();
        if o.bulk_viscosity {
            let fdot = Mat2::from_columns(&[v[1] - v[0], v[2] - v[0]]) * self.dm_inv;
            let cof = cofactor(&f);
            // tr(D) = tr(Fdot F^-1) = tr(Fdot cof(F)^T) / J
            let tr_d = (fdot[(0, 0)] * cof[(0, 0)] + fdot[(0, 1)] * cof[(0, 1)] + fdot[(1, 0)] * cof[(1, 0)] + fdot[(1, 1)] * cof[(1, 1)]) / j;
            let q = bulk_viscous_stress(tr_d, characteristic_length(x), c, o);
            // Cauchy q I pulled back: P_v = J q F^-T = q cof(F).
            let hv = -self.volume0 * q * cof * dm_t;
            out.viscous[1] = hv.column(0).into();
            out.viscous[2] = hv.column(1).into();
            out.viscous[0] = -(out.viscous[1] + out.viscous[2]);
            p += q * cof;
        }
        let h = -self.volume0 * p * dm_t;
        out.force[1] = h.column(0).into();
        out.force[2] = h.column(1).into();
        out.force[0] = -(out.force[1] + out.force[2]);
        Ok(out)
    }

    /// Global stress and strain `[xx, yy, xy, zz]` at positions `x`.
    pub fn stress_strain(&self, x: &[Vec2; 3], c: &ElasticConstants) -> ([f64; 4], [f64; 4]) {
        Corotated::new(&self.deformation_gradient(x), c).global(c)
    }

    /// Stable increment estimate `2 A / (c_d sqrt(sum of squared edge lengths))`, s,
    /// in the current configuration (the shape-function gradient bound; the
    /// smallest altitude is not conservative).
    #[inline]
    pub fn stable_time_step(x: &[Vec2; 3], wave_speed: f64) -> f64 {
        characteristic_length(x) / wave_speed
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    fn grain() -> (ElasticConstants, ElementOptions) {
        let m = Material { density: 2600.0, youngs_modulus: 7e9, poisson_ratio: 0.2 };
        (
            ElasticConstants::from(&m),
            ElementOptions { bulk_linear: 0.0, bulk_quadratic: 0.0, bulk_viscosity: false, hourglass: false, min_jacobian: 0.05 },
        )
    }

    #[test]
    fn patch_test_linear_field_gives_constant_strain() {
        // u = G X with small G on a distorted triangle: corotated strain = sym(G) to first order,
        // and the nodal forces equal those of the constant stress (sum zero, moment zero).
        let (c, o) = grain();
        let x0 = [Vec2::new(0.0, 0.0), Vec2::new(3e-3, 0.4e-3), Vec2::new(0.7e-3, 2.6e-3)];
        let t = Tri3::new([0, 1, 2], x0, 1.0, 0).unwrap();
        let g = Mat2::new(1e-6, 2e-7, -3e-7, -5e-7);
        let x = x0.map(|p| p + g * p);
        let (_, eps) = t.stress_strain(&x, &c);
        let sym = 0.5 * (g + g.transpose());
        assert!((eps[0] - sym[(0, 0)]).abs() < 1e-12 && (eps[1] - sym[(1, 1)]).abs() < 1e-12 && (eps[2] - sym[(0, 1)]).abs() < 1e-12);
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
