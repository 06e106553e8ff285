//! Term `scalar_diffusion` (WGSL twin: shaders/terms/scalar_diffusion.wgsl): Cleary & Monaghan (1999),
//! eq. 9, the scalar form of Morris's operator (`morris`), for buoyancy and tracer with constant
//! diffusivities kappa, or kappa phi_ij where a scalar follows the eddy viscosity:
//! Dphi_i/Dt = sum_j m_j kappa (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2) (phi_i - phi_j).
//! The pair terms are antisymmetric, so sum_i m_i phi_i is conserved to round-off among fluid particles.
//! The pass's record width NS switches it: with no scalars it adds nothing.

use super::{Pair, PairTerm, Sums};
use crate::kernel::Shape;
use crate::real::Real;
use crate::scene::Case;
use crate::step::Scalars;

#[derive(Clone, Copy, Debug)]
pub struct ScalarDiffusion<T> {
    /// Diffusivities of the transported scalars, in their record order.
    pub kappa: [T; 2],
    /// Which of them follow the eddy viscosity's profile.
    pub follows: [bool; 2],
}

impl<T: Real> ScalarDiffusion<T> {
    pub fn of(case: &Case) -> Self {
        let e = &case.effects;
        let scalars = Scalars::of(case);
        let (mut kappa, mut follows) = ([T::ZERO; 2], [false; 2]);
        if let (Some(k), Some(b)) = (scalars.buoyancy, &e.buoyancy) {
            kappa[k] = T::from_f64(b.diffusivity);
            follows[k] = b.follows_viscosity;
        }
        if let (Some(k), Some(t)) = (scalars.tracer, &e.tracer) {
            kappa[k] = T::from_f64(t.diffusivity);
            follows[k] = t.follows_viscosity;
        }
        ScalarDiffusion { kappa, follows }
    }
}

impl<T: Real, const D: usize> PairTerm<T, D> for ScalarDiffusion<T> {
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        let (m_i, m_j) = (pair.pivot.mass, pair.nj.mass);
        for s in 0..NS {
            let kappa = if self.follows[s] { self.kappa[s] * pair.morris.eddy } else { self.kappa[s] };
            let flux = kappa * pair.morris.coefficient * (pair.pivot.phi[s] - pair.scalars[pair.j * NS + s]);
            sums.own.ds[s] += m_j * flux;
            if BOTH {
                sums.rec[1 + D + s] -= m_i * flux;
            }
        }
    }
}
