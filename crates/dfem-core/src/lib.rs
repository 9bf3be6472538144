//! # dfem-core
//!
//! The engine of dfem, a discrete finite element simulator of impacts into
//! beds of angular grains, in 2D plane strain. Every grain is one
//! constant-strain triangle ([`element::tri3`]; St. Venant–Kirchhoff by default,
//! or corotational, both exact under rigid rotation); the projectile is a disk of
//! one-point quads with hourglass control ([`element::quad4`]); elements of
//! different bodies meet through polygon contact with a penalty spring, a
//! restitution-matched dashpot and Coulomb friction with a tangential spring
//! ([`contact`]); rigid obstacles ([`obstacle`]) form the bin and moving
//! plates; loads ([`load`]) include a gravity schedule; an explicit central
//! difference integrator with an automatic stable increment ([`time_step`])
//! advances it all ([`solver`]) while an energy ledger ([`energy`]) checks the
//! balance. Failures stop the run with a named error ([`error`]).
//!
//! Units are SI; y is up; forces and masses are per the out-of-plane thickness.
//!
//! ```
//! use dfem_core::prelude::*;
//! // One grain resting on a floor.
//! let desc = ModelDesc {
//!     nodes: vec![Vec2::new(0.0, 0.0), Vec2::new(3e-3, 0.0), Vec2::new(0.0, 3e-3)],
//!     triangles: vec![[0, 1, 2]],
//!     triangle_body: vec![0],
//!     bodies: vec![BodyDesc { material: 0, rigid: false, contact: true }],
//!     materials: vec![Material { density: 2600.0, youngs_modulus: 7e9, poisson_ratio: 0.2 }],
//!     ..Default::default()
//! };
//! let config = Config::default();
//! let model = Model::new(&desc, &config).unwrap();
//! let mut sim = Simulation::new(model, config).unwrap();
//! sim.add_obstacle(Obstacle::half_plane("floor", Vec2::zeros(), Vec2::new(0.0, 1.0)).unwrap()).unwrap();
//! sim.step(100).unwrap();
//! assert!(sim.energies().balance_relative < 1e-3);
//! ```

#![warn(missing_docs)]

pub mod config;
pub mod contact;
pub mod element;
pub mod energy;
pub mod error;
pub mod load;
pub mod material;
pub mod mesh;
pub mod math;
pub mod model;
pub mod obstacle;
pub mod resources;
pub mod rigid;
pub mod solver;
pub mod state;
pub mod time_step;

/// The names most programs need.
pub mod prelude {
    pub use crate::config::{Config, Effects, NarrowPhase};
    pub use crate::element::ElementLaw;
    pub use crate::energy::{Energies, EnergyRecord};
    pub use crate::error::{FailureKind, InputError, SimError};
    pub use crate::load::{BodyLoad, NodeConstraint, Schedule, paper_shake_schedule};
    pub use crate::material::{Interaction, Material};
    pub use crate::math::Vec2;
    pub use crate::model::{BodyDesc, Model, ModelDesc};
    pub use crate::obstacle::Obstacle;
    pub use crate::solver::{Simulation, Stats};
}
