//! Term `shifting` (WGSL twin: shaders/terms/shifting.wgsl): the gradients particle shifting needs
//! (Lind et al. 2012): grad C with the tensile correction (eq. 13,
//! grad C_i = sum_j V_j [1 + R (W_ij / W(dx))^n] grad_i W_ij, R = 0.2, n = 4), grad rho and grad u for
//! the shift's Taylor correction of rho and u (stage `shift`).

use super::{Pair, PairTerm, Sums};
use crate::kernel::{Kernel, Shape};
use crate::real::Real;
use crate::scene::Case;

/// Lind et al. (2012), eq. 13: R = 0.2 (n = 4).
const SHIFT_TENSILE_R: f64 = 0.2;

#[derive(Clone, Copy, Debug)]
pub struct ShiftingGradients<T> {
    /// 1 / W(dx), for the tensile correction.
    pub inv_w_dx: T,
}

impl<T: Real> ShiftingGradients<T> {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.particle_shifting.as_ref().map(|_| ShiftingGradients {
            inv_w_dx: T::from_f64(1.0 / Kernel::<f64>::new(case.kernel, case.h, case.dimension).value(case.dx)),
        })
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for ShiftingGradients<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        let (p, nj, r, v, f) = (pair.pivot, pair.nj, &pair.r, &pair.v, pair.f);
        // grad_i W_ij = f x_ij, weighted by the other particle's volume.
        let w_ratio = pair.kernel.value_of::<K>(pair.r2.sqrt()) * self.inv_w_dx;
        let w2 = w_ratio * w_ratio;
        let tensile = T::ONE + T::from_f64(SHIFT_TENSILE_R) * w2 * w2;
        let drho_ji = nj.rho - p.rho;
        let vf_i = nj.mass / nj.rho * f;
        let sh = &mut sums.own.shift;
        for k in 0..D {
            sh.grad_c[k] += vf_i * tensile * r[k];
            sh.grad_rho[k] += vf_i * drho_ji * r[k];
            for l in 0..D {
                sh.grad_u[k][l] -= vf_i * v[k] * r[l];
            }
        }
        if BOTH {
            let vf_j = p.mass / p.rho * f;
            let sj = &mut *sums.sj;
            for k in 0..D {
                sj.grad_c[k] -= vf_j * tensile * r[k];
                sj.grad_rho[k] += vf_j * drho_ji * r[k];
                for l in 0..D {
                    sj.grad_u[k][l] -= vf_j * v[k] * r[l];
                }
            }
        }
    }
}
