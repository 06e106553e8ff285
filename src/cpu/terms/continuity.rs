//! Term `continuity` (WGSL twin: shaders/terms/continuity.wgsl): the density rate of the continuity
//! equation (Monaghan 2005, eq. 4.4), Drho_i/Dt = sum_j m_j u_ij . grad_i W_ij; u_ij . grad_i W_ij is
//! the same seen from either particle (kernel gradient corrected as the pressure term's, with
//! `[effects.gradient_correction]` unless its `continuity = false`). Every particle takes part, fixed ones over the vertically
//! symmetric band of their support (src/cpu/rates.rs, module notes).

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::{Real, dot};
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct Continuity<T> {
    /// Height of the base's floor (its lower edge); very low without a base.
    pub base_floor: T,
    /// grad_i W_ij kernel gradient corrected (`Pair::g`), as the pressure term's (the default of
    /// `[effects.gradient_correction]`; `continuity = false` leaves it out).
    pub corrected: bool,
}

impl<T: Real> Continuity<T> {
    pub fn of(case: &Case) -> Self {
        let floor = if case.base_layers > 0 { case.grid_lo()[case.vertical()] } else { -1e30 };
        Continuity {
            base_floor: T::from_f64(floor),
            corrected: case.effects.gradient_correction.is_some_and(|g| g.continuity),
        }
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for Continuity<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        let p = pair.pivot;
        let continuity = pair.f * if self.corrected { dot(&pair.v, &pair.g) } else { pair.v_dot_r };
        if p.fluid || -pair.r[D - 1] <= p.band {
            sums.own.drho += pair.nj.mass * continuity;
        }
        if BOTH && (pair.fluid_j || pair.r[D - 1] <= pair.nj.pos[D - 1] - self.base_floor) {
            sums.rec[0] += p.mass * continuity;
        }
    }
}
