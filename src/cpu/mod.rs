//! The CPU reference solver: one module per stage (the GPU path mirrors each one), and the solver
//! that runs them in order for a scene's effects.

pub mod ambient;
pub mod bin;
pub mod buoyancy;
pub mod control;
pub mod correction;
pub mod domain;
pub mod eos;
pub mod gather;
pub mod grid;
pub mod inject;
pub mod integrate;
pub mod outlet;
pub mod particles;
pub mod rates;
pub mod scan;
pub mod scatter;
pub mod shift;
pub mod solver;
pub mod sponge;
pub mod terms;

pub use particles::{Particles, Rates};
pub use solver::Solver;
