//! Stage `buoyancy`: the Boussinesq coupling of momentum and buoyancy, local to each fluid particle
//! (the diffusion of b is in the rates pass with the other neighbour sums):
//!   Du/Dt += b e_z,   Db/Dt -= w N^2,
//! where b is the buoyancy relative to the ambient's linear stratification b_a(z) = N^2 z, so that
//! D(b_a + b)/Dt = kappa lap b (a resting ambient, b = 0, stays at rest). Evaluated with the predicted
//! w and b, like every other rate (integrate.rs).

use super::particles::Rates;
use crate::real::{Real, Vector};
use crate::step::layout::FLUID;
use rayon::prelude::*;

pub struct BuoyancyInput<'a, T, const D: usize> {
    pub kind: &'a [u8],
    pub vel: &'a [Vector<T, D>],
    /// Predicted scalars, `stride` per particle, buoyancy at `index`.
    pub scalars: &'a [T],
    pub stride: usize,
    pub index: usize,
    pub n_squared: T,
}

pub fn buoyancy<T: Real, const D: usize>(input: &BuoyancyInput<'_, T, D>, out: &mut Rates<T, D>) {
    let BuoyancyInput { kind, vel, scalars, stride, index, n_squared } = *input;
    let v = D - 1;
    out.acc.par_iter_mut().zip(out.dscalar.par_chunks_mut(stride)).enumerate().with_min_len(4096).for_each(
        |(i, (acc, ds))| {
            if kind[i] == FLUID {
                acc[v] += scalars[i * stride + index];
                ds[index] -= vel[i][v] * n_squared;
            }
        },
    );
}
