//! plumesph: weakly compressible SPH for free shear flows (jets, plumes, stratified plumes), with a CPU
//! reference solver built from the same stages the GPU path runs.

pub mod analyse;
pub mod commands;
pub mod cpu;
pub mod gpu;
pub mod init;
pub mod kernel;
pub mod memory;
pub mod output;
pub mod ranks;
pub mod real;
pub mod run;
pub mod scene;
pub mod step;
