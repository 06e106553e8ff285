//! The ambient at rest, as the scene's initial profile gives it: the density the inflow buffer
//! (`inject`) and the outlet's buffer (`outlet`) carry, and the initial particles start from.

use super::eos::EquationOfState;
use crate::scene::{Case, ProfileKind};

/// The density of the ambient at rest at height z, as the initial profile gives it: the hydrostatic
/// density of the reference gravity below the top of the fill (profile `hydrostatic`), else the density
/// of the background pressure. The source's inflow buffer carries it (`cpu::inject`), so that the jet
/// leaves the base at the ambient's pressure.
#[derive(Clone, Debug)]
pub struct AmbientDensity {
    eos: Option<EquationOfState<f64>>,
    rho0: f64,
    /// The background pressure of the equation of state (the initial profiles add to it).
    pub background: f64,
    /// rho0 g for the hydrostatic profile, 0 otherwise.
    rho0_g: f64,
    surface: f64,
    power_law: [f64; 3],
}

impl AmbientDensity {
    pub fn new(case: &Case) -> Self {
        let v = case.vertical();
        let g = case.effects.body_force.as_ref().map_or(0.0, |b| -b[v]);
        let rho0_g = if case.profile == ProfileKind::Hydrostatic { case.rho0 * g } else { 0.0 };
        // The same profile as density diffusion's reference (Case::hydrostatic_profile), or uniform.
        let hp = case.hydrostatic_profile();
        let power_law = [if rho0_g != 0.0 { hp.k } else { 0.0 }, hp.surface, hp.exponent];
        AmbientDensity {
            power_law,
            eos: case.effects.pressure.as_ref().map(|p| EquationOfState::<f64>::new(p, case.rho0, case.c0)),
            rho0: case.rho0,
            background: case.effects.pressure.as_ref().map_or(0.0, |p| p.background_pressure),
            rho0_g,
            surface: case.fill_hi[v],
        }
    }

    /// The same density as rho0 (1 + k (surface - z))^e: (k, surface, e), the form the GPU's `inject`
    /// evaluates in f32 (shaders/inject.wgsl); k = 0 without the hydrostatic initial profile.
    pub fn power_law(&self) -> [f64; 3] {
        self.power_law
    }

    /// The density at which the equation of state gives pressure p.
    pub fn of_pressure(&self, p: f64) -> f64 {
        self.eos.as_ref().map_or(self.rho0, |e| e.density(p))
    }

    /// The ambient's density at height z.
    pub fn at(&self, z: f64) -> f64 {
        self.of_pressure(self.background + self.rho0_g * (self.surface - z))
    }
}
