//! Stage `gather`: the last pass of the counting sort, moving the particle arrays into the order
//! `scatter` gave them.

use super::particles::Particles;
use crate::real::Real;
use rayon::prelude::*;

/// Gathers one array into the order given.
pub fn gather_one<V: Copy + Send + Sync>(src: &[V], order: &[u32], dst: &mut [V]) {
    dst.par_iter_mut().zip(order.par_iter()).with_min_len(4096).for_each(|(d, &o)| *d = src[o as usize]);
}

/// Gathers `src` into `dst` in the order given.
pub fn gather<T: Real, const D: usize>(src: &Particles<T, D>, order: &[u32], dst: &mut Particles<T, D>) {
    gather_one(&src.pos, order, &mut dst.pos);
    gather_one(&src.vel, order, &mut dst.vel);
    gather_one(&src.rho, order, &mut dst.rho);
    gather_one(&src.mass, order, &mut dst.mass);
    gather_one(&src.kind, order, &mut dst.kind);
    gather_one(&src.id, order, &mut dst.id);
    gather_strided(&src.scalars, src.scalar_count, order, &mut dst.scalars);
}

/// Gathers records of `stride` values each.
pub fn gather_strided<V: Copy + Send + Sync>(src: &[V], stride: usize, order: &[u32], dst: &mut [V]) {
    if stride == 0 {
        return;
    }
    dst.par_chunks_mut(stride).zip(order.par_iter()).with_min_len(4096).for_each(|(d, &o)| {
        let o = o as usize * stride;
        d.copy_from_slice(&src[o..o + stride]);
    });
}
