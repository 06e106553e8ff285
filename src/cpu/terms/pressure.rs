//! Term `pressure` (WGSL twin: shaders/terms/pressure.wgsl): Monaghan (2005), eq. 3.11,
//! Du_i/Dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij, with p/rho^2 from the `eos` stage.
//! With `[effects.gradient_correction]` grad_i W_ij is F (L_i + L_j)/2 x_ij (`Pair::g`), the two
//! particles' kernel gradient corrections (stage `correction`, src/cpu/correction.rs): no longer along
//! x_ij, so the term adds its force to the accelerations itself instead of to the x_ij coefficient.
//! The continuity term takes the same corrected gradient (unless `continuity = false`), so that the
//! pair's work on the fluid and its compression still match (the semi-discrete energy balance of
//! Monaghan 2005, section 3.3).

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct Pressure {
    /// The kernel gradient corrected (a run-time branch: one more type parameter would double the
    /// pass's instances and their build time).
    pub corrected: bool,
}

impl Pressure {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.pressure.as_ref().map(|_| Pressure { corrected: case.effects.gradient_correction.is_some() })
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for Pressure {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        let c = (pair.pivot.p_term + pair.nj.p_term) * pair.f;
        if !self.corrected {
            sums.c_r -= c;
            return;
        }
        let g = &pair.g;
        let (m_i, m_j) = (pair.pivot.mass, pair.nj.mass);
        for k in 0..D {
            sums.own.acc[k] -= m_j * c * g[k];
            if BOTH {
                sums.rec[1 + k] += m_i * c * g[k];
            }
        }
    }
}
