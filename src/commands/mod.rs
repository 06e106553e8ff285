//! The commands built on the core: each is a library function the `plumesph` binary calls, so tests
//! drive them as a user would. `run` and `analyse` are core modules (every command runs or reads runs).

pub mod bench;
pub mod check;
pub mod report;
pub mod savings;
pub mod stress;
pub mod sweep;
pub mod validate;
pub mod verify;
