//! `[initial]`: the profile the fluid starts from.

use super::Validator;
use crate::scene::spec::{DomainSpec, InitialSpec, ProfileKind};
use crate::scene::{Num, SceneError};

impl Validator<'_> {
    /// The profile against the domain, c0, and what holds a hydrostatic column up.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn initial(
        &self,
        init: &InitialSpec,
        dom: &DomainSpec,
        d: usize,
        c0: f64,
        has_pressure: bool,
        body_force: Option<&[f64]>,
        base_layers: usize,
    ) -> Result<(), SceneError> {
        match init.profile {
            ProfileKind::Rest => {
                if init.velocity != 0.0 {
                    return Err(self.err("initial.velocity", "is set, but the `rest` profile has no velocity; remove it or choose profile = \"taylor_green\""));
                }
            }
            ProfileKind::TaylorGreen => {
                if d != 2 || !dom.periodic.iter().all(|&p| p) {
                    return Err(self.err("initial.profile", "taylor_green needs a 2-D scene periodic on both axes"));
                }
                if ((dom.max[0] - dom.min[0]) - (dom.max[1] - dom.min[1])).abs() > 1e-12 {
                    return Err(self.err("initial.profile", "taylor_green needs a square domain"));
                }
                self.positive("initial.velocity", init.velocity)?;
                if init.velocity > 0.3 * c0 {
                    return Err(self.err(
                        "initial.velocity",
                        format!("is {}, Mach {:.3} against c0 = {}; weakly compressible SPH needs velocity <= 0.3 c0 (raise the sound speed)", Num(init.velocity), Num(init.velocity / c0), Num(c0)),
                    ));
                }
            }
            ProfileKind::Hydrostatic => {
                if !has_pressure {
                    return Err(self.err(
                        "initial.profile",
                        "is \"hydrostatic\", but the scene has no [effects.pressure] to hold the column up: add it (equation_of_state = \"tait\")",
                    ));
                }
                let down = body_force.map(|g| g[d - 1]).unwrap_or(0.0);
                if !(down < 0.0) || base_layers == 0 {
                    return Err(self.err(
                        "initial.profile",
                        "hydrostatic needs [base] and [effects.body_force] with a downward vertical component",
                    ));
                }
            }
        }
        if !init.velocity.is_finite() {
            return Err(self.err("initial.velocity", "must be finite"));
        }
        Ok(())
    }
}
