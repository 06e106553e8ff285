//! Stage `control`: the reductions over the particles after a step that the step guard and the next
//! time step need (GPU twin shaders/control.wgsl; the guard itself is `step::guard::check`).

use super::particles::{Particles, Rates};
use crate::real::{Real, Vector, dot};
use crate::step::guard::{Locate, NonFinite, Particle, Reduction};
use crate::step::layout::{FIXED, FLUID};
use rayon::prelude::*;

/// One pass over the particles: the largest speed, acceleration and density, the fluid's largest
/// departure from rho0, and the lowest slot of a fluid particle outside `guard_box` and of a non-finite
/// value (max ignores NaN, so finiteness is tested on its own).
pub fn control<T: Real, const D: usize>(
    s: &Particles<T, D>,
    rates: &Rates<T, D>,
    guard_box: &(Vector<T, D>, Vector<T, D>),
    rho0: f64,
) -> Reduction {
    let inv_rho0 = 1.0 / rho0;
    let (box_lo, box_hi) = guard_box;
    type Partial = (f64, f64, f64, (f64, usize), Option<usize>, Option<usize>);
    let (v2, a2, rho_max, (dev, dev_i), outside, non_finite): Partial = (0..s.len())
        .into_par_iter()
        .with_min_len(4096)
        .map(|i| {
            let v2 = dot(&s.vel[i], &s.vel[i]);
            let a2 = dot(&rates.acc[i], &rates.acc[i]);
            let rho = s.rho[i].to_f64();
            let fluid = s.kind[i] == FLUID;
            let positioned = s.pos[i].iter().all(|x| x.is_finite());
            let outside = fluid && positioned && (0..D).any(|k| s.pos[i][k] < box_lo[k] || s.pos[i][k] > box_hi[k]);
            let finite = v2.is_finite() && a2.is_finite() && rho.is_finite() && positioned;
            // Inflow particles move too: their speed enters the acoustic limit.
            let (v2, a2) = if s.kind[i] != FIXED { (v2.to_f64(), a2.to_f64()) } else { (0.0, 0.0) };
            let dev = if fluid { (rho * inv_rho0 - 1.0).abs() } else { 0.0 };
            (v2, a2, rho, (dev, i), outside.then_some(i), (!finite).then_some(i))
        })
        .reduce(
            || (0.0, 0.0, 0.0, (0.0, 0), None, None),
            |a, b| {
                (
                    a.0.max(b.0),
                    a.1.max(b.1),
                    a.2.max(b.2),
                    if b.3.0 > a.3.0 { b.3 } else { a.3 },
                    a.4.or(b.4),
                    a.5.or(b.5),
                )
            },
        );
    let which = |i: usize| {
        if !s.pos[i].iter().all(|x| x.is_finite()) {
            NonFinite::Position
        } else if !s.rho[i].is_finite() {
            NonFinite::Density
        } else if !dot(&s.vel[i], &s.vel[i]).is_finite() {
            NonFinite::Velocity
        } else {
            NonFinite::Acceleration
        }
    };
    Reduction {
        max_speed_sq: v2,
        max_accel_sq: a2,
        max_density: rho_max,
        max_density_deviation: dev,
        deviation_slot: Some(dev_i),
        outside,
        non_finite: non_finite.map(|i| (i, which(i))),
        slots_needed: 0,
        slots: s.len() as u64,
    }
}

/// The particle a guard's stop names, from the CPU's arrays.
pub fn locate<T: Real, const D: usize>(s: &Particles<T, D>, rho0: f64, at: Locate) -> Particle {
    let deviation = |i: usize| (s.rho[i].to_f64() / rho0 - 1.0).abs();
    let slot = match at {
        Locate::Slot(i) => i,
        Locate::LargestDensityDeviation => (0..s.len())
            .filter(|&i| s.kind[i] == FLUID)
            .max_by(|&i, &j| deviation(i).total_cmp(&deviation(j)))
            .unwrap_or(0),
    };
    Particle {
        id: s.id[slot],
        position: s.pos[slot].iter().map(|x| x.to_f64()).collect(),
        density: s.rho[slot].to_f64(),
    }
}
