//! `[fluid]`: the reference density and the sound speed c0.

use super::Validator;
use crate::scene::spec::FluidSpec;
use crate::scene::{Num, SceneError};

impl Validator<'_> {
    /// The density's range, and c0, which it returns.
    pub(super) fn fluid(&self, fl: &FluidSpec) -> Result<f64, SceneError> {
        self.positive("fluid.density", fl.density)?;
        // The GPU and --precision f32 hold masses (rho0 dx^D) and pressures (rho0 c0^2) in f32, whose
        // normal range is 1e-38..3e38; this range leaves room for both in any unit system.
        if !(1e-12..=1e12).contains(&fl.density) {
            return Err(self.err(
                "fluid.density",
                format!(
                    "is {:e}; give a value in 1e-12..1e12 (masses and pressures built from it must fit in f32)",
                    fl.density
                ),
            ));
        }
        let c0 = self.sound_speed(fl)?;
        if !(fl.density * c0 * c0 <= 1e30) {
            return Err(self.err(
                "fluid",
                format!(
                    "the pressure scale rho0 c0^2 (density {:e}, sound speed {c0:e}) is above 1e30, too near f32's limit (3e38) for the pressure terms; give smaller values",
                    fl.density
                ),
            ));
        }
        Ok(c0)
    }

    /// c0: given, or velocity_scale / mach.
    fn sound_speed(&self, fl: &FluidSpec) -> Result<f64, SceneError> {
        Ok(match (fl.sound_speed, fl.mach) {
            (Some(c), None) => {
                self.positive("fluid.sound_speed", c)?;
                if fl.velocity_scale.is_some() {
                    return Err(self.err(
                        "fluid.velocity_scale",
                        "is used only with `mach`; remove it or give `mach` instead of `sound_speed`",
                    ));
                }
                c
            }
            (None, Some(m)) => {
                if !(m.is_finite() && m > 0.0 && m <= 0.3) {
                    return Err(self.err(
                        "fluid.mach",
                        format!("is {}; weakly compressible SPH needs a low Mach number, 0 < mach <= 0.3 (density varies as mach^2; 0.1 is usual)", Num(m)),
                    ));
                }
                let Some(u) = fl.velocity_scale else {
                    return Err(self.err(
                        "fluid.mach",
                        "needs `velocity_scale` (the flow's largest speed), from which c0 = velocity_scale / mach",
                    ));
                };
                self.positive("fluid.velocity_scale", u)?;
                u / m
            }
            (Some(_), Some(_)) => {
                return Err(
                    self.err("fluid.mach", "give either `sound_speed` or `mach` (with `velocity_scale`), not both")
                );
            }
            (None, None) => {
                return Err(self.err("fluid", "needs `sound_speed`, or `mach` with `velocity_scale`"));
            }
        })
    }
}
