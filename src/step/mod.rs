//! The backend-neutral step: what a step runs for a scene ([`plan`]), the contracts both backends
//! share ([`layout`]), the guard that checks every step ([`guard`]), the stage clock ([`clock`]) and
//! the time loop's landing rule ([`advance`]). The CPU solver (`cpu`) and the GPU solver (`gpu`) run the
//! same plan; nothing here knows either.

pub mod advance;
pub mod clock;
pub mod guard;
pub mod layout;
pub mod plan;
pub mod resources;
pub mod slabs;
pub mod state;
pub mod terms;

pub use advance::{StepDone, Stepper, advance_to, end_slack, reached, step_towards};
pub use clock::StageClock;
pub use guard::{BlowUp, MAX_DENSITY_DEVIATION, escape_cause};
pub use layout::{FIXED, FLUID, FREE_SLOT, INFLOW, OUTLET, Scalars};
pub use plan::{Plan, Stage};
