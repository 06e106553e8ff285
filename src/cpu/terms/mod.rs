//! The pair terms of the fused neighbour pass (stage `rates`, src/cpu/rates.rs), one module each, named
//! as its WGSL twin in shaders/terms/ and listed in `step::terms::Term`. A term holds its parameters
//! (built from the scene's effects by its `of`) and adds one pair's contribution to the pair's sums.
//! `Composed` puts the switchable ones together: each is a type, either the term or `Off`, so the pass
//! a scene runs is monomorphised with only its own terms and pays nothing for the others.
//!
//! The order in which `Composed::add` calls the terms is the order of the additions to each sum, so it
//! fixes the rounding: keep it (CPU runs are bit-identical across this refactoring and must stay so).

pub mod artificial_viscosity;
pub mod continuity;
pub mod density_diffusion;
pub mod morris;
pub mod pressure;
pub mod scalar_diffusion;
pub mod shifting;
pub mod viscosity;

pub use artificial_viscosity::ArtificialViscosity;
pub use continuity::Continuity;
pub use density_diffusion::DensityDiffusion;
pub use morris::{EddyFactor, Morris, MorrisPair};
pub use pressure::Pressure;
pub use scalar_diffusion::ScalarDiffusion;
pub use shifting::ShiftingGradients;
pub use viscosity::Viscosity;

use super::correction::Matrix;
use super::particles::{Neighbour, ShiftGradients};
use crate::kernel::{Kernel, Shape};
use crate::real::{Real, Vector};

/// Particle i's values that its pair terms use.
pub struct Pivot<T, const D: usize, const NS: usize> {
    pub pos: Vector<T, D>,
    pub vel: Vector<T, D>,
    pub rho: T,
    pub p_term: T,
    pub mass: T,
    pub fluid: bool,
    /// A fixed particle's continuity sum runs over the vertically symmetric part of its support
    /// (src/cpu/rates.rs): neighbours no higher above it than it stands above the base's floor.
    pub band: T,
    pub phi: [T; NS],
    /// The eddy viscosity's profile phi(z_i), with one.
    pub eddy: Option<T>,
    /// rho - rho_H, with density diffusion.
    pub rho_dd: T,
    /// The kernel gradient correction L_i (the identity without `[effects.gradient_correction]`).
    pub correction: Matrix<T, D>,
    /// Morris's operator's normalisation n_i (1 without the correction stage).
    pub laplacian: T,
}

/// Particle i's sums, kept in registers over its pairs.
pub struct Own<T, const D: usize, const NS: usize> {
    pub drho: T,
    pub acc: Vector<T, D>,
    pub ds: [T; NS],
    pub shift: ShiftGradients<T, D>,
}

/// One pair (i, j) as its terms see it, with x_ij = r, u_ij = v and grad_i W_ij = f x_ij.
pub struct Pair<'a, T, const D: usize, const NS: usize> {
    pub kernel: &'a Kernel<T>,
    pub pivot: &'a Pivot<T, D, NS>,
    pub j: usize,
    pub nj: &'a Neighbour<T, D>,
    pub fluid_j: bool,
    /// Every particle's scalars (NS each) and rho - rho_H, in cell order.
    pub scalars: &'a [T],
    pub diffusion_density: &'a [T],
    /// Every particle's L (D x D, row-major) and n (`correction::stride`), in cell order; empty
    /// without gradient correction.
    pub correction: &'a [T],
    pub r: Vector<T, D>,
    /// With `[effects.gradient_correction]`, (L_i + L_j)/2 x_ij: grad_i W_ij = f g in the pressure and
    /// continuity terms (`Pressure::corrected`, `Continuity::corrected`); x_ij without it.
    pub g: Vector<T, D>,
    pub r2: T,
    pub f: T,
    pub v: Vector<T, D>,
    pub v_dot_r: T,
    /// 0.01 h^2, the regularisation of 1/r^2.
    pub eps_h2: T,
    /// Morris's diffusion coefficient and the eddy profile's pair factor, set before the terms that
    /// use them (viscosity, scalar diffusion) run.
    pub morris: MorrisPair<T>,
}

/// What a pair adds: to i's sums, to j's record (density rate, acceleration, scalar rates) and its
/// shifting gradients when the pair is evaluated for both particles, and to the coefficients of x_ij
/// (`c_r`) and u_ij (`c_v`) in both accelerations, per unit mass of the other particle.
pub struct Sums<'a, T, const D: usize, const NS: usize> {
    pub own: &'a mut Own<T, D, NS>,
    pub rec: &'a mut [T],
    pub sj: &'a mut ShiftGradients<T, D>,
    pub c_r: T,
    pub c_v: T,
}

/// One term's pair contribution. BOTH: the pair is evaluated once for both particles (the terms are
/// symmetric or antisymmetric), so the term also adds j's part to `sums.rec` / `sums.sj`.
pub trait PairTerm<T: Real, const D: usize>: Copy + Send + Sync {
    const ON: bool = true;
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        pair: &Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    );
}

/// A term the scene does not call for: no code in the pass.
#[derive(Clone, Copy, Debug)]
pub struct Off;

impl<T: Real, const D: usize> PairTerm<T, D> for Off {
    const ON: bool = false;
    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(&self, _: &Pair<'_, T, D, NS>, _: &mut Sums<'_, T, D, NS>) {}
}

/// The switchable terms of one scene's pass, each the term or `Off`.
#[derive(Clone, Copy, Debug)]
pub struct Composed<P, AV, V, DD, SH> {
    pub pressure: P,
    pub artificial_viscosity: AV,
    pub viscosity: V,
    pub density_diffusion: DD,
    pub shifting: SH,
}

/// The composed pass's terms after continuity, for the pairs in which a fluid particle takes part.
pub trait TermSet<T: Real, const D: usize>: Copy + Send + Sync {
    const VISCOUS: bool;
    const DENSITY_DIFFUSION: bool;
    /// Adds the pair's terms, in the fixed order of the module notes; `morris` and `scalars` are the
    /// pieces every scene's pass holds (NS = 0 switches scalar diffusion off).
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        morris: &Morris<T>,
        scalars: &ScalarDiffusion<T>,
        pair: &mut Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    );
}

impl<T, const D: usize, P, AV, V, DD, SH> TermSet<T, D> for Composed<P, AV, V, DD, SH>
where
    T: Real,
    P: PairTerm<T, D>,
    AV: PairTerm<T, D>,
    V: PairTerm<T, D>,
    DD: PairTerm<T, D>,
    SH: PairTerm<T, D>,
{
    const VISCOUS: bool = V::ON;
    const DENSITY_DIFFUSION: bool = DD::ON;

    #[inline(always)]
    fn add<K: Shape, const NS: usize, const BOTH: bool>(
        &self,
        morris: &Morris<T>,
        scalars: &ScalarDiffusion<T>,
        pair: &mut Pair<'_, T, D, NS>,
        sums: &mut Sums<'_, T, D, NS>,
    ) {
        self.density_diffusion.add::<K, NS, BOTH>(pair, sums);
        self.shifting.add::<K, NS, BOTH>(pair, sums);
        self.pressure.add::<K, NS, BOTH>(pair, sums);
        self.artificial_viscosity.add::<K, NS, BOTH>(pair, sums);
        if V::ON || NS > 0 {
            pair.morris = morris.pair(pair);
        }
        self.viscosity.add::<K, NS, BOTH>(pair, sums);
        scalars.add::<K, NS, BOTH>(pair, sums);
    }
}
