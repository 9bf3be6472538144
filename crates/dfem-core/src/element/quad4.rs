//! Four-node bilinear quad, plane strain, one-point (reduced) integration with
//! Flanagan–Belytschko hourglass control in stiffness form (like Abaqus CPE4R).
//! The projectile is meshed with these.
//!
//! With the centre gradients `b_I = dN_I/dX (0, 0)` and the hourglass base vector
//! `h = (1, -1, 1, -1)`, the hourglass shape vector is
//! `gamma_I = (h_I - (h . X_k) b_Ik) / 4`: it is orthogonal to every linear field,
//! so `q = sum_I gamma_I x_I` vanishes for any rigid motion and any uniform strain,
//! and the resisting force `f_I = -(K q + C dq/dt) gamma_I` stores the (artificial)
//! energy `K |q|^2 / 2` with `K = c_hg (lambda + 2 mu) t A0 sum_I |b_I|^2`, and
//! dissipates `C |dq/dt|^2`, `C = 2 zeta_hg sqrt(K M)` with the modal mass
//! `M = sum_I m_I gamma_I^2 / (sum_I gamma_I^2)^2`: the viscous part (FB's second
//! form) damps hourglass ringing left by impacts at the damping ratio `zeta_hg`.

use super::tri3::{ElementForces, check_jacobian};
use super::{ElasticConstants, ElementLaw, ElementOptions, bulk_viscous_stress, cofactor, first_piola, spatial_stress_strain};
use crate::error::{Failure, FailureKind};
use crate::math::{Mat2, Vec2, cross};

/// Natural coordinates of the nodes, counter-clockwise.
const XI: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
const ETA: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];
const H: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Reference data of one quad.
#[derive(Clone, Copy, Debug)]
pub struct Quad4 {
    /// Node indices, counter-clockwise.
    pub nodes: [u32; 4],
    /// Reference shape-function gradients at the centre, 1/m.
    pub b: [Vec2; 4],
    /// Hourglass shape vector, dimensionless.
    pub gamma: [f64; 4],
    /// Reference area, m².
    pub area0: f64,
    /// Reference volume, m³.
    pub volume0: f64,
    /// Hourglass stiffness `K = c_hg (lambda + 2 mu) t A0 sum_I |b_I|^2`, N/m.
    pub hourglass_stiffness: f64,
    /// Hourglass damping coefficient `C = 2 zeta_hg sqrt(K M)`, N s/m.
    pub hourglass_damping: f64,
    /// Material index.
    pub material: u32,
}

/// Centre gradients `b_I` and `det J(0)` of the quad with corners `x`.
fn centre_gradients(x: &[Vec2; 4]) -> Option<([Vec2; 4], f64)> {
    let mut j = Mat2::zeros();
    for i in 0..4 {
        j += x[i] * Vec2::new(0.25 * XI[i], 0.25 * ETA[i]).transpose();
    }
    let det = j.determinant();
    let jinv_t = j.try_inverse()?.transpose();
    Some((std::array::from_fn(|i| jinv_t * Vec2::new(0.25 * XI[i], 0.25 * ETA[i])), det))
}

/// Smallest corner cross product of the quad, m² (negative if some corner is re-entrant).
pub fn min_corner_area(x: &[Vec2; 4]) -> f64 {
    (0..4).map(|i| cross(x[(i + 1) % 4] - x[i], x[(i + 3) % 4] - x[i])).fold(f64::INFINITY, f64::min)
}

impl Quad4 {
    /// Builds the reference data. Fails (with the smallest corner area) if the quad is
    /// clockwise, non-convex or degenerate.
    pub fn new(
        nodes: [u32; 4],
        x: [Vec2; 4],
        thickness: f64,
        material: u32,
        c: &ElasticConstants,
        c_hg: f64,
        zeta_hg: f64,
    ) -> Result<Self, f64> {
        let corner = min_corner_area(&x);
        let scale = (x[2] - x[0]).norm_squared().max((x[3] - x[1]).norm_squared());
        if !(corner > 1e-9 * scale) {
            return Err(corner);
        }
        let (b, det) = centre_gradients(&x).ok_or(corner)?;
        let area0 = 4.0 * det;
        let hx: Vec2 = (0..4).map(|i| H[i] * x[i]).sum();
        let gamma = std::array::from_fn(|i| 0.25 * (H[i] - hx.dot(&b[i])));
        let bb: f64 = b.iter().map(|v| v.norm_squared()).sum();
        let hourglass_stiffness = c_hg * (c.lambda + 2.0 * c.mu) * thickness * area0 * bb;
        let m = Self::lumped_masses(&x, c.density, thickness);
        let g2: f64 = gamma.iter().map(|g| g * g).sum();
        let modal_mass: f64 = (0..4).map(|i| m[i] * gamma[i] * gamma[i]).sum::<f64>() / (g2 * g2);
        let hourglass_damping = 2.0 * zeta_hg * (hourglass_stiffness * modal_mass).sqrt();
        Ok(Self { nodes, b, gamma, area0, volume0: area0 * thickness, hourglass_stiffness, hourglass_damping, material })
    }

    /// Lumped (row-sum) nodal masses `rho t int N_I dA`, kg, by 2x2 Gauss quadrature.
    pub fn lumped_masses(x: &[Vec2; 4], density: f64, thickness: f64) -> [f64; 4] {
        let g = 1.0 / 3f64.sqrt();
        let mut m = [0.0; 4];
        for (xi, eta) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
            let mut j = Mat2::zeros();
            let n: [f64; 4] = std::array::from_fn(|i| 0.25 * (1.0 + XI[i] * xi) * (1.0 + ETA[i] * eta));
            for i in 0..4 {
                j += x[i] * Vec2::new(0.25 * XI[i] * (1.0 + ETA[i] * eta), 0.25 * ETA[i] * (1.0 + XI[i] * xi)).transpose();
            }
            let det = j.determinant();
            for i in 0..4 {
                m[i] += density * thickness * n[i] * det;
            }
        }
        m
    }

    /// Deformation gradient at the centre, `F = sum_I x_I (x) b_I` (positions taken
    /// relative to node 0, exact since `sum_I b_I = 0`, and free of round-off far from the origin).
    #[inline]
    pub fn deformation_gradient(&self, x: &[Vec2; 4]) -> Mat2 {
        let mut f = Mat2::zeros();
        for i in 1..4 {
            f += (x[i] - x[0]) * self.b[i].transpose();
        }
        f
    }

    /// Hourglass mode amplitude `q = sum_I gamma_I x_I`, m (relative to node 0, as above).
    #[inline]
    pub fn hourglass_mode(&self, x: &[Vec2; 4]) -> Vec2 {
        (1..4).map(|i| self.gamma[i] * (x[i] - x[0])).sum()
    }

    /// Internal nodal forces at positions `x` and velocities `v`.
    #[inline(always)]
    pub fn forces(
        &self,
        x: &[Vec2; 4],
        v: &[Vec2; 4],
        c: &ElasticConstants,
        o: &ElementOptions,
        index: usize,
    ) -> Result<ElementForces<4>, Failure> {
        let f = self.deformation_gradient(x);
        let j = f.determinant();
        check_jacobian(j, o.min_jacobian, index)?;
        let corner = min_corner_area(x);
        if corner <= 0.0 {
            return Err(Failure {
                kind: FailureKind::InvertedElement,
                element: Some(index),
                node: None,
                quantity: "smallest quad corner area (m²)",
                value: corner,
                limit: 0.0,
            });
        }
        let (pf, psi) = first_piola([f[(0, 0)], f[(0, 1)], f[(1, 0)], f[(1, 1)]], c, o.law);
        let mut p = Mat2::new(pf[0], pf[1], pf[2], pf[3]);
        let mut out = ElementForces::<4> {
            force: [Vec2::zeros(); 4],
            viscous: [Vec2::zeros(); 4],
            hourglass_viscous: [Vec2::zeros(); 4],
            strain_energy: self.volume0 * psi,
            hourglass_energy: 0.0,
        };
        if o.bulk_viscosity {
            let mut fdot = Mat2::zeros();
            for i in 1..4 {
                fdot += (v[i] - v[0]) * self.b[i].transpose();
            }
            let cof = cofactor(&f);
            let tr_d = (fdot[(0, 0)] * cof[(0, 0)] + fdot[(0, 1)] * cof[(0, 1)] + fdot[(1, 0)] * cof[(1, 0)] + fdot[(1, 1)] * cof[(1, 1)]) / j;
            let length = characteristic_length(self, &f);
            let q = bulk_viscous_stress(tr_d, length, c, o);
            let pv = q * cof;
            for i in 0..4 {
                out.viscous[i] = -self.volume0 * pv * self.b[i];
            }
            p += pv;
        }
        for i in 0..4 {
            out.force[i] = -self.volume0 * p * self.b[i];
        }
        if o.hourglass {
            let q = self.hourglass_mode(x);
            let qdot: Vec2 = (1..4).map(|i| self.gamma[i] * (v[i] - v[0])).sum();
            for i in 0..4 {
                let viscous = -self.hourglass_damping * self.gamma[i] * qdot;
                out.force[i] += -self.hourglass_stiffness * self.gamma[i] * q + viscous;
                out.hourglass_viscous[i] = viscous;
            }
            out.hourglass_energy = 0.5 * self.hourglass_stiffness * q.norm_squared();
        }
        Ok(out)
    }

    /// Cauchy stress and Almansi strain, global frame, `[xx, yy, xy, zz]`, at positions `x`.
    pub fn stress_strain(&self, x: &[Vec2; 4], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]) {
        spatial_stress_strain(&self.deformation_gradient(x), c, law)
    }

    /// Critical increment `2 / omega_max` of the quad at positions `x` with its own lumped
    /// masses `m` (kg; [`Quad4::lumped_masses`]), s: the largest eigenvalue of `M^-1 K`, `K` the one-point stiffness
    /// `t A B^T D B` with the current centre gradients plus the hourglass stiffness
    /// `K_hg gamma gamma^T` per direction (8x8, solved numerically).
    pub fn stable_time_step(&self, x: &[Vec2; 4], m: &[f64; 4], c: &ElasticConstants, thickness: f64) -> f64 {
        let f = self.deformation_gradient(x);
        let j = f.determinant();
        let cof = cofactor(&f);
        let g: [Vec2; 4] = std::array::from_fn(|i| cof * self.b[i] / j);
        let volume = self.area0 * j * thickness;
        let (l2m, l, mu) = (c.lambda + 2.0 * c.mu, c.lambda, c.mu);
        let mut k = nalgebra::SMatrix::<f64, 8, 8>::zeros();
        for a in 0..4 {
            for b in 0..4 {
                let (ga, gb) = (g[a], g[b]);
                // B_a^T D B_b for B = [[gx, 0], [0, gy], [gy, gx]].
                let kab = nalgebra::Matrix2::new(
                    l2m * ga.x * gb.x + mu * ga.y * gb.y,
                    l * ga.x * gb.y + mu * ga.y * gb.x,
                    l * ga.y * gb.x + mu * ga.x * gb.y,
                    l2m * ga.y * gb.y + mu * ga.x * gb.x,
                ) * volume
                    + nalgebra::Matrix2::identity() * (self.hourglass_stiffness * self.gamma[a] * self.gamma[b]);
                let s = 1.0 / (m[a] * m[b]).sqrt();
                for r in 0..2 {
                    for q in 0..2 {
                        k[(2 * a + r, 2 * b + q)] = kab[(r, q)] * s;
                    }
                }
            }
        }
        let lambda_max = k.symmetric_eigenvalues().max();
        2.0 / lambda_max.sqrt()
    }
}

/// `1 / sqrt(sum_I |F^-T b_I|^2)`, m: the element's characteristic length in the current configuration.
#[inline]
fn characteristic_length(q: &Quad4, f: &Mat2) -> f64 {
    let cof = cofactor(f);
    let j = f.determinant();
    let s: f64 = q.b.iter().map(|b| (cof * b).norm_squared()).sum::<f64>() / (j * j);
    1.0 / s.sqrt()
}

impl super::Element<4> for Quad4 {
    #[inline(always)]
    fn nodes(&self) -> [u32; 4] {
        self.nodes
    }

    #[inline(always)]
    fn material(&self) -> u32 {
        self.material
    }

    #[inline(always)]
    fn forces(&self, x: &[Vec2; 4], v: &[Vec2; 4], c: &ElasticConstants, o: &ElementOptions, index: usize) -> Result<ElementForces<4>, Failure> {
        Quad4::forces(self, x, v, c, o, index)
    }

    fn stress_strain(&self, x: &[Vec2; 4], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]) {
        Quad4::stress_strain(self, x, c, law)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    #[test]
    fn gamma_is_orthogonal_to_linear_fields() {
        let x = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.3), Vec2::new(2.4, 1.9), Vec2::new(-0.2, 1.5)];
        let c = ElasticConstants::from(&Material { density: 2500.0, youngs_modulus: 4.5e9, poisson_ratio: 0.2 });
        let q = Quad4::new([0, 1, 2, 3], x, 1.0, 0, &c, 0.05, 0.1).unwrap();
        let s: f64 = q.gamma.iter().sum();
        let sx: f64 = (0..4).map(|i| q.gamma[i] * x[i].x).sum();
        let sy: f64 = (0..4).map(|i| q.gamma[i] * x[i].y).sum();
        let sh: f64 = (0..4).map(|i| q.gamma[i] * H[i]).sum();
        assert!(s.abs() < 1e-14 && sx.abs() < 1e-14 && sy.abs() < 1e-14);
        assert!((sh - 1.0).abs() < 1e-14);
        // F at the reference configuration is the identity.
        let f = q.deformation_gradient(&x);
        assert!((f - Mat2::identity()).norm() < 1e-13);
        // Row-sum masses add up to rho t A.
        let m: f64 = Quad4::lumped_masses(&x, 2500.0, 1.0).iter().sum();
        assert!((m - 2500.0 * q.area0).abs() < 1e-10 * m);
    }
}
