//! Stable time increment of the explicit central-difference scheme.
//!
//! Element estimate: `min_e 2 / omega_e`, `omega_e^2` the largest eigenvalue of
//! the element's lumped `M^-1 K` in the current configuration (closed form for
//! triangles, numerical for quads; see the elements), shortened by
//! `sqrt(1 + b1^2) - b1` when bulk viscosity is on.
//! Contact estimate: `2 sqrt(m_min / (2 k_n))`, two points of the smallest mass
//! a contact moves (a lumped node; a rigid body's effective mass at its farthest
//! point) on the stiffest penalty spring, shortened by `sqrt(1 + z^2) - z` for the
//! local dashpot's ratio `z` (`contact::damping`; the bodies' dashpot is capped).
//! The two act on the same nodes, so their frequencies add in quadrature:
//! `1/dt_crit^2 = 1/dt_element^2 + 1/dt_contact^2` (Weyl's bound on the largest
//! eigenvalue of the summed stiffness; more conservative than their minimum).
//!
//! Stability is not accuracy: a contact resolved in two steps is stable but its
//! restitution is wrong. The resolution limit `t_c / N` keeps at least `N`
//! (config `contact_resolution`) steps in the contact duration
//! `t_c = pi / sqrt(2 k_n / m_body)` of the two lightest bodies on one point.
//! The increment used is `safety * min(critical, resolution)`.

/// Components of the stable increment, s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StableStep {
    /// Element estimate, s (infinite if every body is rigid).
    pub element: f64,
    /// Element that sets it.
    pub element_index: Option<usize>,
    /// Contact estimate, s (infinite without contact).
    pub contact: f64,
    /// The critical (stability) increment combining both, s.
    pub critical: f64,
    /// The contact resolution limit, s (infinite when off or without contact).
    pub resolution: f64,
}

impl StableStep {
    /// Combines the element and contact estimates.
    pub fn new(element: f64, element_index: Option<usize>, contact: f64, resolution: f64) -> Self {
        let inv2 = if element.is_finite() { 1.0 / (element * element) } else { 0.0 }
            + if contact.is_finite() { 1.0 / (contact * contact) } else { 0.0 };
        let critical = if inv2 > 0.0 { 1.0 / inv2.sqrt() } else { f64::INFINITY };
        Self { element, element_index, contact, critical, resolution }
    }

    /// The increment the automatic step is a safety factor of, s.
    pub fn limit(&self) -> f64 {
        self.critical.min(self.resolution)
    }
}

/// Contact estimate for the smallest moved mass `m_min` (kg) and penalty `k_n` (N/m), s.
pub fn contact_estimate(m_min: f64, kn: f64) -> f64 {
    if !(kn > 0.0) || !m_min.is_finite() {
        return f64::INFINITY;
    }
    2.0 * (m_min / (2.0 * kn)).sqrt()
}

/// Effective mass of a rigid body (mass `m`, kg; polar inertia `i`, kg m²) pushed at a
/// point `sqrt(r2)` (m) from its centre, perpendicular to the arm (the smallest): kg.
pub fn rigid_point_mass(m: f64, i: f64, r2: f64) -> f64 {
    1.0 / (1.0 / m + r2 / i)
}

/// Resolution limit: contact duration `pi / sqrt(2 k_n / m_body)` over `steps` (0 = off).
pub fn resolution_estimate(m_body: f64, kn: f64, steps: f64) -> f64 {
    if !(kn > 0.0 && steps > 0.0) || !m_body.is_finite() {
        return f64::INFINITY;
    }
    std::f64::consts::PI / (2.0 * kn / m_body).sqrt() / steps
}
