//! Term `density_diffusion` (WGSL twin: shaders/terms/density_diffusion.wgsl): delta-SPH (Molteni &
//! Colagrossi 2009, CPC 180, 861, eq. 12), between fluid particles only, of the departure
//! rho~ = rho - rho_H from the hydrostatic density of the body force (Fourtakas et al. 2019, Comput.
//! Fluids 190, 346), or of rho~ = rho - rho0 without the correction (rho~ from the `eos` stage):
//! Drho_i/Dt += delta h c0 sum_j psi_ij . grad_i W_ij m_j / rho_j with psi_ij = 2 (rho~_j - rho~_i)
//! x_ji / (r^2 + 0.01 h^2). Here x_ji = x_j - x_i = -x_ij (the diffusive sign in this code's convention)
//! and grad_i W_ij = F x_ij, so the pair term is -2 delta h c0 (rho~_j - rho~_i) F r^2 / (r^2 + 0.01 h^2)
//! m_j / rho_j; F < 0, so density flows from the denser particle. Multiplied by V_i = m_i / rho_i the
//! pair terms are antisymmetric: sum_i V_i (Drho_i/Dt)_diffusion = 0 exactly.

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;

#[derive(Clone, Copy, Debug)]
pub struct DensityDiffusion<T> {
    /// delta h c0.
    pub delta_h_c0: T,
}

impl<T: Real> DensityDiffusion<T> {
    pub fn of(case: &Case) -> Option<Self> {
        case.effects.density_diffusion.map(|d| DensityDiffusion { delta_h_c0: T::from_f64(d.delta * case.h * case.c0) })
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for DensityDiffusion<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        let p = pair.pivot;
        if p.fluid && pair.fluid_j {
            let (r2, f) = (pair.r2, pair.f);
            let q = -T::from_f64(2.0) * self.delta_h_c0 * (pair.diffusion_density[pair.j] - p.rho_dd) * f * r2
                / (r2 + pair.eps_h2);
            sums.own.drho += q * pair.nj.mass / pair.nj.rho;
            if BOTH {
                sums.rec[0] -= q * p.mass / p.rho;
            }
        }
    }
}
