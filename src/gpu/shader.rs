//! Composes a stage's WGSL: `//#include FILE` lines are replaced by the shared module of that name
//! from shaders/ (kernel functions, grid, dispatch helpers are written once and included, never
//! copied). The sources are compiled into the binary.

/// The module generated from `step::layout` (kinds, counters, REACH): the Rust definitions are the
/// only ones.
pub const LAYOUT: &str = "common/layout.wgsl";

/// The shader files, by their path under shaders/.
pub const SOURCES: &[(&str, &str)] = &[
    ("common/dispatch.wgsl", include_str!("../../shaders/common/dispatch.wgsl")),
    ("common/grid.wgsl", include_str!("../../shaders/common/grid.wgsl")),
    ("common/particle.wgsl", include_str!("../../shaders/common/particle.wgsl")),
    ("common/kernel.wgsl", include_str!("../../shaders/common/kernel.wgsl")),
    ("common/ambient.wgsl", include_str!("../../shaders/common/ambient.wgsl")),
    ("common/counters.wgsl", include_str!("../../shaders/common/counters.wgsl")),
    ("common/record.wgsl", include_str!("../../shaders/common/record.wgsl")),
    ("eos.wgsl", include_str!("../../shaders/eos.wgsl")),
    ("correction.wgsl", include_str!("../../shaders/correction.wgsl")),
    ("rates.wgsl", include_str!("../../shaders/rates.wgsl")),
    ("terms/continuity.wgsl", include_str!("../../shaders/terms/continuity.wgsl")),
    ("terms/pressure.wgsl", include_str!("../../shaders/terms/pressure.wgsl")),
    ("terms/artificial_viscosity.wgsl", include_str!("../../shaders/terms/artificial_viscosity.wgsl")),
    ("terms/morris.wgsl", include_str!("../../shaders/terms/morris.wgsl")),
    ("terms/viscosity.wgsl", include_str!("../../shaders/terms/viscosity.wgsl")),
    ("terms/density_diffusion.wgsl", include_str!("../../shaders/terms/density_diffusion.wgsl")),
    ("terms/shifting.wgsl", include_str!("../../shaders/terms/shifting.wgsl")),
    ("terms/scalar_diffusion.wgsl", include_str!("../../shaders/terms/scalar_diffusion.wgsl")),
    ("bin.wgsl", include_str!("../../shaders/bin.wgsl")),
    ("scan.wgsl", include_str!("../../shaders/scan.wgsl")),
    ("scatter.wgsl", include_str!("../../shaders/scatter.wgsl")),
    ("gather.wgsl", include_str!("../../shaders/gather.wgsl")),
    ("integrate.wgsl", include_str!("../../shaders/integrate.wgsl")),
    ("control.wgsl", include_str!("../../shaders/control.wgsl")),
    ("shift.wgsl", include_str!("../../shaders/shift.wgsl")),
    ("inject.wgsl", include_str!("../../shaders/inject.wgsl")),
    ("buoyancy.wgsl", include_str!("../../shaders/buoyancy.wgsl")),
    ("sponge.wgsl", include_str!("../../shaders/sponge.wgsl")),
    ("outlet.wgsl", include_str!("../../shaders/outlet.wgsl")),
    ("migrate.wgsl", include_str!("../../shaders/migrate.wgsl")),
    ("halo.wgsl", include_str!("../../shaders/halo.wgsl")),
    ("trim.wgsl", include_str!("../../shaders/trim.wgsl")),
];

/// The composed source of a stage; each module is included once.
pub fn compose(name: &str) -> String {
    let mut out = String::new();
    let mut included = Vec::new();
    append(name, &mut out, &mut included);
    out
}

fn append(name: &str, out: &mut String, included: &mut Vec<String>) {
    if included.iter().any(|n| n == name) {
        return;
    }
    included.push(name.to_string());
    if name == LAYOUT {
        out.push_str(&crate::step::layout::wgsl());
        return;
    }
    let embedded = SOURCES
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("shader module {name} is not in shader::SOURCES"))
        .1;
    // For shader development: PLUMESPH_SHADER_DIR names a directory whose files replace the embedded
    // ones of the same name, so a shader can be changed and timed without rebuilding the binary.
    // A file missing from the directory falls back to the embedded copy (a directory may hold only
    // the shaders being changed); a directory that does not exist is a typo, said once.
    let from_dir = std::env::var_os("PLUMESPH_SHADER_DIR").and_then(|dir| {
        let dir = std::path::Path::new(&dir);
        if !dir.is_dir() {
            static WARNED: std::sync::Once = std::sync::Once::new();
            WARNED.call_once(|| {
                eprintln!(
                    "warning: PLUMESPH_SHADER_DIR={} is not a directory; using the built-in shaders",
                    dir.display()
                )
            });
            return None;
        }
        std::fs::read_to_string(dir.join(name)).ok()
    });
    let source = from_dir.as_deref().unwrap_or(embedded);
    for line in source.lines() {
        match line.trim().strip_prefix("//#include ") {
            Some(module) => append(module.trim(), out, included),
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
}

pub fn module(device: &wgpu::Device, name: &str) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(compose(name).into()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_contracts_are_generated_not_copied() {
        // No shader file defines a kind, counter or REACH of its own: they come from step::layout,
        // so a change there reaches every shader.
        let names = crate::step::layout::wgsl_names();
        for (file, source) in SOURCES {
            for line in source.lines() {
                let defined = line.trim().strip_prefix("const ").and_then(|rest| rest.split(':').next());
                if let Some(name) = defined {
                    assert!(!names.contains(&name.trim()), "{file} defines {name}, which step::layout owns");
                }
            }
        }
        // Every stage that uses them gets them exactly once, with the Rust values.
        let layout = crate::step::layout::wgsl();
        for stage in ["inject.wgsl", "outlet.wgsl", "control.wgsl", "rates.wgsl", "bin.wgsl"] {
            let composed = compose(stage);
            assert_eq!(composed.matches(&layout).count(), 1, "{stage}");
        }
        assert!(layout.contains(&format!("const OUTLET: u32 = {}u;", crate::step::OUTLET)));
        assert!(layout.contains(&format!("const LIVE: u32 = {}u;", crate::step::layout::counter::LIVE)));
        assert!(layout.contains(&format!("const REACH: i32 = {};", crate::step::layout::REACH)));
    }
}
