//! Stage `shift`: Fickian particle shifting (Lind, Xu, Stansby & Rogers 2012, JCP 231, eqs. 12-16).
//! Each fluid particle moves by dr = -A h |u| dt grad C against the gradient of particle concentration,
//! and its density and velocity are corrected to the new position by a first-order Taylor expansion
//! (rho += dr . grad rho, u += grad u . dr). The shift is capped at 0.1 h per step so that a strongly
//! disordered patch cannot throw particles across the kernel.

use super::integrate::Wrap;
use super::particles::{Particles, ShiftGradients};
use crate::real::{Real, dot};
use crate::step::layout::FLUID;
use rayon::prelude::*;

pub fn shift<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    gradients: &[ShiftGradients<T, D>],
    coefficient_h_dt: T,
    h: T,
    wrap: &Wrap<T, D>,
) {
    let cap = T::from_f64(0.1) * h;
    let Particles { pos, vel, rho, kind, .. } = s;
    pos.par_iter_mut()
        .zip(vel.par_iter_mut())
        .zip(rho.par_iter_mut())
        .zip(kind.par_iter())
        .zip(gradients.par_iter())
        .with_min_len(4096)
        .for_each(|((((x, u), r), &k), g)| {
            if k != FLUID {
                return;
            }
            let mut dr: [T; D] = std::array::from_fn(|c| -coefficient_h_dt * g.grad_c[c]);
            let len = dot(&dr, &dr).sqrt();
            if len > cap {
                let scale = cap / len;
                dr.iter_mut().for_each(|c| *c *= scale);
            }
            *r += dot(&dr, &g.grad_rho);
            for c in 0..D {
                u[c] += dot(&g.grad_u[c], &dr);
            }
            for c in 0..D {
                x[c] += dr[c];
            }
            wrap.apply(x);
        });
}
