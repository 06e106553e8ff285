//! Stages `outlet_transfer` and `outlet`: an open outlet under the top of the domain.
//!
//! A sponge under a free-surface top lets only the source's own volume flux out: a plume arrives at
//! the top with many times Q0 (entrained ambient), so the rest turns over and fills the box, and the
//! plume entrains its own outflow (a filling box, docs/validation.md). The outlet is a buffer of
//! particles in the top `depth` of the domain, [H - d, H), through which the flow leaves and enters on
//! its own. The buffer's particles are not moved by forces: each step they take the velocity of the
//! fluid one smoothing length below the buffer's bottom, straight under them (a zero normal gradient of
//! velocity, sampled by a Shepard-normalised kernel sum over fluid particles), and the density of the
//! ambient at rest at their height (a pressure outlet, hydrostatic), as the open boundaries of Tafuni,
//! Domínguez, Vacondio & Crespo 2018 (Comput. Methods Appl. Mech. Eng. 342, 604) prescribe velocity and
//! pressure in their buffers, here with the zeroth-order (Shepard) extrapolation. They move along the
//! vertical only (the horizontal velocity enters the fluid's neighbour sums, not the drift), and every
//! particle on one vertical line samples the same point, so each vertical line of the buffer moves
//! rigidly and passes on exactly what enters it. (Sampling each particle's mirror image instead, and
//! moving it horizontally too, let the buffer's lines converge and stretch: the quick plume's buffer
//! grew by 9 % and the fluid in the box by 2.7 % between t = 5 and 10.) Transfers, after the drift:
//! - a fluid particle that rises to the buffer's bottom joins the buffer (keeping its id, mass and
//!   scalars: an outflowing particle carries its buoyancy and tracer out);
//! - a buffer particle above the top is removed (`inject::remove`);
//! - a buffer particle that descends below the buffer's bottom becomes fluid, and a new buffer particle
//!   takes its place one buffer depth higher with its mass and velocity, the ambient's scalars (b = 0,
//!   tracer 0) and a new id (from `next_id`, in the order of the crossing particles' ids). Where the
//!   flow comes down, the buffer so repeats its own pattern and ambient fluid enters at the rate the
//!   flow draws it in, without appearing in occupied space;
//! - unless a buffer particle already lies within half a particle spacing of the replacement's place:
//!   then none is made. Where the flow at the bottom swings up and down, a particle that came out of
//!   the buffer rises back into it while its replacement is still there, and the next time it comes out
//!   its replacement would land on the first one: buffer particles feel no pressure to push such twins
//!   apart, so the pile grew by one each swing and came out into the box as one heavy particle (the
//!   long fast_jet stress case: 17 buffer particles within 0.13 dx, then a fluid particle beside them
//!   driven to 3 w0 and 43 % below rho0 at t = 1.79, docs/stability.md).
//! Scalars are upwinded: where the buffer's velocity points down, what it passes into the box is
//! ambient fluid coming in from above, so the `outlet` stage gives those particles the ambient's
//! scalars (b = 0, tracer 0). (Keeping the scalars they had let plume fluid that had risen into the
//! buffer come back down beside the meandering plume: in the quick plume the tracer flux at z = 1.1
//! was 1.35 Q0.)
//! Buffer particles take part in continuity, pressure, viscosity and diffusion as neighbours of the
//! fluid, with no rates of their own (`rates`: no acceleration, density rate or scalar rates).

use super::grid::Grid;
use super::inject::Predicted;
use super::particles::Particles;
use crate::kernel::Kernel;
use crate::real::{Real, Vector, dot};
use crate::scene::Case;
use crate::step::layout::{FLUID, OUTLET};
use rayon::prelude::*;

/// The outlet's geometry and the ambient density its particles carry.
#[derive(Clone, Debug)]
pub struct Outlet<T> {
    /// The buffer's bottom H - d, where fluid joins it.
    pub bottom: T,
    /// Height where the buffer samples the fluid's velocity: one smoothing length below its bottom.
    pub sample_height: T,
    /// Buffer depth d: a replacement starts this far above the particle that left.
    pub depth: T,
    /// Squared clearance, (dx/2)^2: no replacement is made closer than this to a buffer particle.
    pub clearance_sq: T,
    pub ambient: crate::cpu::ambient::AmbientDensity,
}

impl<T: Real> Outlet<T> {
    pub fn new(case: &Case) -> Option<Self> {
        let o = case.effects.outlet?;
        let v = case.vertical();
        Some(Outlet {
            bottom: T::from_f64(case.hi[v] - o.depth),
            sample_height: T::from_f64(case.hi[v] - o.depth - case.h),
            depth: T::from_f64(o.depth),
            clearance_sq: T::from_f64(0.25 * case.dx * case.dx),
            ambient: crate::cpu::ambient::AmbientDensity::new(case),
        })
    }

    fn density(&self, z: T) -> T {
        T::from_f64(self.ambient.at(z.to_f64()))
    }
}

/// What one transfer did: particles that entered as new buffer particles, and their mass.
#[derive(Clone, Copy, Debug, Default)]
pub struct Entered {
    pub count: usize,
    pub mass: f64,
}

/// Moves particles across the buffer's bottom (module notes); `crossing` is scratch space. `grid` and
/// `start` are the last sort's, which the particles' first indices still follow (injection since has
/// only appended inflow particles, far below).
pub fn outlet_transfer<T: Real, const D: usize>(
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    outlet: &Outlet<T>,
    (grid, start): (&Grid<T, D>, &[u32]),
    next_id: &mut u64,
    crossing: &mut Vec<(u64, usize)>,
    numbering: super::inject::Numbering,
) -> Entered {
    let v = D - 1;
    crossing.clear();
    for i in 0..s.len() {
        let below = s.pos[i][v] < outlet.bottom;
        if s.kind[i] == FLUID && !below {
            s.kind[i] = OUTLET;
        } else if s.kind[i] == OUTLET && below {
            let mut x = s.pos[i];
            x[v] += outlet.depth;
            if occupied(s, outlet, grid, start, &x) {
                s.kind[i] = FLUID;
            } else {
                crossing.push((s.id[i], i));
            }
        }
    }
    crossing.sort_unstable();
    let (place, total) = numbering(crossing);
    let mut mass = 0.0;
    for (&(_, i), &rank) in crossing.iter().zip(&place) {
        s.kind[i] = FLUID;
        let mut x = s.pos[i];
        x[v] += outlet.depth;
        let (vel, m) = (s.vel[i], s.mass[i]);
        let rho = outlet.density(x[v]);
        s.push_with_id(x, vel, rho, m, OUTLET, *next_id + rank);
        pred.vel.push(vel);
        pred.rho.push(rho);
        // The ambient's scalars (0), as `push_with_id` gave the state.
        pred.scalars.extend(std::iter::repeat_n(T::ZERO, s.scalar_count));
        mass += m.to_f64();
    }
    *next_id += total;
    Entered { count: crossing.len(), mass }
}

/// Whether a buffer particle lies within the clearance of `x`. Buffer particles are those at or above
/// the bottom that are fluid or buffer before this step's transfers, a test the transfers do not change
/// (what joins is at the bottom, what leaves below it), so the GPU twin, run in parallel, agrees.
fn occupied<T: Real, const D: usize>(
    s: &Particles<T, D>,
    outlet: &Outlet<T>,
    grid: &Grid<T, D>,
    start: &[u32],
    x: &Vector<T, D>,
) -> bool {
    let v = D - 1;
    grid.neighbour_runs(&grid.coords(x)).as_slice().iter().any(|&(first, last, shift)| {
        (start[first] as usize..start[last + 1] as usize).any(|j| {
            let r: Vector<T, D> = std::array::from_fn(|k| x[k] - shift[k] - s.pos[j][k]);
            (s.kind[j] == FLUID || s.kind[j] == OUTLET)
                && s.pos[j][v] >= outlet.bottom
                && dot(&r, &r) < outlet.clearance_sq
        })
    })
}

/// The inputs of the `outlet` stage, in cell order after the sort.
pub struct OutletInput<'a, T: Real, const D: usize> {
    pub outlet: &'a Outlet<T>,
    pub kernel: &'a Kernel<T>,
    pub grid: &'a Grid<T, D>,
    pub start: &'a [u32],
}

/// Gives every buffer particle the fluid's predicted velocity one smoothing length below the buffer,
/// straight under it (Shepard-normalised over fluid neighbours; kept as it was where no fluid is in
/// reach), and the ambient's density at its height, in the state and in the predicted values; where
/// that velocity points down, the ambient's scalars too (0). `scratch` is reused.
pub fn outlet<T: Real, const D: usize>(
    input: &OutletInput<'_, T, D>,
    s: &mut Particles<T, D>,
    pred: &mut Predicted<T, D>,
    scratch: &mut Vec<(usize, Vector<T, D>)>,
) {
    let OutletInput { outlet, kernel, grid, start } = *input;
    let v = D - 1;
    let support_sq = kernel.support() * kernel.support();
    let (pos, kind, mass) = (&s.pos, &s.kind, &s.mass);
    let (fluid_vel, fluid_rho) = (&pred.vel, &pred.rho);
    let sample = |i: usize| -> Vector<T, D> {
        let mut x = pos[i];
        x[v] = outlet.sample_height;
        let (mut weight, mut sum) = (T::ZERO, [T::ZERO; D]);
        for &(first, last, shift) in grid.neighbour_runs(&grid.coords(&x)).as_slice() {
            for j in start[first] as usize..start[last + 1] as usize {
                if kind[j] != FLUID {
                    continue;
                }
                let r: Vector<T, D> = std::array::from_fn(|k| x[k] - shift[k] - pos[j][k]);
                let r2 = dot(&r, &r);
                if r2 >= support_sq {
                    continue;
                }
                let w = kernel.value(r2.sqrt()) * mass[j] / fluid_rho[j];
                weight += w;
                for k in 0..D {
                    sum[k] += w * fluid_vel[j][k];
                }
            }
        }
        if weight > T::ZERO { sum.map(|c| c / weight) } else { fluid_vel[i] }
    };
    scratch.clear();
    scratch.par_extend(
        (0..s.len()).into_par_iter().with_min_len(1024).filter(|&i| kind[i] == OUTLET).map(|i| (i, sample(i))),
    );
    let ns = s.scalar_count;
    for &(i, u) in scratch.iter() {
        let rho = outlet.density(s.pos[i][v]);
        s.vel[i] = u;
        pred.vel[i] = u;
        s.rho[i] = rho;
        pred.rho[i] = rho;
        if u[v] < T::ZERO {
            s.scalars[i * ns..(i + 1) * ns].fill(T::ZERO);
            pred.scalars[i * ns..(i + 1) * ns].fill(T::ZERO);
        }
    }
}
