//! Stage `eos`: the pressure term p/rho^2 from density, packed into each particle's neighbour record, by the stiff equation of state (Monaghan 1994, eq. 3.2; Batchelor's
//! Tait form): p = B [(rho/rho0)^gamma - 1] + p_b with B = rho0 c0^2 / gamma, or the linear
//! p = c0^2 (rho - rho0) + p_b. Both give the sound speed c0 at rho = rho0.

use super::particles::{Neighbour, Particles};
use crate::real::{Real, Vector};
use crate::scene::{Eos, EosKind};
use rayon::prelude::*;

#[derive(Clone, Copy, Debug)]
pub struct EquationOfState<T> {
    kind: EosKind,
    rho0: T,
    inv_rho0: T,
    gamma: T,
    /// Integer gamma (7 by default) is evaluated with powi, much faster than powf.
    gamma_int: Option<i32>,
    b: T,
    c0_sq: T,
    background: T,
}

impl<T: Real> EquationOfState<T> {
    pub fn new(eos: &Eos, rho0: f64, c0: f64) -> Self {
        let gamma_int = (eos.gamma.fract() == 0.0).then_some(eos.gamma as i32);
        EquationOfState {
            kind: eos.kind,
            rho0: T::from_f64(rho0),
            inv_rho0: T::from_f64(1.0 / rho0),
            gamma: T::from_f64(eos.gamma),
            gamma_int,
            b: T::from_f64(rho0 * c0 * c0 / eos.gamma),
            c0_sq: T::from_f64(c0 * c0),
            background: T::from_f64(eos.background_pressure),
        }
    }

    #[inline(always)]
    pub fn pressure(&self, rho: T) -> T {
        match self.kind {
            EosKind::Tait => {
                let excess = match self.gamma_int {
                    Some(g) => binomial_excess((rho - self.rho0) * self.inv_rho0, g),
                    None => (rho * self.inv_rho0).powf(self.gamma) - T::ONE,
                };
                self.b * excess + self.background
            }
            EosKind::Linear => self.c0_sq * (rho - self.rho0) + self.background,
        }
    }

    /// The density at which the equation gives pressure p (for initial fields).
    pub fn density(&self, p: f64) -> f64 {
        let p = p - self.background.to_f64();
        match self.kind {
            EosKind::Tait => self.rho0.to_f64() * (1.0 + p / self.b.to_f64()).powf(1.0 / self.gamma.to_f64()),
            EosKind::Linear => self.rho0.to_f64() + p / self.c0_sq.to_f64(),
        }
    }
}

/// The stage: every particle's neighbour record, with the pressure term p/rho^2 of the momentum equation
/// computed once per particle so that the neighbour pass does no division for it.
/// (1 + d)^n - 1 as d * sum_k C(n, k) d^(k-1) by Horner's rule. Near rho0 the plain x^n - 1 cancels
/// to a few digits in f32 (x^7 - 1 = 0.005 at d = 7e-4); the expanded form has no cancellation, which
/// keeps the pressure of a deep column, and the GPU's and CPU's values of it, accurate in f32.
#[inline(always)]
pub fn binomial_excess<T: Real>(d: T, n: i32) -> T {
    if n <= 0 {
        return T::ZERO;
    }
    let mut sum = T::ONE;
    let mut c = 1.0f64; // C(n, k), from k = n down
    for k in (1..n).rev() {
        c = c * (k + 1) as f64 / (n - k) as f64;
        sum = sum * d + T::from_f64(c);
    }
    d * sum
}

pub fn eos<T: Real, const D: usize>(
    eos: Option<&EquationOfState<T>>,
    s: &Particles<T, D>,
    vel: &[Vector<T, D>],
    rho: &[T],
    out: &mut [Neighbour<T, D>],
) {
    out.par_iter_mut().enumerate().with_min_len(4096).for_each(|(i, n)| {
        let r = rho[i];
        *n = Neighbour {
            pos: s.pos[i],
            vel: vel[i],
            rho: r,
            mass: s.mass[i],
            p_term: eos.map_or(T::ZERO, |e| e.pressure(r) / (r * r)),
        };
    });
}

/// The reference profile of density diffusion, rho_H(z) = rho0 (1 + k (surface - z))^exponent
/// (`Case::diffusion_reference`), in the working precision.
#[derive(Clone, Copy, Debug)]
pub struct DiffusionReference<T> {
    pub rho0: T,
    pub k: T,
    pub surface: T,
    pub exponent: T,
    /// The exponent is 1 (linear equation of state) or k is 0 (no correction): no power needed.
    pub linear: bool,
}

impl<T: Real> DiffusionReference<T> {
    pub fn new(case: &crate::scene::Case) -> Self {
        let r = case.diffusion_reference();
        DiffusionReference {
            rho0: T::from_f64(r.rho0),
            k: T::from_f64(r.k),
            surface: T::from_f64(r.surface),
            exponent: T::from_f64(r.exponent),
            linear: r.exponent == 1.0 || r.k == 0.0,
        }
    }

    /// rho - rho_H(z), as (rho - rho0) - rho0 ((1 + k (surface - z))^e - 1) so that the difference of
    /// two nearly equal densities is taken before anything is rounded to their size.
    #[inline(always)]
    pub fn excess(&self, rho: T, z: T) -> T {
        let x = self.k * (self.surface - z);
        let profile = if self.linear {
            x
        } else {
            let base = T::ONE + x;
            (if base > T::ZERO { base } else { T::ZERO }).powf(self.exponent) - T::ONE
        };
        (rho - self.rho0) - self.rho0 * profile
    }
}

/// Part of the stage (density diffusion only): rho - rho_H of every particle from its predicted
/// density and height, the quantity the delta-SPH term diffuses (Fourtakas et al. 2019).
pub fn diffusion_density<T: Real, const D: usize>(
    reference: &DiffusionReference<T>,
    pos: &[Vector<T, D>],
    rho: &[T],
    out: &mut [T],
) {
    out.par_iter_mut().enumerate().with_min_len(4096).for_each(|(i, o)| *o = reference.excess(rho[i], pos[i][D - 1]));
}
