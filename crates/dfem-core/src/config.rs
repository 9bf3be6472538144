//! Run options: which physics terms are on, and the numerical knobs that trade
//! accuracy for time. Every default is named here with its reason.

use crate::element::ElementLaw;
use crate::error::InputError;

/// Physics terms of the force assembly. A term that is off is not computed at all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effects {
    /// Coulomb friction with a tangential spring (contact history).
    pub friction: bool,
    /// Normal contact damping chosen from the target restitution.
    pub contact_damping: bool,
    /// Linear (and optional quadratic) bulk viscosity in the elements.
    pub bulk_viscosity: bool,
    /// Hourglass control of the one-point quads.
    pub hourglass: bool,
    /// Gravity (the schedule).
    pub gravity: bool,
    /// The energy ledger (every step; recorded every `ledger_interval` steps).
    pub energy_ledger: bool,
}

impl Default for Effects {
    fn default() -> Self {
        Self { friction: true, contact_damping: true, bulk_viscosity: true, hourglass: true, gravity: true, energy_ledger: true }
    }
}

/// Which narrow phase computes contact manifolds between polygon colliders
/// (boundary segments always use node to face).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NarrowPhase {
    /// Separating axis with the incident edge clipped to the reference face, its clip ends the reference vertices (default: measured the most robust; its energy can jump when the incident edge changes).
    Sat,
    /// Every vertex inside the other against its nearest face (energy continuous; loses the face's depth where corners meet).
    NodeToFace,
    /// The whole incident polygon clipped to the reference face's slab (continuous from one point to two; clip points are not gradients).
    Slab,
    /// parry2d's general polygonal-feature-map manifolds (GJK/EPA + feature clipping).
    Parry,
}

/// Numerical options of a simulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Out-of-plane thickness, m (masses and forces are per this thickness).
    pub thickness: f64,
    /// Physics terms switched on.
    pub effects: Effects,
    /// Elastic law of the elements (St. Venant–Kirchhoff by default; see `element`).
    pub element_law: ElementLaw,
    /// Fraction of the critical increment used when the step is automatic (0, 1].
    pub dt_safety: f64,
    /// A user-given fixed step, s; refused if above the critical step unless `dt_force`.
    pub dt_fixed: Option<f64>,
    /// Accept `dt_fixed` even above the critical step (for stability studies).
    pub dt_force: bool,
    /// At least this many steps per contact duration (accuracy of restitution and
    /// friction; see `time_step`); 0 turns the limit off.
    pub contact_resolution: f64,
    /// Re-estimate the stable increment every this many steps.
    pub dt_update_interval: u32,
    /// A stable increment below this fraction of the first estimate stops the run.
    pub dt_floor_fraction: f64,
    /// Absolute floor of the time step, s: a model whose step (automatic or fixed) is
    /// below it is refused, and a stable increment that falls below it stops the run.
    pub dt_min: f64,
    /// Normal penalty stiffness per contact point is `penalty_scale * 0.1 * E_pair * thickness`
    /// (E_pair the harmonic mean of the two moduli; against a rigid obstacle, the element's
    /// modulus). At 1 the contact barely lowers the stable increment (ratio about 0.96),
    /// like Abaqus/Explicit's default penalty.
    pub penalty_scale: f64,
    /// Tangential over normal contact stiffness (Mindlin's 2(1-nu)/(2-nu) = 0.89 for nu = 0.2).
    pub tangential_stiffness_ratio: f64,
    /// Verlet-list skin distance, m; `None` picks 0.1 x the median element size (4 inradii).
    pub skin: Option<f64>,
    /// Overlap deeper than this fraction of the smaller element's inradius stops the run.
    pub max_penetration_fraction: f64,
    /// det F below this stops the run (degenerate element); det F <= 0 is an inversion.
    pub min_jacobian: f64,
    /// A node faster than this fraction of the slowest material wave speed stops the run.
    pub max_speed_fraction: f64,
    /// Linear bulk viscosity coefficient b1 (Abaqus/Explicit default 0.06).
    pub bulk_viscosity_linear: f64,
    /// Quadratic bulk viscosity coefficient b2 (Abaqus default 1.2; 0 = off by default here).
    pub bulk_viscosity_quadratic: f64,
    /// Flanagan-Belytschko hourglass stiffness as a fraction of the element's P-wave stiffness.
    pub hourglass_coefficient: f64,
    /// Damping ratio of the hourglass modes (viscous hourglass control); 0 = stiffness only.
    pub hourglass_damping: f64,
    /// Record a ledger entry every this many steps.
    pub ledger_interval: u32,
    /// Most ledger entries kept in memory: when the history is full, every second
    /// entry is dropped and the recording interval doubles (see `Simulation::energy_history`).
    pub history_limit: u32,
    /// Energy balance error above this fraction of the largest term stops the run (0 = never).
    pub max_energy_error: f64,
    /// Damping ratio of the contact nodes' own ringing against the bodies' motion (the
    /// local dashpot of `contact::damping`; 0 = off).
    pub local_damping: f64,
    /// Narrow phase for polygon pairs.
    pub narrow_phase: NarrowPhase,
    /// Worker threads (results are bitwise identical for any count).
    pub threads: usize,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            thickness: 1.0,
            effects: Effects::default(),
            element_law: ElementLaw::StVenantKirchhoff,
            dt_safety: 0.8,
            dt_fixed: None,
            dt_force: false,
            contact_resolution: 10.0,
            dt_update_interval: 100,
            dt_floor_fraction: 1e-3,
            dt_min: 1e-12,
            penalty_scale: 1.0,
            tangential_stiffness_ratio: 2.0 * (1.0 - 0.2) / (2.0 - 0.2),
            skin: None,
            max_penetration_fraction: 0.5,
            min_jacobian: 0.05,
            max_speed_fraction: 0.5,
            bulk_viscosity_linear: 0.06,
            bulk_viscosity_quadratic: 0.0,
            hourglass_coefficient: 0.05,
            hourglass_damping: 0.1,
            ledger_interval: 1,
            history_limit: 100_000,
            max_energy_error: 0.0,
            local_damping: 0.05,
            narrow_phase: NarrowPhase::Sat,
            threads: 1,
        }
    }
}

fn positive(name: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(InputError::new(format!("config.{name} = {v}: must be finite and > 0"))) }
}

fn non_negative(name: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(InputError::new(format!("config.{name} = {v}: must be finite and >= 0"))) }
}

impl Config {
    /// Checks every option; the message names the field and the allowed range.
    pub fn validate(&self) -> Result<(), InputError> {
        positive("thickness", self.thickness)?;
        if !(self.dt_safety > 0.0 && self.dt_safety <= 1.0) {
            return Err(InputError::new(format!("config.dt_safety = {}: must be in (0, 1]", self.dt_safety)));
        }
        if let Some(dt) = self.dt_fixed {
            positive("dt", dt)?;
        }
        if self.dt_update_interval == 0 {
            return Err(InputError::new("config.dt_update_interval = 0: must be >= 1"));
        }
        if !(self.dt_floor_fraction >= 0.0 && self.dt_floor_fraction < 1.0) {
            return Err(InputError::new(format!("config.dt_floor_fraction = {}: must be in [0, 1)", self.dt_floor_fraction)));
        }
        positive("dt_min", self.dt_min)?;
        if let Some(dt) = self.dt_fixed {
            if dt < self.dt_min {
                return Err(InputError::new(format!("config.dt = {dt:e} s: must be >= config.dt_min = {:e} s", self.dt_min)));
            }
        }
        positive("penalty_scale", self.penalty_scale)?;
        non_negative("contact_resolution", self.contact_resolution)?;
        positive("tangential_stiffness_ratio", self.tangential_stiffness_ratio)?;
        if let Some(s) = self.skin {
            positive("skin", s)?;
        }
        positive("max_penetration_fraction", self.max_penetration_fraction)?;
        if !(self.min_jacobian > 0.0 && self.min_jacobian < 1.0) {
            return Err(InputError::new(format!("config.min_jacobian = {}: must be in (0, 1)", self.min_jacobian)));
        }
        positive("max_speed_fraction", self.max_speed_fraction)?;
        non_negative("bulk_viscosity_linear", self.bulk_viscosity_linear)?;
        non_negative("bulk_viscosity_quadratic", self.bulk_viscosity_quadratic)?;
        non_negative("hourglass_coefficient", self.hourglass_coefficient)?;
        non_negative("hourglass_damping", self.hourglass_damping)?;
        non_negative("max_energy_error", self.max_energy_error)?;
        if !(self.local_damping >= 0.0 && self.local_damping <= 1.0) {
            return Err(InputError::new(format!("config.local_damping = {}: must be in [0, 1]", self.local_damping)));
        }
        if self.ledger_interval == 0 {
            return Err(InputError::new("config.ledger_interval = 0: must be >= 1"));
        }
        if self.history_limit < 2 {
            return Err(InputError::new(format!("config.history_limit = {}: must be >= 2", self.history_limit)));
        }
        if self.threads == 0 || self.threads > 1024 {
            return Err(InputError::new(format!("config.threads = {}: must be in [1, 1024]", self.threads)));
        }
        Ok(())
    }
}
