//! The integration tests, one module per subject, built as one test binary: every test binary links
//! wgpu and HDF5, so one binary instead of twenty-one builds several times faster.

mod analyse;
mod architecture;
mod bad_input;
mod bench;
mod blow_up;
mod cli;
mod common;
mod conservation;
mod density_diffusion;
mod free_shear;
mod gpu_free_shear;
mod gpu_run;
mod gpu_stages;
mod hydrostatic;
mod kernel;
mod output;
mod plan;
mod ranks;
mod restart;
mod stages;
mod stress;
mod sweep;
mod taylor_green;
