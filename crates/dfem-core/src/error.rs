//! What can go wrong: bad input before a run, and failures during one.
//!
//! A run that fails stops at once; the simulation keeps the state of the step
//! at which the failure was seen (for non-finite values, the last finite step),
//! so everything before it stays readable.

use std::fmt;

/// Invalid input: the message names the offending field or index and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    /// One line, e.g. `triangles[12] is clockwise (signed area -4.5e-6 m²): nodes must be counter-clockwise`.
    pub message: String,
}

impl InputError {
    /// An input error with this message.
    pub fn new(message: impl Into<String>) -> Self {
        Self { message: message.into() }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for InputError {}

/// The kind of a run failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureKind {
    /// A position, velocity or force became NaN or infinite.
    NonFinite,
    /// An element turned inside out (det F <= 0).
    InvertedElement,
    /// An element was squashed below the allowed area ratio (det F below the floor).
    DegenerateElement,
    /// Two shapes overlap deeper than the allowed fraction of the smaller element.
    DeepPenetration,
    /// A node moves faster than the allowed fraction of the wave speed.
    Unstable,
    /// The stable time increment fell below the floor.
    TimeStepCollapse,
    /// The energy balance error exceeded its limit.
    EnergyBalance,
}

impl FailureKind {
    /// Stable short name, used by the Python layer (`dfem.SimulationError.kind`).
    pub fn name(self) -> &'static str {
        match self {
            FailureKind::NonFinite => "non_finite",
            FailureKind::InvertedElement => "inverted_element",
            FailureKind::DegenerateElement => "degenerate_element",
            FailureKind::DeepPenetration => "deep_penetration",
            FailureKind::Unstable => "unstable",
            FailureKind::TimeStepCollapse => "time_step_collapse",
            FailureKind::EnergyBalance => "energy_balance",
        }
    }

    fn likely_cause(self) -> &'static str {
        match self {
            FailureKind::NonFinite | FailureKind::Unstable | FailureKind::EnergyBalance => {
                "the time step is above the stable limit, or an input was not finite"
            }
            FailureKind::InvertedElement | FailureKind::DegenerateElement => {
                "the time step is too large, or the load or impact is too violent for this mesh"
            }
            FailureKind::DeepPenetration => {
                "contact stiffness too low for this impact speed (raise penalty_scale), or the time step is too large"
            }
            FailureKind::TimeStepCollapse => "an element is being crushed",
        }
    }
}

/// A run failure: what, where (element, body, node), when (step, time) and how much.
#[derive(Clone, Debug, PartialEq)]
pub struct SimError {
    /// What went wrong.
    pub kind: FailureKind,
    /// Step at which it was detected.
    pub step: u64,
    /// Simulated time at which it was detected, s.
    pub time: f64,
    /// Element involved, if any.
    pub element: Option<usize>,
    /// Body involved, if any.
    pub body: Option<usize>,
    /// Node involved, if any.
    pub node: Option<usize>,
    /// Name of the offending quantity, e.g. `det F`.
    pub quantity: &'static str,
    /// Its value (SI).
    pub value: f64,
    /// The limit it broke (SI).
    pub limit: f64,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} at step {}, t = {:.6e} s:", self.kind.name(), self.step, self.time)?;
        if let Some(e) = self.element {
            write!(f, " element {e}")?;
        }
        if let Some(b) = self.body {
            write!(f, " (body {b})")?;
        }
        if let Some(n) = self.node {
            write!(f, " node {n}")?;
        }
        write!(
            f,
            " {} = {:.6e}, limit {:.6e}. Likely cause: {}.",
            self.quantity,
            self.value,
            self.limit,
            self.kind.likely_cause()
        )
    }
}

impl std::error::Error for SimError {}

/// A failure seen inside a loop, before the step and time are attached
/// (they become a [`SimError`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Failure {
    /// What went wrong.
    pub kind: FailureKind,
    /// Element involved, if any.
    pub element: Option<usize>,
    /// Node involved, if any.
    pub node: Option<usize>,
    /// Name of the quantity.
    pub quantity: &'static str,
    /// Its value.
    pub value: f64,
    /// The limit it broke.
    pub limit: f64,
}
