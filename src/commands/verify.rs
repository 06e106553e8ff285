//! Verification problems with analytic answers, shared by the tests and the accuracy-cost sweeps.

use crate::cpu::bin::bin;
use crate::cpu::grid::Grid;
use crate::cpu::scan::scan;
use crate::cpu::scatter::scatter_order;
use crate::init::lattice;
use crate::kernel::{Kernel, KernelKind};
use crate::real::{Vector, dot};
use std::f64::consts::PI;

/// Particles on the periodic unit box, n per axis, optionally perturbed (fraction of dx, uniform).
pub struct PeriodicLattice<const D: usize> {
    pub pos: Vec<Vector<f64, D>>,
    pub dx: f64,
}

impl<const D: usize> PeriodicLattice<D> {
    pub fn new(n: usize, perturbation: f64, seed: u64) -> Self {
        let dx = 1.0 / n as f64;
        let mut pos = lattice::<D>(&[0.0; D], &[n; D], dx);
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut uniform = || {
            // xorshift64*: enough for a reproducible perturbation.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        if perturbation > 0.0 {
            for x in pos.iter_mut() {
                for c in x.iter_mut() {
                    *c = (*c + perturbation * dx * uniform()).rem_euclid(1.0);
                }
            }
        }
        PeriodicLattice { pos, dx }
    }

    /// Calls f(i, j, x_i - x_j) for every pair within the kernel support (periodic images included),
    /// i == j included.
    pub fn for_each_pair(&self, kernel: &Kernel<f64>, mut f: impl FnMut(usize, usize, Vector<f64, D>)) {
        let grid = Grid::<f64, D>::new(&[0.0; D], &[1.0; D], &[true; D], kernel.support());
        let n = self.pos.len();
        let mut cell = vec![0u32; n];
        let mut count = vec![0u32; grid.cell_count()];
        let mut start = vec![0u32; grid.cell_count() + 1];
        let mut next = vec![0u32; grid.cell_count()];
        let mut order = vec![0u32; n];
        bin(&grid, &self.pos, &mut cell, &mut count);
        scan(&count, &mut start);
        scatter_order(&cell, &start, &mut next, &mut order);
        for i in 0..n {
            grid.for_each_neighbour_run(&grid.coords(&self.pos[i]), |first, last, shift| {
                for &j in &order[start[first] as usize..start[last + 1] as usize] {
                    let j = j as usize;
                    let r: Vector<f64, D> = std::array::from_fn(|k| self.pos[i][k] - self.pos[j][k] - shift[k]);
                    if dot(&r, &r) < kernel.support_sq {
                        f(i, j, r);
                    }
                }
            });
        }
    }
}

/// The seed's Figure 3 test: SPH interpolation sum_j V_j f_j W_ij of f = prod_k sin(2 pi x_k) on the
/// periodic unit box with n particles per axis; returns the largest error over the particles.
pub fn interpolation_error<const D: usize>(
    kind: KernelKind,
    n: usize,
    h_over_dx: f64,
    perturbation: f64,
    seed: u64,
) -> f64 {
    let lat = PeriodicLattice::<D>::new(n, perturbation, seed);
    let kernel = Kernel::<f64>::new(kind, h_over_dx * lat.dx, D);
    let field = |x: &Vector<f64, D>| x.iter().map(|c| (2.0 * PI * c).sin()).product::<f64>();
    let volume = lat.dx.powi(D as i32);
    let mut interp = vec![0.0; lat.pos.len()];
    lat.for_each_pair(&kernel, |i, j, r| interp[i] += volume * field(&lat.pos[j]) * kernel.value(dot(&r, &r).sqrt()));
    lat.pos.iter().zip(&interp).map(|(x, v)| (v - field(x)).abs()).fold(0.0, f64::max)
}

/// One row of the Taylor-Green error table.
#[derive(Clone, Copy, Debug)]
pub struct TaylorGreenRow {
    pub time: f64,
    /// |max|u| - U(t)| / U(t).
    pub amplitude_error: f64,
    /// sum_i |u_i - u_exact(x_i)| / sum_i |u_exact(x_i)|.
    pub l1_error: f64,
    /// PySPH's l1 (its examples/taylor_green.py): sum_i ||u_i| - |u_exact(x_i)|| / sum_i |u_exact(x_i)|,
    /// of the speeds, so blind to a wrong direction; given for the side-by-side with PySPH.
    pub speed_l1_error: f64,
    /// sum_i |u_i|^2 / sum_i |u_exact(x_i)|^2 - 1, signed (equal masses): below zero the vortex decays
    /// too fast, above too slowly.
    pub energy_error: f64,
}

/// The errors of a Taylor-Green state at time t against the analytic field: (|max|u| - U(t)| / U(t),
/// sum_i |u_i - u_exact(x_i)| / sum_i |u_exact(x_i)|, |.| summed over the components). The first is one
/// particle's statistic and, on a shifted run, as sensitive to round-off as that particle's path
/// (docs/verification.md); the L1 error averages over all particles.
pub fn taylor_green_state_errors(
    case: &crate::scene::Case,
    states: impl Iterator<Item = ([f64; 2], [f64; 2])>,
    t: f64,
) -> (f64, f64) {
    let e = taylor_green_all_errors(case, states, t);
    (e.amplitude_error, e.l1_error)
}

/// All three errors of a Taylor-Green state at time t (`TaylorGreenRow`).
pub fn taylor_green_all_errors(
    case: &crate::scene::Case,
    states: impl Iterator<Item = ([f64; 2], [f64; 2])>,
    t: f64,
) -> TaylorGreenRow {
    use crate::init::{taylor_green, taylor_green_amplitude};
    let u_exact = taylor_green_amplitude(case, t);
    let amp = u_exact / case.profile_velocity;
    let (mut max_speed, mut num, mut den, mut speed_num, mut speed_den) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    let (mut energy, mut exact_energy) = (0.0, 0.0);
    for (x, u) in states {
        let (u0, _) = taylor_green(case, x[0], x[1]);
        let exact = [u0[0] * amp, u0[1] * amp];
        let speed = (u[0] * u[0] + u[1] * u[1]).sqrt();
        let exact_speed = (exact[0] * exact[0] + exact[1] * exact[1]).sqrt();
        max_speed = max_speed.max(speed);
        num += (u[0] - exact[0]).abs() + (u[1] - exact[1]).abs();
        den += exact[0].abs() + exact[1].abs();
        speed_num += (speed - exact_speed).abs();
        speed_den += exact_speed;
        energy += speed * speed;
        exact_energy += exact_speed * exact_speed;
    }
    TaylorGreenRow {
        time: t,
        amplitude_error: (max_speed - u_exact).abs() / u_exact,
        l1_error: num / den,
        speed_l1_error: speed_num / speed_den,
        energy_error: energy / exact_energy - 1.0,
    }
}

/// Runs a Taylor-Green scene and measures its errors against the analytic decay at the given times.
pub fn taylor_green_errors(
    case: &crate::scene::Case,
    times: &[f64],
) -> Result<Vec<TaylorGreenRow>, crate::step::BlowUp> {
    use crate::init::initial_particles;
    let mut s = crate::cpu::Solver::<f64, 2>::new(case, initial_particles::<f64, 2>(case))?;
    let mut rows = Vec::new();
    for &t in times {
        s.advance_to(t)?;
        let states = s.state.pos.iter().zip(&s.state.vel).map(|(x, u)| ([x[0], x[1]], [u[0], u[1]]));
        rows.push(taylor_green_all_errors(case, states, t));
    }
    Ok(rows)
}
