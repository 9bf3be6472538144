//! Linear elastic materials in plane strain, and the contact properties of a
//! pair of materials.

use crate::error::InputError;

/// An isotropic linear elastic material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Mass density, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio, dimensionless, in (-1, 0.5).
    pub poisson_ratio: f64,
}

impl Material {
    /// Checks the constants, naming material `index` in the message.
    pub fn validate(&self, index: usize) -> Result<(), InputError> {
        let name = format!("materials[{index}]");
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(InputError::new(format!("{name}.density = {}: must be finite and > 0 (kg/m³)", self.density)));
        }
        if !(self.youngs_modulus.is_finite() && self.youngs_modulus > 0.0) {
            return Err(InputError::new(format!(
                "{name}.youngs_modulus = {}: must be finite and > 0 (Pa)",
                self.youngs_modulus
            )));
        }
        if !(self.poisson_ratio.is_finite() && self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(InputError::new(format!(
                "{name}.poisson_ratio = {}: must be in (-1, 0.5)",
                self.poisson_ratio
            )));
        }
        Ok(())
    }

    /// Lamé constants `(lambda, mu)`, Pa.
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.youngs_modulus, self.poisson_ratio);
        (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu)))
    }

    /// P-wave (constrained) modulus `lambda + 2 mu = E (1-nu) / ((1+nu)(1-2nu))`, Pa.
    pub fn p_wave_modulus(&self) -> f64 {
        let (l, m) = self.lame();
        l + 2.0 * m
    }

    /// Dilatational wave speed `c_d = sqrt((lambda + 2 mu) / rho)`, m/s.
    pub fn dilatational_wave_speed(&self) -> f64 {
        (self.p_wave_modulus() / self.density).sqrt()
    }
}

/// Contact properties of a pair of materials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interaction {
    /// Coulomb friction coefficient, dimensionless, >= 0.
    pub friction: f64,
    /// Target normal coefficient of restitution, in (0, 1].
    pub restitution: f64,
}

impl Default for Interaction {
    /// The reference study's friction (mu = 0.84) and a moderately damped contact (e = 0.5).
    fn default() -> Self {
        Self { friction: 0.84, restitution: 0.5 }
    }
}

impl Interaction {
    /// Checks the values, naming the pair in the message.
    pub fn validate(&self, name: &str) -> Result<(), InputError> {
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(InputError::new(format!("{name}.friction = {}: must be finite and >= 0", self.friction)));
        }
        if !(self.restitution.is_finite() && self.restitution > 0.0 && self.restitution <= 1.0) {
            return Err(InputError::new(format!("{name}.restitution = {}: must be in (0, 1]", self.restitution)));
        }
        Ok(())
    }
}

/// Symmetric table of [`Interaction`]s between materials, plus one row for
/// rigid obstacles (index `n_materials`).
#[derive(Clone, Debug)]
pub struct InteractionTable {
    n: usize,
    entries: Vec<Interaction>,
}

impl InteractionTable {
    /// A table for `n_materials` materials (and obstacles), every pair set to `default`.
    pub fn uniform(n_materials: usize, default: Interaction) -> Self {
        let n = n_materials + 1;
        Self { n, entries: vec![default; n * n] }
    }

    /// Index used for rigid obstacles.
    pub fn obstacle_index(&self) -> usize {
        self.n - 1
    }

    /// Sets the pair `(a, b)` (and `(b, a)`).
    pub fn set(&mut self, a: usize, b: usize, value: Interaction) {
        self.entries[a * self.n + b] = value;
        self.entries[b * self.n + a] = value;
    }

    /// The pair `(a, b)`.
    #[inline]
    pub fn get(&self, a: usize, b: usize) -> Interaction {
        self.entries[a * self.n + b]
    }

    /// Number of rows (materials + 1).
    pub fn size(&self) -> usize {
        self.n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wave_speed_of_table_1_grains() {
        // Grains of the reference study: 2600 kg/m³, 7 GPa, nu = 0.2.
        let m = Material { density: 2600.0, youngs_modulus: 7.0e9, poisson_ratio: 0.2 };
        let expected = (7.0e9 * 0.8 / (1.2 * 0.6 * 2600.0f64)).sqrt();
        assert!((m.dilatational_wave_speed() - expected).abs() < 1e-9 * expected);
        let (l, mu) = m.lame();
        assert!((l + 2.0 * mu - 7.0e9 * 0.8 / (1.2 * 0.6)).abs() < 1e-3);
    }

    #[test]
    fn bad_constants_are_named() {
        let m = Material { density: 2600.0, youngs_modulus: 7.0e9, poisson_ratio: 0.5 };
        let e = m.validate(3).unwrap_err().to_string();
        assert!(e.contains("materials[3].poisson_ratio = 0.5"), "{e}");
    }
}
