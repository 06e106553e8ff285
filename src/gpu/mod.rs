//! The GPU path: WGSL compute stages in shaders/ (one file per stage, named as its CPU twin in
//! src/cpu/) and the small host code that records their dispatches; `solver` runs whole steps.

pub mod bin;
pub mod buoyancy;
pub mod compare;
pub mod context;
pub mod control;
pub mod correction;
pub mod dispatch;
pub mod domain;
pub mod eos;
pub mod gather;
pub mod grid;
pub mod inject;
pub mod integrate;
pub mod outlet;
pub mod rates;
pub mod rebalance;
pub mod scan;
pub mod scatter;
pub mod shader;
pub mod shift;
pub mod solver;
pub mod sponge;

pub use context::GpuContext;

/// Workgroup counts for `items` work items in groups of `size`, as a 2-D dispatch when more than
/// the per-dimension limit are needed (the shaders linearise with `linear_workgroup`).
pub fn dispatch_size(items: u32, size: u32, max_per_dimension: u32) -> (u32, u32) {
    let groups = items.div_ceil(size).max(1);
    if groups <= max_per_dimension { (groups, 1) } else { (max_per_dimension, groups.div_ceil(max_per_dimension)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Size of a WGSL struct of a composed stage, as naga lays it out for a uniform.
    fn wgsl_size(stage: &str, name: &str) -> u64 {
        let module = naga::front::wgsl::parse_str(&shader::compose(stage)).unwrap_or_else(|e| panic!("{stage}: {e}"));
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let (handle, _) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{stage} has no struct {name}"));
        layouter[handle].size as u64
    }

    fn rust_size<U: encase::ShaderType>() -> u64 {
        U::min_size().get()
    }

    #[test]
    fn every_uniform_has_the_layout_its_shader_declares() {
        // The host packs each stage's parameters into vec4s (encase); the shader declares the same
        // struct by hand. A field added on one side only shifts every field after it.
        let pairs = [
            ("integrate.wgsl", "StepParams", rust_size::<integrate::StepUniform>()),
            ("bin.wgsl", "Grid", rust_size::<grid::GridUniform>()),
            ("eos.wgsl", "EosParams", rust_size::<eos::EosUniform>()),
            ("rates.wgsl", "RatesParams", rust_size::<rates::RatesUniform>()),
            ("control.wgsl", "ControlParams", rust_size::<control::ControlUniform>()),
            ("inject.wgsl", "InjectParams", rust_size::<inject::InjectUniform>()),
            ("outlet.wgsl", "OutletParams", rust_size::<outlet::OutletUniform>()),
            ("shift.wgsl", "ShiftParams", rust_size::<shift::ShiftUniform>()),
            ("buoyancy.wgsl", "BuoyancyParams", rust_size::<buoyancy::BuoyancyUniform>()),
            ("sponge.wgsl", "SpongeParams", rust_size::<sponge::SpongeUniform>()),
        ];
        for (stage, name, rust) in pairs {
            assert_eq!(wgsl_size(stage, name), rust, "{stage}: struct {name} against its Rust uniform");
        }
    }
}
