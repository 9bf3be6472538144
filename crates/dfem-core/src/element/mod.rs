//! Finite elements: the elastic laws shared by the constant-strain triangle
//! ([`tri3`]) and the one-point quad ([`quad4`]), both exact under large rigid
//! rotation and equal to linear elasticity at small strain (the grains of a bed
//! strain by 1e-6 to 1e-3):
//!
//! - [`ElementLaw::StVenantKirchhoff`] (total Lagrangian, the default): Green
//!   strain `E = (F^T F - I) / 2`, `S = lambda tr(E) I + 2 mu E`, `P = F S`,
//!   `psi = mu E:E + lambda/2 tr(E)^2`. No square root or division: the fastest.
//! - [`ElementLaw::Corotational`]: `F = R U` by the closed-form 2x2 polar
//!   decomposition, `eps = U - I`, `P = R (lambda tr(eps) I + 2 mu eps)`, the exact
//!   derivative of `psi = mu eps:eps + lambda/2 tr(eps)^2`. No stiffening or
//!   softening at finite strain; one square root and one division more.
//!
//! Plane strain (`eps_zz = 0`). Energies are per unit reference volume.

pub mod quad4;
pub mod tri3;

use crate::error::Failure;
use crate::math::{Mat2, Vec2, polar_rotation, rotation};
use crate::material::Material;
pub use tri3::ElementForces;

/// What the solver's element loop needs of an element of `N` nodes: the triangle and
/// the quad go through one loop (`solver::elements`).
pub trait Element<const N: usize>: Sync {
    /// Node indices, counter-clockwise.
    fn nodes(&self) -> [u32; N];
    /// Material index.
    fn material(&self) -> u32;
    /// Internal nodal forces (N) and energies (J) at positions `x` (m) and velocities
    /// `v` (m/s); a failure names element `index`.
    fn forces(&self, x: &[Vec2; N], v: &[Vec2; N], c: &ElasticConstants, o: &ElementOptions, index: usize) -> Result<ElementForces<N>, Failure>;
    /// Cauchy stress and Almansi strain, global frame, `[xx, yy, xy, zz]` (Pa; tensor
    /// components), at positions `x` (m).
    fn stress_strain(&self, x: &[Vec2; N], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]);
}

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

/// The elastic law of the elements (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElementLaw {
    /// Total Lagrangian St. Venant–Kirchhoff.
    StVenantKirchhoff,
    /// Corotational linear elasticity.
    Corotational,
}

/// First Piola stress `[P00, P01, P10, P11]` (Pa) and stored energy density (J/m³)
/// of the deformation gradient `f = [F00, F01, F10, F11]`.
#[inline(always)]
pub fn first_piola(f: [f64; 4], c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], f64) {
    let [f00, f01, f10, f11] = f;
    match law {
        ElementLaw::StVenantKirchhoff => {
            let e00 = 0.5 * (f00 * f00 + f10 * f10 - 1.0);
            let e11 = 0.5 * (f01 * f01 + f11 * f11 - 1.0);
            let e01 = 0.5 * (f00 * f01 + f10 * f11);
            let tr = e00 + e11;
            let (s00, s11, s01) = (c.lambda * tr + 2.0 * c.mu * e00, c.lambda * tr + 2.0 * c.mu * e11, 2.0 * c.mu * e01);
            let psi = c.mu * (e00 * e00 + e11 * e11 + 2.0 * e01 * e01) + 0.5 * c.lambda * tr * tr;
            ([f00 * s00 + f01 * s01, f00 * s01 + f01 * s11, f10 * s00 + f11 * s01, f10 * s01 + f11 * s11], psi)
        }
        ElementLaw::Corotational => {
            let k = Corotated::new(&Mat2::new(f00, f01, f10, f11), c);
            let p = k.piola();
            ([p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]], k.energy_density)
        }
    }
}

/// Cauchy stress and Euler–Almansi strain in the global frame, `[xx, yy, xy, zz]`
/// (Pa; tensor components), of the deformation gradient `f` under `law`.
pub fn spatial_stress_strain(f: &Mat2, c: &ElasticConstants, law: ElementLaw) -> ([f64; 4], [f64; 4]) {
    let j = f.determinant();
    let b_inv = (f * f.transpose()).try_inverse().unwrap_or(Mat2::identity());
    let almansi = 0.5 * (Mat2::identity() - b_inv);
    let strain = [almansi[(0, 0)], almansi[(1, 1)], almansi[(0, 1)], 0.0];
    match law {
        ElementLaw::StVenantKirchhoff => {
            let e = 0.5 * (f.transpose() * f - Mat2::identity());
            let tr = e[(0, 0)] + e[(1, 1)];
            let s = c.lambda * tr * Mat2::identity() + 2.0 * c.mu * e;
            let sigma = f * s * f.transpose() / j;
            ([sigma[(0, 0)], sigma[(1, 1)], sigma[(0, 1)], c.lambda * tr / j], strain)
        }
        ElementLaw::Corotational => {
            let (stress, _) = Corotated::new(f, c).global(c);
            (stress, strain)
        }
    }
}

/// Options of the element force loop (from the configuration's effects).
#[derive(Clone, Copy, Debug)]
pub struct ElementOptions {
    /// The elastic law.
    pub law: ElementLaw,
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
    #[inline(always)]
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
