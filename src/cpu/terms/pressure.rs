//! Term `pressure` (WGSL twin: shaders/terms/pressure.wgsl): Monaghan (2005), eq. 3.11,
//! Du_i/Dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij, with p/rho^2 from the `eos` stage.

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct Pressure;

impl Pressure {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.pressure.as_ref().map(|_| Pressure)
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for Pressure {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        sums.c_r -= (pair.pivot.p_term + pair.nj.p_term) * pair.f;
    }
}
