//! Stages `inject` and `remove`: the source's inflow buffer and the open top.
//!
//! The buffer is the part of the base inside the source's slot or disc: a lattice of inflow particles
//! moving up at the inflow speed w0, unaffected by forces. An inflow particle that crosses the top of
//! the base becomes fluid (carrying the source's buoyancy and tracer 1), and a new inflow particle takes
//! its place one buffer depth lower, so the lattice stays regular and each lattice column injects one
//! particle every dx/w0: the rate is exact by construction, and fluid never appears in occupied space.
//! The buffer is a pipe at the ambient's pressure: every step each inflow particle gets the density of
//! the ambient at rest at its height (`init::AmbientDensity`), so the jet leaves the base at the
//! ambient's pressure, and the rates pass gives inflow particles no density rate. (Before, new inflow
//! particles started at rho0, a pressure deficit of rho0 g H below the hydrostatic base beside them,
//! and continuity with the base compressed the buffer's edge columns: in the quick 2-D jet the buffer
//! held p = -1.1 at its centre and +15 at its edges against the ambient's 0.75, with rho0 w0^2 = 1.)
//! Particles that cross the top of the domain (an open top) are removed.

use super::particles::{FLUID, INFLOW, Particles};
use crate::real::{Real, Vector};
use crate::scene::Case;

/// The predicted values that travel with each particle between the prediction and the rates pass.
#[derive(Clone, Debug, Default)]
pub struct Predicted<T, const D: usize> {
    pub vel: Vec<Vector<T, D>>,
    pub rho: Vec<T>,
    pub scalars: Vec<T>,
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
    pub ambient: crate::init::AmbientDensity,
    /// Scalar record of injected fluid (buoyancy b0, tracer 1).
    pub scalars: Vec<T>,
}

impl<T: Real, const D: usize> Inflow<T, D> {
    pub fn new(case: &Case, scalars: super::particles::Scalars) -> Option<Self> {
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
            ambient: crate::init::AmbientDensity::new(case),
            scalars: record,
        })
    }
}

/// Converts the inflow particles above the base into fluid, refills the buffer below and gives every
/// other inflow particle the ambient's density at its height; returns how many became fluid. An inflow
/// particle keeps its id for the whole run (the replacement takes it), and the particle that becomes
/// fluid gets a new id, from `next_id` on in the order of the inflow ids: the ids do not depend on the
/// order the particles are stored in, so the GPU twin (shaders/inject.wgsl) gives every particle the
/// same id. `crossing` is scratch space.
pub fn inject<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    inflow: &Inflow<T, D>,
    next_id: &mut u64,
    crossing: &mut Vec<(u64, usize)>,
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
            let rho = T::from_f64(inflow.ambient.at(s.pos[i][v].to_f64()));
            s.rho[i] = rho;
            pred.rho[i] = rho;
        }
    }
    crossing.sort_unstable();
    for (rank, &(inflow_id, i)) in crossing.iter().enumerate() {
        s.kind[i] = FLUID;
        s.id[i] = *next_id + rank as u64;
        let mut x = s.pos[i];
        x[v] -= inflow.depth;
        let mass = s.mass[i];
        let rho = T::from_f64(inflow.ambient.at(x[v].to_f64()));
        s.push_with_id(x, inflow.velocity, rho, mass, INFLOW, inflow_id);
        let first = s.scalars.len() - s.scalar_count;
        s.scalars[first..].copy_from_slice(&inflow.scalars);
        pred.vel.push(inflow.velocity);
        pred.rho.push(rho);
        pred.scalars.extend_from_slice(&inflow.scalars);
    }
    *next_id += crossing.len() as u64;
    crossing.len()
}

/// Removes the fluid particles at or above `top`; returns how many.
pub fn remove<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    top: T,
    keep: &mut Vec<bool>,
) -> usize {
    let v = D - 1;
    keep.clear();
    keep.extend(s.pos.iter().zip(&s.kind).map(|(x, &k)| k != FLUID || x[v] < top));
    let removed = keep.iter().filter(|&&k| !k).count();
    if removed > 0 {
        s.retain(keep);
        let mut it = keep.iter();
        pred.vel.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        pred.rho.retain(|_| *it.next().unwrap());
        super::particles::retain_strided(&mut pred.scalars, s.scalar_count, keep);
    }
    removed
}
