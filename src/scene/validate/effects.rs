//! The effects' first tables, in the order they are checked: `[effects.pressure]`,
//! `[effects.artificial_viscosity]`, `[effects.body_force]`, `[effects.particle_shifting]`,
//! `[effects.density_diffusion]` and `[effects.gradient_correction]`.

use super::Validator;
use crate::scene::spec::{self, EffectsSpec, EosKind, FluidSpec};
use crate::scene::{DensityDiffusion, Eos, GradientCorrection, Num, SceneError};

impl Validator<'_> {
    pub(super) fn pressure(&self, e: &EffectsSpec, fl: &FluidSpec, c0: f64) -> Result<Option<Eos>, SceneError> {
        Ok(match &e.pressure {
            None => None,
            Some(ps) => {
                if ps.equation_of_state == EosKind::Linear && ps.gamma.is_some() {
                    return Err(self.err(
                        "effects.pressure.gamma",
                        "is the Tait equation's exponent, but equation_of_state is \"linear\": remove gamma or set equation_of_state = \"tait\"",
                    ));
                }
                let gamma = ps.gamma.unwrap_or(spec::DEFAULT_GAMMA);
                if !(gamma.is_finite() && (1.0..=10.0).contains(&gamma)) {
                    return Err(self.err(
                        "effects.pressure.gamma",
                        format!("is {}; give 1 to 10 (7 for water-like Tait)", Num(gamma)),
                    ));
                }
                if !(ps.background_pressure.is_finite() && ps.background_pressure >= 0.0) {
                    return Err(self.err(
                        "effects.pressure.background_pressure",
                        format!("is {}; give a finite value >= 0", Num(ps.background_pressure)),
                    ));
                }
                // A background pressure only offsets p, but rounding in p/rho^2 grows with it: beyond the
                // stiffness rho0 c0^2 the pressure gradient drowns in the offset's round-off.
                if ps.background_pressure > fl.density * c0 * c0 {
                    return Err(self.err(
                        "effects.pressure.background_pressure",
                        format!(
                            "is {}, more than the stiffness rho0 c0^2 = {:.4e}; a few per cent of it is usual (it only counters tensile instability)",
                            Num(ps.background_pressure),
                            fl.density * c0 * c0
                        ),
                    ));
                }
                Some(Eos { kind: ps.equation_of_state, gamma, background_pressure: ps.background_pressure })
            }
        })
    }

    pub(super) fn artificial_viscosity(&self, e: &EffectsSpec) -> Result<Option<(f64, f64)>, SceneError> {
        Ok(match &e.artificial_viscosity {
            None => None,
            Some(av) => {
                for (key, v) in [("alpha", av.alpha), ("beta", av.beta)] {
                    if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                        return Err(self.err(
                            &format!("effects.artificial_viscosity.{key}"),
                            format!("is {}; give 0 to 10", Num(v)),
                        ));
                    }
                }
                Some((av.alpha, av.beta))
            }
        })
    }

    pub(super) fn body_force(&self, e: &EffectsSpec, d: usize) -> Result<Option<Vec<f64>>, SceneError> {
        Ok(match &e.body_force {
            None => None,
            Some(b) => {
                self.vector("effects.body_force.acceleration", &b.acceleration, d)?;
                if !b.acceleration.iter().map(|x| x * x).sum::<f64>().is_finite() {
                    return Err(
                        self.err("effects.body_force.acceleration", "its magnitude overflows; give smaller components")
                    );
                }
                Some(b.acceleration.clone())
            }
        })
    }

    pub(super) fn particle_shifting(&self, e: &EffectsSpec) -> Result<Option<f64>, SceneError> {
        Ok(match &e.particle_shifting {
            None => None,
            Some(sh) => {
                if !(sh.coefficient.is_finite() && sh.coefficient > 0.0 && sh.coefficient <= 10.0) {
                    return Err(self.err(
                        "effects.particle_shifting.coefficient",
                        format!("is {}; give 0 < A <= 10 (Lind et al. 2012 use 2)", Num(sh.coefficient)),
                    ));
                }
                Some(sh.coefficient)
            }
        })
    }

    pub(super) fn density_diffusion(
        &self,
        e: &EffectsSpec,
        pressure: Option<&Eos>,
    ) -> Result<Option<DensityDiffusion>, SceneError> {
        Ok(match &e.density_diffusion {
            None => None,
            Some(dd) => {
                if !(dd.delta.is_finite() && dd.delta > 0.0 && dd.delta <= 1.0) {
                    return Err(self.err(
                        "effects.density_diffusion.delta",
                        format!("is {}; give 0 < delta <= 1 (0.1 is usual: Molteni & Colagrossi 2009)", Num(dd.delta)),
                    ));
                }
                if pressure.is_none() {
                    return Err(self.err(
                        "effects.density_diffusion",
                        "diffuses the density, which acts on the flow only through the pressure: add [effects.pressure] or remove it",
                    ));
                }
                Some(DensityDiffusion { delta: dd.delta, hydrostatic: dd.hydrostatic })
            }
        })
    }

    pub(super) fn gradient_correction(
        &self,
        e: &EffectsSpec,
        pressure: Option<&Eos>,
    ) -> Result<Option<GradientCorrection>, SceneError> {
        if e.gradient_correction.is_some() && pressure.is_none() {
            return Err(self.err(
                "effects.gradient_correction",
                "corrects the pressure term's kernel gradient, and the scene has no pressure: add [effects.pressure] or remove it",
            ));
        }
        Ok(e.gradient_correction
            .as_ref()
            .map(|g| GradientCorrection { continuity: g.continuity, laplacian: g.laplacian }))
    }
}
