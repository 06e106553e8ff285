//! Densities that follow from the equation of state: the sound speed, the hydrostatic profile of the
//! body force, and the largest density of the initial state.

use super::lattice::site;
use super::{Case, Eos, EosKind, ProfileKind};

/// rho_H(z) = rho0 (1 + k (surface - z))^exponent: Tait k = rho0 g / B, exponent 1/gamma; linear
/// k = g / c0^2, exponent 1; k = 0 (rho0 everywhere) without a vertical body force or pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HydrostaticProfile {
    pub rho0: f64,
    pub k: f64,
    pub surface: f64,
    pub exponent: f64,
}

impl HydrostaticProfile {
    pub fn density(&self, z: f64) -> f64 {
        self.rho0 * (1.0 + self.k * (self.surface - z)).max(0.0).powf(self.exponent)
    }
}

impl Case {
    /// Sound speed at density rho: c0 for the linear equation of state, c0 (rho/rho0)^((gamma-1)/2) for
    /// Tait (c^2 = dp/drho).
    pub fn sound_speed(&self, rho: f64) -> f64 {
        match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                self.c0 * (rho / self.rho0).max(0.0).powf(0.5 * (gamma - 1.0))
            }
            _ => self.c0,
        }
    }

    /// The hydrostatic density profile of the body force, rho_H(z) (the `hydrostatic` initial profile,
    /// src/init.rs): the equation of state's density at the pressure p_b + rho0 g (surface - z), with
    /// the surface at the top of the fill and g the downward vertical body force.
    pub fn hydrostatic_profile(&self) -> HydrostaticProfile {
        let v = self.vertical();
        let g = self.effects.body_force.as_ref().map_or(0.0, |b| -b[v]);
        let (k, exponent) = match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                (self.rho0 * g / (self.rho0 * self.c0 * self.c0 / gamma), 1.0 / gamma)
            }
            Some(Eos { kind: EosKind::Linear, .. }) => (g / (self.c0 * self.c0), 1.0),
            None => (0.0, 1.0),
        };
        HydrostaticProfile { rho0: self.rho0, k, surface: self.fill_hi[v], exponent }
    }

    /// The density at which the equation of state gives p_b + dp (rho0 without pressure).
    pub fn density_at_excess(&self, dp: f64) -> f64 {
        match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                self.rho0 * (1.0 + dp * gamma / (self.rho0 * self.c0 * self.c0)).max(0.0).powf(1.0 / gamma)
            }
            Some(Eos { kind: EosKind::Linear, .. }) => self.rho0 + dp / (self.c0 * self.c0),
            None => self.rho0,
        }
    }

    /// The largest density of the initial state, where the run's first acoustic limit takes the sound
    /// speed: the hydrostatic profile's at the lowest base layer, the Taylor-Green pressure maximum
    /// rho0 U^2 / 2, or the rest density.
    pub fn initial_max_density(&self) -> f64 {
        match self.profile {
            ProfileKind::Hydrostatic => {
                let v = self.vertical();
                let lowest = if self.base_layers > 0 { site(self.grid_lo()[v], 0, self.dx) } else { self.fill_lo[v] };
                self.hydrostatic_profile().density(lowest)
            }
            ProfileKind::TaylorGreen => self.density_at_excess(0.5 * self.rho0 * self.profile_velocity.powi(2)),
            ProfileKind::Rest => self.rho0,
        }
    }

    /// The density that density diffusion leaves alone: rho_H of the body force with the hydrostatic
    /// correction, the uniform rest density rho0 without it.
    pub fn diffusion_reference(&self) -> HydrostaticProfile {
        let hp = self.hydrostatic_profile();
        match &self.effects.density_diffusion {
            Some(d) if d.hydrostatic => hp,
            _ => HydrostaticProfile { k: 0.0, ..hp },
        }
    }
}
