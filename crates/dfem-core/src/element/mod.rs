//! Finite elements: the corotational linear-elastic kernel shared by the
//! constant-strain triangle ([`tri3`]) and the one-point quad ([`quad4`]).
//!
//! Both are exact under large rigid rotation: the deformation gradient is
//! split `F = R U` (closed-form 2x2 polar decomposition), the small-strain law
//! acts on the corotated strain `eps = U - I`, and the first Piola stress is
//! `P = R (lambda tr(eps) I + 2 mu eps)`, which is the exact derivative of the
//! stored energy `psi = mu eps:eps + lambda/2 tr(eps)^2` (per unit reference
//! volume). Plane strain: `sigma_zz = lambda tr(eps)`.

pub mod quad4;
pub mod tri3;

use crate::math::{Mat2, polar_rotation, rotation};
use crate::material::Material;

/// Per-material constants the element loops need, precomputed once.
#[derive(Clone, Copy, Debug)]
pub struct ElasticConstants {
    /// Lamé's first parameter, Pa.
    pub lambda: f64,
    /// Shear modulus, Pa.
    pub mu: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// Dilatational wave speed, m/s.
    pub wave_speed: f64,
}

impl From<&Material> for ElasticConstants {
    fn from(m: &Material) -> Self {
        let (lambda, mu) = m.lame();
        Self { lambda, mu, density: m.density, wave_speed: m.dilatational_wave_speed() }
    }
}

/// Options of the element force loop (from the configuration's effects).
#[derive(Clone, Copy, Debug)]
pub struct ElementOptions {
    /// Linear bulk viscosity coefficient b1 (0 when the effect is off).
    pub bulk_linear: f64,
    /// Quadratic bulk viscosity coefficient b2 (0 when off).
    pub bulk_quadratic: f64,
    /// Whether bulk viscosity is computed at all.
    pub bulk_viscosity: bool,
    /// Whether hourglass forces are computed.
    pub hourglass: bool,
    /// det F below this is a degenerate element.
    pub min_jacobian: f64,
}

/// Result of the corotational kernel at one integration point.
#[derive(Clone, Copy, Debug)]
pub struct Corotated {
    /// Cosine and sine of the rotation `R`.
    pub rotation: (f64, f64),
    /// Corotated (Biot) strain `U - I`, dimensionless.
    pub strain: Mat2,
    /// Corotated stress `lambda tr(eps) I + 2 mu eps`, Pa.
    pub stress: Mat2,
    /// Stored energy per unit reference volume, J/m³.
    pub energy_density: f64,
}

impl Corotated {
    /// Polar-decomposes `f` and applies the linear law.
    #[inline]
    pub fn new(f: &Mat2, c: &ElasticConstants) -> Self {
        let (cs, sn) = polar_rotation(f);
        // U = R^T F, symmetrised against round-off.
        let u00 = cs * f[(0, 0)] + sn * f[(1, 0)];
        let u11 = -sn * f[(0, 1)] + cs * f[(1, 1)];
        let u01 = 0.5 * ((cs * f[(0, 1)] + sn * f[(1, 1)]) + (-sn * f[(0, 0)] + cs * f[(1, 0)]));
        let (e00, e11, e01) = (u00 - 1.0, u11 - 1.0, u01);
        let tr = e00 + e11;
        let s00 = c.lambda * tr + 2.0 * c.mu * e00;
        let s11 = c.lambda * tr + 2.0 * c.mu * e11;
        let s01 = 2.0 * c.mu * e01;
        let energy_density = c.mu * (e00 * e00 + e11 * e11 + 2.0 * e01 * e01) + 0.5 * c.lambda * tr * tr;
        Self {
            rotation: (cs, sn),
            strain: Mat2::new(e00, e01, e01, e11),
            stress: Mat2::new(s00, s01, s01, s11),
            energy_density,
        }
    }

    /// First Piola-Kirchhoff stress `P = R sigma_c`, Pa.
    #[inline]
    pub fn piola(&self) -> Mat2 {
        rotation(self.rotation.0, self.rotation.1) * self.stress
    }

    /// Stress and strain in the global frame, `[xx, yy, xy, zz]` (Pa; dimensionless
    /// tensor components). Plane strain: `eps_zz = 0`, `sigma_zz = lambda tr(eps)`.
    pub fn global(&self, c: &ElasticConstants) -> ([f64; 4], [f64; 4]) {
        let r = rotation(self.rotation.0, self.rotation.1);
        let s = r * self.stress * r.transpose();
        let e = r * self.strain * r.transpose();
        let szz = c.lambda * (self.strain[(0, 0)] + self.strain[(1, 1)]);
        ([s[(0, 0)], s[(1, 1)], s[(0, 1)], szz], [e[(0, 0)], e[(1, 1)], e[(0, 1)], 0.0])
    }
}

/// Bulk-viscosity pressure term (Abaqus/Explicit form), as a Cauchy stress `q I`, Pa:
/// `q = b1 rho c_d L tr(D) - rho (b2 L tr(D))^2 [tr(D) < 0]`, `L` the element's
/// characteristic length, `tr(D)` the volumetric strain rate (1/s).
#[inline]
pub fn bulk_viscous_stress(tr_d: f64, length: f64, c: &ElasticConstants, o: &ElementOptions) -> f64 {
    let mut q = o.bulk_linear * c.density * c.wave_speed * length * tr_d;
    if tr_d < 0.0 && o.bulk_quadratic > 0.0 {
        let a = o.bulk_quadratic * length * tr_d;
        q -= c.density * a * a;
    }
    q
}

/// Cofactor matrix `det(F) F^-T` of a 2x2 matrix.
#[inline]
pub fn cofactor(f: &Mat2) -> Mat2 {
    Mat2::new(f[(1, 1)], -f[(1, 0)], -f[(0, 1)], f[(0, 0)])
}

/// Damping ratio of the highest mode added by linear bulk viscosity, and the
/// factor `sqrt(1 + xi^2) - xi` by which it shortens the stable increment.
pub fn bulk_viscosity_dt_factor(b1: f64) -> f64 {
    (1.0 + b1 * b1).sqrt() - b1
}
