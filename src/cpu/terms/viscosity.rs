//! Term `viscosity` (WGSL twin: shaders/terms/viscosity.wgsl): Morris, Fox & Zhu (1997), eq. 8, for a
//! kinematic nu, constant or nu0 phi(z) (the operator and the profile: `morris`):
//! Du_i/Dt += sum_j m_j nu (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2) u_ij.

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct Viscosity<T> {
    /// nu, or nu0 of a height profile.
    pub nu: T,
}

impl<T: Real> Viscosity<T> {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.viscosity.map(|nu| Viscosity { nu: T::from_f64(nu) })
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for Viscosity<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        sums.c_v += self.nu * pair.morris.eddy * pair.morris.coefficient;
    }
}
