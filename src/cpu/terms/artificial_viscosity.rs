//! Term `artificial_viscosity` (WGSL twin: shaders/terms/artificial_viscosity.wgsl): Monaghan (2005),
//! eq. 4.1, Du_i/Dt = -sum_j m_j Pi_ij grad_i W_ij where u_ij . x_ij < 0, with
//! Pi_ij = (-alpha c0 mu_ij + beta mu_ij^2) / rho_ij, mu_ij = h u_ij . x_ij / (r^2 + 0.01 h^2) and rho_ij
//! the mean density. The seed study keeps only the beta (anti-penetration) part, so alpha defaults to 0.

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct ArtificialViscosity<T> {
    pub alpha: T,
    pub beta: T,
    pub c0: T,
}

impl<T: Real> ArtificialViscosity<T> {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.artificial_viscosity.map(|(alpha, beta)| ArtificialViscosity {
            alpha: T::from_f64(alpha),
            beta: T::from_f64(beta),
            c0: T::from_f64(case.c0),
        })
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for ArtificialViscosity<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        if pair.v_dot_r < T::ZERO {
            let mu = pair.kernel.h * pair.v_dot_r / (pair.r2 + pair.eps_h2);
            let (rho_i, rho_j) = (pair.pivot.rho, pair.nj.rho);
            let pi = (-self.alpha * self.c0 * mu + self.beta * mu * mu) / (T::from_f64(0.5) * (rho_i + rho_j));
            sums.c_r -= pi * pair.f;
        }
    }
}
