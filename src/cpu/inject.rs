//! Stages `inject` and `remove`: the source's inflow buffer and the open top.
//!
//! The buffer is the part of the base inside the source's slot or disc: a lattice of inflow particles
//! moving up at the inflow speed w0, unaffected by forces. An inflow particle that crosses the top of
//! the base becomes fluid (carrying the source's buoyancy and tracer 1), and a new inflow particle takes
//! its place one buffer depth lower, so the lattice stays regular and each lattice column injects one
//! particle every dx/w0: the rate is exact by construction, and fluid never appears in occupied space.
//! The buffer is a pipe at the pressure of the base around it: every step each inflow particle gets the
//! density of the ambient at rest at its height (`cpu::ambient::AmbientDensity`) plus the base's excess, the
//! mean of rho - rho_ambient(z) over the base's top layer of fixed particles ([`base_excess`]), and the
//! rates pass gives inflow particles no density rate. (Before, new inflow particles started at rho0, a
//! pressure deficit of rho0 g H below the hydrostatic base beside them, and continuity with the base
//! compressed the buffer's edge columns: in the quick 2-D jet the buffer held p = -1.1 at its centre and
//! +15 at its edges against the ambient's 0.75, with rho0 w0^2 = 1.) The excess matters where the load on
//! the base grows: a source lifts a stratified ambient, so the fluid at a given height grows heavier
//! than the initial profile, and a buffer held at that profile falls short of the pressure on the slot;
//! in the long strong-stratification stress case (N W/w0 = 5) fluid was pushed 0.09 dx back into the
//! buffer at t = 8 (docs/stability.md). The excess is measured at the end of each step, with the time
//! step's reduction, and used by the next step's injection (the GPU twin reads it at the same point).
//! Particles that cross the top of the domain (an open top) are removed.

use super::particles::Particles;
use crate::real::{Real, Vector};
use crate::scene::Case;
use crate::step::layout::{FIXED, FLUID, INFLOW, OUTLET};

/// The predicted values that travel with each particle between the prediction and the rates pass.
#[derive(Clone, Debug, Default)]
pub struct Predicted<T, const D: usize> {
    pub vel: Vec<Vector<T, D>>,
    pub rho: Vec<T>,
    pub scalars: Vec<T>,
}

impl<T: Copy, const D: usize> Predicted<T, D> {
    /// Keeps the values of the particles for which `keep` is true, in order (as `Particles::retain`).
    pub fn retain(&mut self, scalar_count: usize, keep: &[bool]) {
        let mut it = keep.iter();
        self.vel.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.rho.retain(|_| *it.next().unwrap());
        super::particles::retain_strided(&mut self.scalars, scalar_count, keep);
    }
}

/// The inflow buffer's geometry and the state of the particles it creates.
#[derive(Clone, Debug)]
pub struct Inflow<T, const D: usize> {
    /// Height of the top of the base, where inflow particles become fluid.
    pub top: T,
    /// Buffer depth (the base's thickness): a replacement starts this far below.
    pub depth: T,
    pub velocity: Vector<T, D>,
    /// The ambient's density at rest against height, which the buffer carries.
    pub ambient: crate::cpu::ambient::AmbientDensity,
    /// Scalar record of injected fluid (buoyancy b0, tracer 1).
    pub scalars: Vec<T>,
    /// The base's excess density over the ambient's at rest ([`base_excess`]), which the buffer adds.
    pub excess: T,
    /// The lowest height of the base's top layer, one particle spacing below its top.
    pub layer_bottom: T,
}

impl<T: Real, const D: usize> Inflow<T, D> {
    pub fn new(case: &Case, scalars: crate::step::Scalars) -> Option<Self> {
        let src = case.source.as_ref()?;
        let v = D - 1;
        let mut record = vec![T::ZERO; scalars.count()];
        if let Some(b) = scalars.buoyancy {
            record[b] = T::from_f64(src.buoyancy);
        }
        if let Some(c) = scalars.tracer {
            record[c] = T::ONE;
        }
        Some(Inflow {
            top: T::from_f64(case.lo[v]),
            depth: T::from_f64(case.base_depth()),
            velocity: std::array::from_fn(|k| if k == v { T::from_f64(src.velocity) } else { T::ZERO }),
            ambient: crate::cpu::ambient::AmbientDensity::new(case),
            scalars: record,
            excess: T::ZERO,
            layer_bottom: T::from_f64(case.lo[v] - case.dx),
        })
    }

    /// The buffer's density at height z.
    fn density(&self, z: T) -> T {
        T::from_f64(self.ambient.at(z.to_f64())) + self.excess
    }
}

/// The mean of rho - rho_ambient(z) over the fixed particles of the base's top layer (0 if it has none),
/// summed in f64 in storage order: the pressure the base stands at, above the ambient's at rest.
pub fn base_excess<T: Real, const D: usize>(s: &Particles<T, D>, inflow: &Inflow<T, D>) -> T {
    let v = D - 1;
    let (mut sum, mut count) = (0.0f64, 0usize);
    for i in 0..s.len() {
        let z = s.pos[i][v];
        if s.kind[i] == FIXED && z >= inflow.layer_bottom {
            sum += s.rho[i].to_f64() - inflow.ambient.at(z.to_f64());
            count += 1;
        }
    }
    T::from_f64(if count > 0 { sum / count as f64 } else { 0.0 })
}

/// Whether a particle of this kind is removed when it reaches the open top.
#[inline]
pub fn leaves_at_top(kind: u8) -> bool {
    kind == FLUID || kind == OUTLET
}

/// Converts the inflow particles above the base into fluid, refills the buffer below and gives every
/// other inflow particle the buffer's density at its height (`Inflow::density`); returns how many became fluid. An inflow
/// particle keeps its id for the whole run (the replacement takes it), and the particle that becomes
/// fluid gets a new id, from `next_id` on in the order of the inflow ids: the ids do not depend on the
/// order the particles are stored in, so the GPU twin (shaders/inject.wgsl) gives every particle the
/// same id. `crossing` is scratch space; `numbering` places them among every rank's ([`Numbering`]).
pub fn inject<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    inflow: &Inflow<T, D>,
    next_id: &mut u64,
    crossing: &mut Vec<(u64, usize)>,
    numbering: Numbering,
) -> usize {
    let v = D - 1;
    crossing.clear();
    for i in 0..s.len() {
        if s.kind[i] != INFLOW {
            continue;
        }
        if s.pos[i][v] >= inflow.top {
            crossing.push((s.id[i], i));
        } else {
            let rho = inflow.density(s.pos[i][v]);
            s.rho[i] = rho;
            pred.rho[i] = rho;
        }
    }
    crossing.sort_unstable();
    let (place, total) = numbering(crossing);
    for (&(inflow_id, i), &rank) in crossing.iter().zip(&place) {
        s.kind[i] = FLUID;
        s.id[i] = *next_id + rank;
        let mut x = s.pos[i];
        x[v] -= inflow.depth;
        let mass = s.mass[i];
        let rho = inflow.density(x[v]);
        s.push_with_id(x, inflow.velocity, rho, mass, INFLOW, inflow_id);
        let first = s.scalars.len() - s.scalar_count;
        s.scalars[first..].copy_from_slice(&inflow.scalars);
        pred.vel.push(inflow.velocity);
        pred.rho.push(rho);
        pred.scalars.extend_from_slice(&inflow.scalars);
    }
    *next_id += total;
    crossing.len()
}

/// Numbers particles that cross a buffer's face, given sorted by their own ids, among all that cross
/// this step on every rank: each one's place in the order of those ids, and how many cross in all.
pub type Numbering<'a> = &'a dyn Fn(&[(u64, usize)]) -> (Vec<u64>, u64);

/// One rank's numbering: the crossing particles in their own order.
pub fn number_alone(crossing: &[(u64, usize)]) -> (Vec<u64>, u64) {
    ((0..crossing.len() as u64).collect(), crossing.len() as u64)
}

/// Over ranks: the crossing ids of every rank, and each of this rank's place among all of them.
pub fn number_over_ranks(ranks: &crate::ranks::Ranks, crossing: &[(u64, usize)]) -> (Vec<u64>, u64) {
    let mine: Vec<u64> = crossing.iter().map(|c| c.0).collect();
    let mut all: Vec<u64> = ranks.gather_lists(&mine).concat();
    all.sort_unstable();
    (mine.iter().map(|id| all.partition_point(|a| a < id) as u64).collect(), all.len() as u64)
}

/// Removes the fluid and outlet particles at or above `top`; returns how many.
pub fn remove<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    top: T,
    keep: &mut Vec<bool>,
) -> usize {
    let v = D - 1;
    keep.clear();
    keep.extend(s.pos.iter().zip(&s.kind).map(|(x, &k)| !leaves_at_top(k) || x[v] < top));
    let removed = keep.iter().filter(|&&k| !k).count();
    if removed > 0 {
        s.retain(keep);
        pred.retain(s.scalar_count, keep);
    }
    removed
}
