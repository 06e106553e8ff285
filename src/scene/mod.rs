//! Scenes: a TOML case file, checked completely before any work starts, resolved into a [`Case`].
//!
//! The parts, one job each:
//! - `spec`: the file's tables as serde reads them, before any check;
//! - `file`: reading a case file, parsing it into a [`Case`], and editing scene text (`override_key`,
//!   `remove_key`);
//! - `validate`: the checks, one file per section, in the order a scene's first error depends on;
//! - `case`: the resolved [`Case`] and the effects it simulates; `source`: the inflow [`Source`];
//! - `density`: sound speed and the hydrostatic profile; `time_step`: the stable step and the step
//!   limits; `sizing`: particle counts, capacity and cells (the stages a step runs and
//!   the memory they hold: `step::plan`, `step::resources`);
//! - `sound_mode`: the column's sound period and a note when snapshots alias it;
//! - `lattice`: lattice sites along an axis; `locate`: lines of keys in the text; `eddy`: nu_T from
//!   the entrainment coefficient; `error`: [`SceneError`] and [`Num`].

mod case;
mod density;
mod eddy;
mod error;
mod file;
pub mod lattice;
pub(crate) mod locate;
mod sizing;
mod sound_mode;
mod source;
pub mod spec;
mod time_step;
mod validate;

pub use case::{Buoyancy, Case, DensityDiffusion, Effects, Eos, GradientCorrection, Outlet, Sponge, Tracer};
pub use density::HydrostaticProfile;
pub use eddy::{
    CORE_DIAMETERS, EddyProfile, Similarity, eddy_viscosity, planar_plume_coefficient, planar_plume_similarity,
    potential_core_eddy_viscosity, round_plume_coefficient, round_plume_similarity, self_similar_eddy_viscosity,
    similarity,
};
pub use error::{Num, SceneError};
pub use file::{override_key, read_case_file, remove_key};
pub use source::Source;
pub use spec::{EddyProfileKind, EosKind, ProfileKind};
pub use time_step::{DtLimit, DtRule, MAX_CFL, MAX_DENSITY_DEVIATION, MAX_SNAPSHOTS, MAX_STEPS};
pub use validate::MAX_ENTRAINMENT;
