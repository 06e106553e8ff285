//! The diffusion operator of Morris, Fox & Zhu (1997, eq. 8) that the `viscosity` and
//! `scalar_diffusion` terms share: per unit diffusivity and mass of the other particle,
//! (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2), and the pair factor of a height-dependent
//! eddy viscosity nu(z) = nu0 phi(z) (`effects.viscosity.profile`): a pair uses the mean of its two
//! particles' values, phi_ij = (phi_i + phi_j) / 2 (Morris et al.'s (mu_i + mu_j) form, which keeps the
//! pair terms antisymmetric, so momentum is conserved); the scalar diffusivities that follow nu use the
//! same phi_ij. With `[effects.gradient_correction] laplacian = true` the coefficient is multiplied by
//! (n_i + n_j)/2, the operator's normalisation (src/cpu/correction.rs). WGSL twin:
//! shaders/terms/morris.wgsl.

use super::Pair;
use crate::cpu::correction::laplacian_of;
use crate::real::Real;
use crate::scene::{Case, EddyProfile};

/// The operator's parameters: the eddy profile, if the scene sets one.
#[derive(Clone, Copy, Debug)]
pub struct Morris<T> {
    pub eddy: Option<EddyFactor<T>>,
    /// Normalised by the pair's (n_i + n_j)/2 (`[effects.gradient_correction] laplacian`,
    /// src/cpu/correction.rs).
    pub normalised: bool,
}

/// One pair's values of the operator.
#[derive(Clone, Copy, Debug)]
pub struct MorrisPair<T> {
    /// (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2).
    pub coefficient: T,
    /// phi_ij (1 without a profile).
    pub eddy: T,
}

impl<T: Real> Default for MorrisPair<T> {
    fn default() -> Self {
        MorrisPair { coefficient: T::ZERO, eddy: T::ONE }
    }
}

impl<T: Real> Morris<T> {
    pub fn of(case: &Case) -> Self {
        Morris {
            eddy: case.effects.eddy_profile.as_ref().map(EddyFactor::new),
            normalised: case.effects.gradient_correction.is_some_and(|g| g.laplacian),
        }
    }

    #[inline(always)]
    pub fn pair<const D: usize, const NS: usize>(&self, pair: &Pair<'_, T, D, NS>) -> MorrisPair<T> {
        let (rho_i, rho_j, r2) = (pair.pivot.rho, pair.nj.rho, pair.r2);
        let mut coefficient = pair.f * r2 * (rho_i + rho_j) / (rho_i * rho_j * (r2 + pair.eps_h2));
        if self.normalised {
            coefficient *= T::from_f64(0.5) * (pair.pivot.laplacian + laplacian_of::<T, D>(pair.correction, pair.j));
        }
        let eddy = match (self.eddy, pair.pivot.eddy) {
            (Some(e), Some(at_i)) => T::from_f64(0.5) * (at_i + e.at(pair.nj.pos[D - 1])),
            _ => T::ONE,
        };
        MorrisPair { coefficient, eddy }
    }
}

/// phi(z) = min(((z - z_s)^+ / z_v + 1)^p, cap) with p = 1/2 (planar jet), 1 (line plume, the round
/// jet's potential core) or 2/3 (round plume) (`scene::EddyProfile`), in the working precision.
#[derive(Clone, Copy, Debug)]
pub struct EddyFactor<T> {
    pub z_source: T,
    pub inv_z_virtual: T,
    pub power: Power<T>,
    /// The largest phi (the working precision's largest value for the uncapped profiles).
    pub cap: T,
}

/// The profile's exponent, decided once: the shader's branches (shaders/terms/morris.wgsl), exact
/// identity and sqrt, pow otherwise.
#[derive(Clone, Copy, Debug)]
pub enum Power<T> {
    One,
    Half,
    Other(T),
}

impl<T: Real> EddyFactor<T> {
    pub fn new(p: &EddyProfile) -> Self {
        assert!([0.5, 1.0, 2.0 / 3.0].contains(&p.exponent), "eddy profile exponent {}", p.exponent);
        let power = match p.exponent {
            e if e == 1.0 => Power::One,
            e if e == 0.5 => Power::Half,
            e => Power::Other(T::from_f64(e)),
        };
        EddyFactor {
            z_source: T::from_f64(p.z_source),
            inv_z_virtual: T::from_f64(1.0 / p.z_virtual),
            power,
            cap: T::from_f64(p.cap.min(f32::MAX as f64)),
        }
    }

    #[inline(always)]
    pub fn at(&self, z: T) -> T {
        let dz = z - self.z_source;
        let x = T::ONE + if dz > T::ZERO { dz * self.inv_z_virtual } else { T::ZERO };
        let phi = match self.power {
            Power::One => x,
            Power::Half => x.sqrt(),
            Power::Other(e) => x.powf(e),
        };
        phi.min(self.cap)
    }
}
