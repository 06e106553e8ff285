//! Particle state as plain arrays (structure of arrays), the form every stage reads and writes and the
//! form the GPU buffers mirror.

use crate::real::{Real, Vector};
use crate::step::layout::FLUID;

#[derive(Clone, Debug, Default)]
pub struct Particles<T, const D: usize> {
    pub pos: Vec<Vector<T, D>>,
    pub vel: Vec<Vector<T, D>>,
    pub rho: Vec<T>,
    pub mass: Vec<T>,
    pub kind: Vec<u8>,
    pub id: Vec<u64>,
    /// Transported scalars (buoyancy, tracer: see [`crate::step::Scalars`]), `scalar_count` per particle, interleaved;
    /// empty for a scene with neither.
    pub scalars: Vec<T>,
    pub scalar_count: usize,
}

impl<T: Real, const D: usize> Particles<T, D> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn with_len(n: usize) -> Self {
        Particles {
            pos: vec![[T::ZERO; D]; n],
            vel: vec![[T::ZERO; D]; n],
            rho: vec![T::ZERO; n],
            mass: vec![T::ZERO; n],
            kind: vec![FLUID; n],
            id: vec![0; n],
            scalars: Vec::new(),
            scalar_count: 0,
        }
    }

    /// The same with room for `scalar_count` scalars per particle.
    pub fn with_scalars(n: usize, scalar_count: usize) -> Self {
        Particles { scalars: vec![T::ZERO; n * scalar_count], scalar_count, ..Self::with_len(n) }
    }

    /// Keeps the particles for which `keep` is true, in order (the scalars with them).
    pub fn retain(&mut self, keep: &[bool]) {
        let mut it = keep.iter();
        self.pos.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.vel.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.rho.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.mass.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.kind.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.id.retain(|_| *it.next().unwrap());
        retain_strided(&mut self.scalars, self.scalar_count, keep);
    }

    /// Appends a particle with id = its index and zero scalars.
    pub fn push(&mut self, pos: Vector<T, D>, vel: Vector<T, D>, rho: T, mass: T, kind: u8) {
        self.push_with_id(pos, vel, rho, mass, kind, self.pos.len() as u64);
    }

    pub fn push_with_id(&mut self, pos: Vector<T, D>, vel: Vector<T, D>, rho: T, mass: T, kind: u8, id: u64) {
        self.id.push(id);
        self.scalars.extend(std::iter::repeat_n(T::ZERO, self.scalar_count));
        self.pos.push(pos);
        self.vel.push(vel);
        self.rho.push(rho);
        self.mass.push(mass);
        self.kind.push(kind);
    }
}

/// Keeps the records (of `stride` values each) whose flag is true, in order.
pub fn retain_strided<V: Copy>(values: &mut Vec<V>, stride: usize, keep: &[bool]) {
    if stride == 0 {
        return;
    }
    let mut out = 0;
    for (i, &k) in keep.iter().enumerate() {
        if k {
            values.copy_within(i * stride..(i + 1) * stride, out * stride);
            out += 1;
        }
    }
    values.truncate(out * stride);
}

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
