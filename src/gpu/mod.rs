//! The GPU path: WGSL compute stages in shaders/ (one file per stage, named as its CPU twin in
//! src/cpu/) and the small host code that records their dispatches; `solver` runs whole steps.

pub mod buoyancy;
pub mod compare;
pub mod context;
pub mod control;
pub mod dispatch;
pub mod inject;
pub mod integrate;
pub mod outlet;
pub mod rates;
pub mod scan;
pub mod shader;
pub mod shift;
pub mod solver;
pub mod sort;
pub mod sponge;

pub use context::GpuContext;

/// Workgroup counts for `items` work items in groups of `size`, as a 2-D dispatch when more than
/// the per-dimension limit are needed (the shaders linearise with `linear_workgroup`).
pub fn dispatch_size(items: u32, size: u32, max_per_dimension: u32) -> (u32, u32) {
    let groups = items.div_ceil(size).max(1);
    if groups <= max_per_dimension { (groups, 1) } else { (max_per_dimension, groups.div_ceil(max_per_dimension)) }
}
