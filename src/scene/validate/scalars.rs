//! The transported scalars: `[effects.buoyancy]` and `[effects.tracer]`, whose diffusivities may follow
//! the viscosity through a Prandtl or Schmidt number.

use super::Validator;
use crate::scene::spec::EffectsSpec;
use crate::scene::{Buoyancy, Num, SceneError, Tracer};

impl Validator<'_> {
    /// A scalar's diffusivity under `key`: given, nu / `number_name` (Prandtl, Schmidt), or by default
    /// nu (number 1), 0 without viscosity.
    fn scalar_diffusivity(
        &self,
        viscosity: Option<f64>,
        key: &str,
        number: Option<f64>,
        number_name: &str,
        given: Option<f64>,
    ) -> Result<f64, SceneError> {
        match (number, given) {
            (Some(_), Some(_)) => Err(self
                .err(&format!("{key}.diffusivity"), format!("give either `{number_name}` or `diffusivity`, not both"))),
            (None, Some(k)) => {
                if !(k.is_finite() && k >= 0.0) {
                    return Err(
                        self.err(&format!("{key}.diffusivity"), format!("is {}; give a finite value >= 0", Num(k)))
                    );
                }
                Ok(k)
            }
            (Some(pr), None) => {
                self.positive(&format!("{key}.{number_name}"), pr)?;
                match viscosity {
                        Some(nu) => Ok(nu / pr),
                        None => Err(self.err(
                            &format!("{key}.{number_name}"),
                            "sets the diffusivity as nu / number, but the scene has no [effects.viscosity]; give `diffusivity` instead",
                        )),
                    }
            }
            // Default: the eddy viscosity's diffusivity (number 1), or none without viscosity.
            (None, None) => Ok(viscosity.unwrap_or(0.0)),
        }
    }

    pub(super) fn buoyancy(&self, e: &EffectsSpec, viscosity: Option<f64>) -> Result<Option<Buoyancy>, SceneError> {
        Ok(match &e.buoyancy {
            None => None,
            Some(b) => {
                let n = b.stratification;
                if !(n.is_finite() && n >= 0.0) {
                    return Err(self.err(
                        "effects.buoyancy.stratification",
                        format!("is {}; give the buoyancy frequency N >= 0 (0 for a uniform ambient)", Num(n)),
                    ));
                }
                let kappa =
                    self.scalar_diffusivity(viscosity, "effects.buoyancy", b.prandtl, "prandtl", b.diffusivity)?;
                Some(Buoyancy { stratification: n, diffusivity: kappa, follows_viscosity: b.diffusivity.is_none() })
            }
        })
    }

    pub(super) fn tracer(&self, e: &EffectsSpec, viscosity: Option<f64>) -> Result<Option<Tracer>, SceneError> {
        Ok(match &e.tracer {
            None => None,
            Some(t) => Some(Tracer {
                diffusivity: self.scalar_diffusivity(
                    viscosity,
                    "effects.tracer",
                    t.schmidt,
                    "schmidt",
                    t.diffusivity,
                )?,
                follows_viscosity: t.diffusivity.is_none(),
            }),
        })
    }
}
