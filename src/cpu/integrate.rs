//! Stages `kick`, `predict` and `drift` of the kick-drift-kick leapfrog (velocity Verlet):
//!   u_half = u^n + dt/2 a^n,  x^{n+1} = x^n + dt u_half,
//!   rates at x^{n+1} with the predicted u* = u^n + dt a^n and rho* = rho^n + dt Drho^n,
//!   u^{n+1} = u_half + dt/2 a^{n+1},  rho^{n+1} = rho^n + dt/2 (Drho^n + Drho^{n+1}).
//! Positions follow velocity Verlet exactly. The rates depend on velocity (continuity, viscosity) and
//! density (pressure) too, and evaluating them with the half-step values u_half, rho_half instead of
//! the predicted ones lags the density-velocity (acoustic) coupling by half a step: that grows sound
//! waves by (omega dt)^2/4 per step, unstable at any dt. The prediction (Monaghan 1994, sec. 4; 2005,
//! sec. 10) makes the coupling a trapezoidal predictor-corrector, whose residual growth (omega dt)^4/4
//! is far below the viscous damping of the resolved modes.
//! Transported scalars (buoyancy, tracer) follow the density's scheme.
//! Positions wrap into the domain on periodic axes. Fixed particles never move; inflow particles move
//! at their prescribed velocity (their acceleration is zero); outlet particles move along the vertical
//! only, with the vertical part of the velocity the `outlet` stage gives them. Fixed particles' density evolves like the
//! fluid's; inflow particles' density rate is zero (the `inject` stage gives them the ambient's).

use super::inject::Predicted;
use super::particles::{Particles, Rates};
use crate::real::{Real, Vector};
use crate::step::layout::{FIXED, OUTLET};
use rayon::prelude::*;

pub fn kick<T: Real, const D: usize>(s: &mut Particles<T, D>, rates: &Rates<T, D>, half_dt: T) {
    s.vel.par_iter_mut().zip(rates.acc.par_iter()).with_min_len(4096).for_each(|(v, a)| {
        for k in 0..D {
            v[k] += half_dt * a[k];
        }
    });
    s.rho.par_iter_mut().zip(rates.drho.par_iter()).with_min_len(4096).for_each(|(r, d)| *r += half_dt * *d);
    s.scalars.par_iter_mut().zip(rates.dscalar.par_iter()).with_min_len(4096).for_each(|(x, d)| *x += half_dt * *d);
}

/// The predicted velocity and density for the rates pass: u* = u_half + dt/2 a^n, rho* = rho_half + dt/2
/// Drho^n (called after the first kick, so that is u^n + dt a^n and rho^n + dt Drho^n).
pub fn predict<T: Real, const D: usize>(s: &Particles<T, D>, rates: &Rates<T, D>, half_dt: T, p: &mut Predicted<T, D>) {
    let Predicted { vel, rho, scalars } = p;
    scalars
        .par_iter_mut()
        .zip(s.scalars.par_iter())
        .zip(rates.dscalar.par_iter())
        .with_min_len(4096)
        .for_each(|((p, x), d)| *p = *x + half_dt * *d);
    vel.par_iter_mut().zip(s.vel.par_iter()).zip(rates.acc.par_iter()).with_min_len(4096).for_each(|((p, v), a)| {
        for k in 0..D {
            p[k] = v[k] + half_dt * a[k];
        }
    });
    rho.par_iter_mut().zip(s.rho.par_iter()).zip(rates.drho.par_iter()).with_min_len(4096).for_each(|((p, r), d)| {
        *p = *r + half_dt * *d;
    });
}

/// Periodic wrap of the drift: which axes wrap, and the box they wrap into.
#[derive(Clone, Copy, Debug)]
pub struct Wrap<T, const D: usize> {
    pub periodic: [bool; D],
    pub lo: Vector<T, D>,
    pub length: Vector<T, D>,
}

impl<T: Real, const D: usize> Wrap<T, D> {
    /// Wraps a position back into the box on the periodic axes (moves are below one box length).
    #[inline(always)]
    pub fn apply(&self, x: &mut Vector<T, D>) {
        for k in 0..D {
            if self.periodic[k] {
                let rel = x[k] - self.lo[k];
                if rel < T::ZERO {
                    x[k] += self.length[k];
                } else if rel >= self.length[k] {
                    x[k] -= self.length[k];
                }
            }
        }
    }
}

pub fn drift<T: Real, const D: usize>(s: &mut Particles<T, D>, dt: T, wrap: &Wrap<T, D>) {
    let any_periodic = wrap.periodic.iter().any(|&p| p);
    s.pos.par_iter_mut().zip(s.vel.par_iter()).zip(s.kind.par_iter()).with_min_len(4096).for_each(|((x, v), &kind)| {
        if kind == FIXED {
            return;
        }
        if kind == OUTLET {
            x[D - 1] += dt * v[D - 1];
            return;
        }
        for k in 0..D {
            x[k] += dt * v[k];
        }
        if any_periodic {
            wrap.apply(x);
        }
    });
}
