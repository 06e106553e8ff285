//! Particle state as plain arrays (structure of arrays), the form every stage reads and writes and the
//! form the GPU buffers mirror.

use crate::real::{Real, Vector};

pub use crate::step::state::{Particles, retain_strided};

/// Per-particle results of the rates stage.
#[derive(Clone, Debug, Default)]
pub struct Rates<T, const D: usize> {
    /// Acceleration Du/Dt, body force included.
    pub acc: Vec<Vector<T, D>>,
    /// Density rate Drho/Dt (continuity).
    pub drho: Vec<T>,
    /// Gradients for particle shifting; empty unless the scene shifts particles.
    pub shift: Vec<ShiftGradients<T, D>>,
    /// Whether the scene shifts particles (`shift` then has one record per particle, even after the
    /// count has fallen to zero).
    pub shifting: bool,
    /// Rates of the transported scalars, interleaved like `Particles::scalars`.
    pub dscalar: Vec<T>,
    /// The rates pass's per-chunk sums (`cpu::rates`), kept between steps.
    pub pair_sums: Vec<super::rates::ChunkSums<T, D>>,
}

impl<T: Real, const D: usize> Rates<T, D> {
    pub fn with_len(n: usize, shifting: bool) -> Self {
        Rates {
            acc: vec![[T::ZERO; D]; n],
            drho: vec![T::ZERO; n],
            shift: if shifting { vec![ShiftGradients::default(); n] } else { Vec::new() },
            shifting,
            dscalar: Vec::new(),
            pair_sums: Vec::new(),
        }
    }

    /// Resizes every array to n particles (after injection or removal); the rates pass overwrites them.
    pub fn resize(&mut self, n: usize, scalar_count: usize) {
        self.acc.resize(n, [T::ZERO; D]);
        self.drho.resize(n, T::ZERO);
        if self.shifting {
            self.shift.resize(n, ShiftGradients::default());
        }
        self.dscalar.resize(n * scalar_count, T::ZERO);
    }
}

/// Per-particle gradients the shift stage needs: of the particle concentration C, of density and of
/// velocity (grad_u[k][l] = d u_k / d x_l).
#[derive(Clone, Copy, Debug)]
pub struct ShiftGradients<T, const D: usize> {
    pub grad_c: Vector<T, D>,
    pub grad_rho: Vector<T, D>,
    pub grad_u: [Vector<T, D>; D],
}

impl<T: Real, const D: usize> Default for ShiftGradients<T, D> {
    fn default() -> Self {
        ShiftGradients { grad_c: [T::ZERO; D], grad_rho: [T::ZERO; D], grad_u: [[T::ZERO; D]; D] }
    }
}

/// What a particle contributes to its neighbours' sums, packed into one record so that the rates pass
/// reads one array per candidate rather than five. Written by the `eos` stage after the sort, from the
/// predicted velocity and density.
#[derive(Clone, Copy, Debug)]
pub struct Neighbour<T, const D: usize> {
    pub pos: Vector<T, D>,
    pub vel: Vector<T, D>,
    pub rho: T,
    pub mass: T,
    /// p / rho^2 (zero without the pressure effect).
    pub p_term: T,
}

impl<T: Real, const D: usize> Default for Neighbour<T, D> {
    fn default() -> Self {
        Neighbour { pos: [T::ZERO; D], vel: [T::ZERO; D], rho: T::ZERO, mass: T::ZERO, p_term: T::ZERO }
    }
}
