//! The terms of the fused neighbour pass (stage `rates`), as PySPH composes a scheme from named
//! equations: each term is one piece per backend (its CPU twin in `src/cpu/terms/`, its WGSL function
//! in `shaders/terms/`, both of the same name) that the pass composes from the scene's effects at no
//! run-time cost (const generics on the CPU, override constants on the GPU). This list is the one
//! place that says which terms a scene's pass holds: `check --plan` describes it, the GPU's override
//! constants and the CPU's monomorphised variant are read from it.
//!
//! Adding a term: a variant here (its name, effect, override constant and description), its CPU twin
//! (a `PairTerm` in `src/cpu/terms/`, a slot in `cpu::terms::Composed`), and its WGSL function in
//! `shaders/terms/` called from `shaders/rates.wgsl`.

use crate::kernel::KernelKind;
use crate::scene::Case;

/// One term of the rates pass, in the order `check --plan` lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Term {
    /// The density rate of the continuity equation: always on (density is not summed).
    Continuity,
    Pressure,
    ArtificialViscosity,
    /// Laminar or eddy viscosity, with its height profile when the scene sets one.
    Viscosity,
    DensityDiffusion,
    /// The gradients particle shifting needs (concentration, density, velocity).
    ShiftingGradients,
    /// Diffusion of the transported scalars (buoyancy, tracer).
    ScalarDiffusion,
}

impl Term {
    pub const ALL: [Term; 7] = [
        Term::Continuity,
        Term::Pressure,
        Term::ArtificialViscosity,
        Term::Viscosity,
        Term::DensityDiffusion,
        Term::ShiftingGradients,
        Term::ScalarDiffusion,
    ];

    /// The name of both twins: the module under src/cpu/terms/ and the file under shaders/terms/.
    pub const fn name(self) -> &'static str {
        match self {
            Term::Continuity => "continuity",
            Term::Pressure => "pressure",
            Term::ArtificialViscosity => "artificial_viscosity",
            Term::Viscosity => "viscosity",
            Term::DensityDiffusion => "density_diffusion",
            Term::ShiftingGradients => "shifting",
            Term::ScalarDiffusion => "scalar_diffusion",
        }
    }

    /// Whether the scene's effects call for this term.
    pub fn is_on(self, case: &Case) -> bool {
        let e = &case.effects;
        match self {
            Term::Continuity => true,
            Term::Pressure => e.pressure.is_some(),
            Term::ArtificialViscosity => e.artificial_viscosity.is_some(),
            Term::Viscosity => e.viscosity.is_some(),
            Term::DensityDiffusion => e.density_diffusion.is_some(),
            Term::ShiftingGradients => e.particle_shifting.is_some(),
            Term::ScalarDiffusion => case.scalar_count() > 0,
        }
    }

    /// The override constant that switches the term in shaders/rates.wgsl (none: always on) and its
    /// value for this scene (the scalar count for scalar diffusion, else 0 or 1).
    pub fn shader_constant(self, case: &Case) -> Option<(&'static str, f64)> {
        let flag = |on: bool| if on { 1.0 } else { 0.0 };
        let name = match self {
            Term::Continuity => return None,
            Term::ScalarDiffusion => return Some(("SCALARS", case.scalar_count() as f64)),
            Term::Pressure => "PRESSURE",
            Term::ArtificialViscosity => "ARTIFICIAL_VISCOSITY",
            Term::Viscosity => "VISCOSITY",
            Term::DensityDiffusion => "DENSITY_DIFFUSION",
            Term::ShiftingGradients => "SHIFTING",
        };
        Some((name, flag(self.is_on(case))))
    }

    /// The term's parameter in the CPU pass's monomorphised variant (`check --plan`).
    fn cpu_parameter(self, case: &Case) -> Option<String> {
        let label = match self {
            Term::Continuity => return None,
            Term::ScalarDiffusion => return Some(format!("SCALARS={}", case.scalar_count())),
            Term::Pressure => "PRESSURE",
            Term::ArtificialViscosity => "AV",
            Term::Viscosity => "VISC",
            Term::DensityDiffusion => "DDIFF",
            Term::ShiftingGradients => "SHIFT",
        };
        Some(format!("{label}={}", self.is_on(case)))
    }

    /// What the term adds for this scene, as `check --plan` lists it (scalar diffusion: one per scalar).
    pub fn describe(self, case: &Case) -> Vec<String> {
        let e = &case.effects;
        match self {
            Term::Continuity => vec!["continuity".into()],
            Term::Pressure => match e.gradient_correction {
                Some(g) if g.continuity => vec!["pressure (kernel gradient corrected, as continuity's)".into()],
                Some(_) => vec!["pressure (kernel gradient corrected)".into()],
                None => vec!["pressure".into()],
            },
            Term::ArtificialViscosity => vec!["artificial viscosity".into()],
            Term::Viscosity if e.gradient_correction.is_some_and(|g| g.laplacian) => {
                vec!["viscosity (normalised Laplacian)".into()]
            }
            Term::Viscosity => vec!["viscosity".into()],
            Term::DensityDiffusion => match &e.density_diffusion {
                Some(dd) if dd.hydrostatic => vec!["density diffusion (delta-SPH, hydrostatic correction)".into()],
                _ => vec!["density diffusion (delta-SPH)".into()],
            },
            Term::ShiftingGradients => vec!["shifting gradients".into()],
            Term::ScalarDiffusion => {
                let normalised =
                    if e.gradient_correction.is_some_and(|g| g.laplacian) { " (normalised Laplacian)" } else { "" };
                scalar_names(case).iter().map(|name| format!("{name} diffusion{normalised}")).collect()
            }
        }
    }
}

/// The terms the scene's pass holds, in `Term::ALL`'s order.
pub fn of(case: &Case) -> Vec<Term> {
    Term::ALL.into_iter().filter(|t| t.is_on(case)).collect()
}

/// The pass's terms as `check --plan` lists them.
pub fn describe(case: &Case) -> String {
    of(case).iter().flat_map(|t| t.describe(case)).collect::<Vec<_>>().join(", ")
}

/// The override constants that specialise shaders/rates.wgsl to the scene: one per switchable term,
/// then those that are not terms (the kernel, the eddy profile of the viscosity term, and the
/// gradient correction's three: of the pressure term, of the continuity term, Morris's operator
/// normalised).
pub fn rates_constants(case: &Case) -> Vec<(&'static str, f64)> {
    let mut constants: Vec<_> = Term::ALL.iter().filter_map(|t| t.shader_constant(case)).collect();
    constants.push(kernel_constant(case));
    constants.push(("EDDY", if case.effects.eddy_profile.is_some() { 1.0 } else { 0.0 }));
    let correction = case.effects.gradient_correction;
    constants.push(("CORRECTION", if correction.is_some() { 1.0 } else { 0.0 }));
    constants.push(("CORRECT_CONTINUITY", if correction.is_some_and(|g| g.continuity) { 1.0 } else { 0.0 }));
    constants.push(("NORMALISED", if correction.is_some_and(|g| g.laplacian) { 1.0 } else { 0.0 }));
    constants
}

/// The override constant that picks the kernel's shape in shaders/common/kernel.wgsl.
pub fn kernel_constant(case: &Case) -> (&'static str, f64) {
    ("KERNEL", if case.kernel == KernelKind::WendlandC2 { 0.0 } else { 1.0 })
}

/// The CPU rates pass's monomorphised variant (src/cpu/rates.rs), as `check --plan` prints it.
pub fn cpu_variant(case: &Case) -> String {
    let mut parameters = vec![case.kernel.name().to_string()];
    parameters.extend(Term::ALL.iter().filter_map(|t| t.cpu_parameter(case)));
    format!("rates::<{}>", parameters.join(", "))
}

/// The transported scalars' names, in record order (`step::Scalars`: buoyancy first).
pub fn scalar_names(case: &Case) -> Vec<&'static str> {
    let e = &case.effects;
    [(e.buoyancy.is_some(), "buoyancy"), (e.tracer.is_some(), "tracer")]
        .into_iter()
        .filter(|(on, _)| *on)
        .map(|(_, name)| name)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_term_has_a_twin_of_its_name_in_each_backend() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for t in Term::ALL {
            let cpu = root.join("src/cpu/terms").join(format!("{}.rs", t.name()));
            let wgsl = root.join("shaders/terms").join(format!("{}.wgsl", t.name()));
            assert!(cpu.is_file(), "{t:?}: no CPU twin {}", cpu.display());
            assert!(wgsl.is_file(), "{t:?}: no WGSL twin {}", wgsl.display());
            // The shader pass calls the term's function, named as the term.
            let rates = std::fs::read_to_string(root.join("shaders/rates.wgsl")).unwrap();
            assert!(rates.contains(&format!("//#include terms/{}.wgsl", t.name())), "{t:?}: not included");
            assert!(rates.contains(&format!("{}(", t.name())), "{t:?}: not called in rates.wgsl");
        }
    }
}
