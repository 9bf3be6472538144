//! The energy ledger: stored energies as functions of the state, dissipation
//! and external work accumulated as `w_n = dt f^n . v^n` (the central-difference
//! midpoint velocity), and the balance error that is the run's first witness
//! of stability.
//!
//! Central difference satisfies `m (v_{n+1/2} - v_{n-1/2}) = dt f_n`, so with the
//! kinetic energy read as `K_n = m v_{n-1/2} . v_{n+1/2} / 2` and the work summed
//! by the trapezoid rule in displacement, `W_{n+1} - W_n = (f_n + f_{n+1}) . dx / 2`,
//! `K_{n+1} - K_n = W_{n+1} - W_n` holds exactly for any force (Belytschko's
//! energy check), and for linear springs the trapezoid work equals the change of
//! their energy exactly. What remains of the balance error comes from
//! nonlinearity (contact onset, large rotation): small for a stable run, large
//! for an unstable one. Implementation: the step-n force's work is accumulated
//! as `dt f_n . (v_{n-1/2} + v_{n+1/2}) / 2`, and the reading at step n counts
//! only its first half, `dt f_n . v_{n-1/2} / 2`.
//!
//! Balance: `kinetic + strain + artificial + contact_elastic + gravity_potential
//! + friction + contact_damping + bulk_viscous - external_work - boundary_work`
//! stays equal to its first value; `gravity_potential` is minus the work done by
//! gravity since the start (equal to `m g h` changes when g is constant).

/// One reading of every ledger term, J (per metre of thickness when thickness is 1 m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Kinetic energy.
    pub kinetic: f64,
    /// Recoverable strain energy of the elements.
    pub strain: f64,
    /// Artificial (hourglass) energy of the quads.
    pub artificial: f64,
    /// Minus the work of gravity since the start.
    pub gravity_potential: f64,
    /// Elastic energy stored in the contact springs (normal and tangential).
    pub contact_elastic: f64,
    /// Energy dissipated by friction (slip, and springs released when contacts end).
    pub friction_dissipation: f64,
    /// Energy dissipated by the normal contact dashpots.
    pub contact_damping_dissipation: f64,
    /// Energy dissipated by bulk viscosity.
    pub bulk_viscous_dissipation: f64,
    /// Energy dissipated by the viscous hourglass control (artificial, like part of Abaqus's ALLAE).
    pub hourglass_dissipation: f64,
    /// Work of body loads (launch impulses) and of contact-penalty changes (`Simulation::set_penalty_scale`).
    pub external_work: f64,
    /// Work of moving obstacles and prescribed velocities.
    pub boundary_work: f64,
    /// Balance total minus its first value.
    pub balance_error: f64,
    /// `|balance_error|` over the largest magnitude any term has reached so far in the run.
    pub balance_relative: f64,
}

impl Energies {
    /// The balance total.
    pub fn total(&self) -> f64 {
        self.kinetic
            + self.strain
            + self.artificial
            + self.contact_elastic
            + self.gravity_potential
            + self.friction_dissipation
            + self.contact_damping_dissipation
            + self.bulk_viscous_dissipation
            + self.hourglass_dissipation
            - self.external_work
            - self.boundary_work
    }

    /// Largest magnitude among the terms.
    pub fn largest_term(&self) -> f64 {
        // Every term but the two balance fields at the end.
        self.to_array()[..11].iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// Names of the fields, in the order of [`Energies::to_array`].
    pub const NAMES: [&'static str; 13] = [
        "kinetic",
        "strain",
        "artificial",
        "gravity_potential",
        "contact_elastic",
        "friction_dissipation",
        "contact_damping_dissipation",
        "bulk_viscous_dissipation",
        "hourglass_dissipation",
        "external_work",
        "boundary_work",
        "balance_error",
        "balance_relative",
    ];

    /// The fields as an array, in the order of [`Energies::NAMES`].
    pub fn to_array(&self) -> [f64; 13] {
        [
            self.kinetic,
            self.strain,
            self.artificial,
            self.gravity_potential,
            self.contact_elastic,
            self.friction_dissipation,
            self.contact_damping_dissipation,
            self.bulk_viscous_dissipation,
            self.hourglass_dissipation,
            self.external_work,
            self.boundary_work,
            self.balance_error,
            self.balance_relative,
        ]
    }

    /// Inverse of [`Energies::to_array`].
    pub fn from_array(a: &[f64; 13]) -> Self {
        Self {
            kinetic: a[0],
            strain: a[1],
            artificial: a[2],
            gravity_potential: a[3],
            contact_elastic: a[4],
            friction_dissipation: a[5],
            contact_damping_dissipation: a[6],
            bulk_viscous_dissipation: a[7],
            hourglass_dissipation: a[8],
            external_work: a[9],
            boundary_work: a[10],
            balance_error: a[11],
            balance_relative: a[12],
        }
    }
}

/// A ledger entry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyRecord {
    /// Step number.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// The terms.
    pub energies: Energies,
}

/// Running accumulators of the path-dependent terms (part of a checkpoint).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Accumulators {
    /// Work of gravity, J.
    pub gravity_work: f64,
    /// Work of the friction forces on the relative tangential motion, J.
    pub friction: f64,
    /// Contact damping dissipation, J.
    pub contact_damping: f64,
    /// Bulk viscous dissipation, J.
    pub bulk_viscous: f64,
    /// Hourglass viscous dissipation, J.
    pub hourglass: f64,
    /// Work of body loads and of contact-penalty changes, J.
    pub external: f64,
    /// Work of obstacles and prescribed velocities, J.
    pub boundary: f64,
    /// Balance total at the first reading (NaN before it).
    pub initial_total: f64,
    /// Largest magnitude of any term so far (the energy scale of the run), J.
    pub scale: f64,
}

impl Accumulators {
    /// Fresh accumulators.
    pub fn new() -> Self {
        Self { initial_total: f64::NAN, scale: 0.0, ..Default::default() }
    }

    /// As a flat array (for checkpoints).
    pub fn to_array(&self) -> [f64; 9] {
        [
            self.gravity_work,
            self.friction,
            self.contact_damping,
            self.bulk_viscous,
            self.hourglass,
            self.external,
            self.boundary,
            self.initial_total,
            self.scale,
        ]
    }

    /// Inverse of [`Accumulators::to_array`].
    pub fn from_array(a: &[f64; 9]) -> Self {
        Self {
            gravity_work: a[0],
            friction: a[1],
            contact_damping: a[2],
            bulk_viscous: a[3],
            hourglass: a[4],
            external: a[5],
            boundary: a[6],
            initial_total: a[7],
            scale: a[8],
        }
    }

    /// Reads the ledger at a step whose forces do work `work[0]` with the old
    /// and `work[1]` with the new half-step velocities (see the module docs), then
    /// adds the step's full work. `spring_energy` is the energy the tangential
    /// springs hold now: friction work that is stored, not (yet) dissipated.
    pub fn reading(
        &mut self,
        work: &[Accumulators; 2],
        spring_energy: f64,
        kinetic: f64,
        strain: f64,
        artificial: f64,
        contact_elastic: f64,
    ) -> Energies {
        let (o, n) = (&work[0], &work[1]);
        let h = |acc: f64, old: f64| acc + 0.5 * old;
        // The dissipated part of the friction work is what the springs do not hold now
        // (a spring whose contact ends releases its energy to dissipation).
        let mut e = Energies {
            kinetic,
            strain,
            artificial,
            gravity_potential: -h(self.gravity_work, o.gravity_work),
            contact_elastic,
            friction_dissipation: h(self.friction, o.friction) - spring_energy,
            contact_damping_dissipation: h(self.contact_damping, o.contact_damping),
            bulk_viscous_dissipation: h(self.bulk_viscous, o.bulk_viscous),
            hourglass_dissipation: h(self.hourglass, o.hourglass),
            external_work: h(self.external, o.external),
            boundary_work: h(self.boundary, o.boundary),
            balance_error: 0.0,
            balance_relative: 0.0,
        };
        let full = |old: f64, new: f64| 0.5 * (old + new);
        self.gravity_work += full(o.gravity_work, n.gravity_work);
        self.friction += full(o.friction, n.friction);
        self.contact_damping += full(o.contact_damping, n.contact_damping);
        self.bulk_viscous += full(o.bulk_viscous, n.bulk_viscous);
        self.hourglass += full(o.hourglass, n.hourglass);
        self.external += full(o.external, n.external);
        self.boundary += full(o.boundary, n.boundary);
        let total = e.total();
        if self.initial_total.is_nan() {
            self.initial_total = total;
        }
        e.balance_error = total - self.initial_total;
        self.scale = self.scale.max(e.largest_term());
        e.balance_relative = if self.scale > 0.0 { e.balance_error.abs() / self.scale } else { 0.0 };
        e
    }
}
