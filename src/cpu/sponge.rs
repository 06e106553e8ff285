//! Stage `sponge`: an absorbing layer under the open top (Rayleigh damping, as in the absorbing layers
//! of atmospheric models, Durran & Klemp 1983, Mon. Wea. Rev. 111, 2341). In the layer of thickness d
//! below the top H, each fluid particle's vertical velocity and buoyancy are relaxed towards the
//! ambient at rest:
//!   Dw/Dt -= s(z) w,   Db/Dt -= s(z) b,   s(z) = rate ((z - (H - d)) / d)^2,
//! so the jet's or plume's vertical momentum and buoyancy are absorbed before the top instead of
//! raising a mound on the open top (which is a free surface under the reference gravity) and making it
//! drain (docs/physics.md). The horizontal velocity is left free, so that the absorbed flow can spread
//! sideways (damping it too blocked the spreading: the quick plume's fluid piled up in the layer and
//! the top removed it, draining the box by 7 % in 6 s). The tracer is not touched. Evaluated with the
//! predicted w and b, like every rate.

use super::particles::Rates;
use crate::real::{Real, Vector};
use crate::step::layout::FLUID;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug)]
pub struct SpongeParams<T> {
    /// Height of the layer's bottom, H - d.
    pub bottom: T,
    pub inv_thickness: T,
    pub rate: T,
}

impl<T: Real> SpongeParams<T> {
    /// s(z): 0 below the layer, rising as the square of the depth into it to `rate` at the top.
    #[inline(always)]
    pub fn strength(&self, z: T) -> T {
        let x = (z - self.bottom) * self.inv_thickness;
        if x > T::ZERO { self.rate * x * x } else { T::ZERO }
    }
}

pub struct SpongeInput<'a, T, const D: usize> {
    pub params: SpongeParams<T>,
    pub kind: &'a [u8],
    pub pos: &'a [Vector<T, D>],
    pub vel: &'a [Vector<T, D>],
    /// Predicted scalars, `stride` per particle; the buoyancy's index, if the scene has it.
    pub scalars: &'a [T],
    pub stride: usize,
    pub buoyancy: Option<usize>,
}

pub fn sponge<T: Real, const D: usize>(input: &SpongeInput<'_, T, D>, out: &mut Rates<T, D>) {
    let SpongeInput { params, kind, pos, vel, scalars, stride, buoyancy } = *input;
    let damp = |i: usize, acc: &mut Vector<T, D>| -> T {
        let s = if kind[i] == FLUID { params.strength(pos[i][D - 1]) } else { T::ZERO };
        if s > T::ZERO {
            acc[D - 1] -= s * vel[i][D - 1];
        }
        s
    };
    match buoyancy {
        Some(b) => {
            out.acc.par_iter_mut().zip(out.dscalar.par_chunks_mut(stride)).enumerate().with_min_len(4096).for_each(
                |(i, (acc, ds))| {
                    let s = damp(i, acc);
                    if s > T::ZERO {
                        ds[b] -= s * scalars[i * stride + b];
                    }
                },
            )
        }
        None => out.acc.par_iter_mut().enumerate().with_min_len(4096).for_each(|(i, acc)| {
            damp(i, acc);
        }),
    }
}
