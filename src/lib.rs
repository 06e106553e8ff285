//! plumesph: weakly compressible SPH for free shear flows (jets, plumes, stratified plumes), with a CPU
//! reference solver built from the same stages the GPU path runs.

pub mod analyse;
pub mod bench;
pub mod check;
pub mod cpu;
pub mod gpu;
pub mod init;
pub mod kernel;
pub mod output;
pub mod plan;
pub mod real;
pub mod run;
pub mod savings;
pub mod scene;
pub mod stage_clock;
pub mod stress;
pub mod sweep;
pub mod validate;
pub mod verify;
