//! Stage `rates`: one neighbour pass giving the density rate (continuity) and the acceleration of every
//! particle. Density comes from the continuity equation, not a summation, so both rates need only the
//! state at the start of the pass and one loop computes them together (the fused pass).
//!
//! For particles i and neighbours j within 2h, with x_ij = x_i - x_j, u_ij = u_i - u_j and
//! grad_i W_ij = F(r) x_ij (F = (dW/dr)/r):
//! - continuity (Monaghan 2005, eq. 4.4): Drho_i/Dt = sum_j m_j u_ij . grad_i W_ij
//! - pressure and artificial viscosity (Monaghan 2005, eqs. 3.11 and 4.1):
//!   Du_i/Dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij, with, where u_ij . x_ij < 0,
//!   Pi_ij = (-alpha c0 mu_ij + beta mu_ij^2) / rho_ij, mu_ij = h u_ij . x_ij / (r^2 + 0.01 h^2), rho_ij the
//!   mean density. The seed study keeps only the beta (anti-penetration) part, so alpha defaults to 0.
//! - viscosity (Morris, Fox & Zhu 1997, eq. 8) for a constant kinematic nu:
//!   Du_i/Dt += sum_j m_j nu (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2) u_ij
//! - scalar diffusion (Cleary & Monaghan 1999, eq. 9, the scalar form of Morris's term) of buoyancy and
//!   tracer, with constant diffusivities kappa:
//!   Dphi_i/Dt = sum_j m_j kappa (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2) (phi_i - phi_j);
//!   the pair terms are antisymmetric, so sum_i m_i phi_i is conserved to round-off among fluid particles.
//!   With a height-dependent eddy viscosity nu(z) = nu0 phi(z) (`effects.viscosity.profile`), a pair
//!   uses the mean of its two particles' values, nu_ij = nu0 (phi_i + phi_j) / 2 (Morris et al.'s
//!   (mu_i + mu_j) form, which keeps the pair terms antisymmetric, so momentum is conserved); scalar
//!   diffusivities derived from nu follow the same phi_ij.
//! - density diffusion (delta-SPH; Molteni & Colagrossi 2009, CPC 180, 861, eq. 12), between fluid
//!   particles only, of the departure rho~ = rho - rho_H from the hydrostatic density of the body force
//!   (Fourtakas et al. 2019, Comput. Fluids 190, 346), or of rho~ = rho - rho0 without the correction:
//!   Drho_i/Dt += delta h c0 sum_j psi_ij . grad_i W_ij m_j / rho_j with psi_ij = 2 (rho~_j - rho~_i)
//!   x_ji / (r^2 + 0.01 h^2). Here x_ji = x_j - x_i = -x_ij (the diffusive sign in this code's
//!   convention) and grad_i W_ij = F x_ij, so the pair term is -2 delta h c0 (rho~_j - rho~_i) F r^2 /
//!   (r^2 + 0.01 h^2) m_j / rho_j; F < 0, so density flows from the denser particle. Multiplied by
//!   V_i = m_i / rho_i the pair terms are antisymmetric: sum_i V_i (Drho_i/Dt)_diffusion = 0 exactly.
//! - body force: the scene's constant acceleration.
//! - shifting gradients (Lind et al. 2012), when the scene shifts particles: grad C (with the tensile
//!   correction), grad rho and grad u, for the shift and its Taylor correction of rho and u.
//! Fixed particles get a density rate (so their pressure holds the fluid up) and zero acceleration.
//! A fixed particle's continuity sum runs over the part of its support that is symmetric about it in
//! the vertical: neighbours no higher above it than its height above the base's floor (the lower edge
//! of the base). The base stands for a solid that continues below, and the source's inflow buffer for
//! a pipe flow that does: a uniform flow up the pipe compresses nothing. Cut by the floor, the support
//! saw the buffer's particles above it streaming away and none coming from below, so the base beside the
//! buffer expanded without bound (density below zero by t = 0.25 in the quick 3-D jet, whose base is
//! only 2h deep; docs/validation.md). The band changes nothing for a particle at least 2h above the
//! floor. Inflow particles get neither rate: their density is the ambient's, set by the `inject` stage.
//! Effects are const generic parameters: a scene without viscosity runs a loop with no viscous code.

use super::grid::Grid;
use super::particles::{FLUID, INFLOW, Neighbour, OUTLET, Rates, ShiftGradients};
use crate::kernel::{CubicSpline, Kernel, KernelKind, Shape, WendlandC2};
use crate::real::{Real, Vector, dot};
use rayon::prelude::*;

/// Parameters of the rates stage, in the working precision.
#[derive(Clone, Copy, Debug)]
pub struct RatesParams<T, const D: usize> {
    pub kernel: Kernel<T>,
    pub c0: T,
    pub av_alpha: T,
    pub av_beta: T,
    pub nu: T,
    pub body_force: Vector<T, D>,
    /// 1 / W(dx), for the tensile correction of the shifting gradient.
    pub inv_w_dx: T,
    /// Diffusivities of the transported scalars, in their record order.
    pub kappa: [T; 2],
    /// Height of the base's floor (its lower edge); very low without a base.
    pub base_floor: T,
    /// A height-dependent eddy viscosity: nu and the diffusivities that follow it are scaled by
    /// phi_ij = (phi(z_i) + phi(z_j)) / 2.
    pub eddy: Option<EddyFactor<T>>,
    /// Which scalar diffusivities follow the eddy viscosity's profile, in record order.
    pub kappa_follows: [bool; 2],
    /// delta h c0 of density diffusion (zero without it).
    pub density_diffusion: T,
}

/// phi(z) = ((z - z_s)^+ / z_v + 1)^p with p = 1/2 or 1 (`scene::EddyProfile`), in the working precision.
#[derive(Clone, Copy, Debug)]
pub struct EddyFactor<T> {
    pub z_source: T,
    pub inv_z_virtual: T,
    /// p = 1/2 (else 1).
    pub square_root: bool,
}

impl<T: Real> EddyFactor<T> {
    pub fn new(p: &crate::scene::EddyProfile) -> Self {
        assert!(p.exponent == 0.5 || p.exponent == 1.0, "eddy profile exponent {}", p.exponent);
        EddyFactor {
            z_source: T::from_f64(p.z_source),
            inv_z_virtual: T::from_f64(1.0 / p.z_virtual),
            square_root: p.exponent == 0.5,
        }
    }

    #[inline(always)]
    pub fn at(&self, z: T) -> T {
        let dz = z - self.z_source;
        let x = T::ONE + if dz > T::ZERO { dz * self.inv_z_virtual } else { T::ZERO };
        if self.square_root { x.sqrt() } else { x }
    }
}

/// Lind et al. (2012), eq. 13: grad C_i = sum_j V_j [1 + R (W_ij / W(dx))^n] grad_i W_ij, R = 0.2, n = 4.
const SHIFT_TENSILE_R: f64 = 0.2;

/// Which terms the pass includes; fixed when the solver is assembled from the scene's effects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Terms {
    pub pressure: bool,
    pub artificial_viscosity: bool,
    pub viscosity: bool,
    /// Gradients for particle shifting (concentration, density, velocity).
    pub shifting: bool,
    /// Transported scalars diffused in the pass (0, 1 or 2).
    pub scalars: usize,
    /// Density diffusion (delta-SPH); only with pressure (the scene validation requires it).
    pub density_diffusion: bool,
}

pub struct RatesInput<'a, T, const D: usize> {
    pub params: &'a RatesParams<T, D>,
    pub grid: &'a Grid<T, D>,
    pub start: &'a [u32],
    /// Particle kinds (fluid or fixed).
    pub kind: &'a [u8],
    /// Every particle's neighbour record (from the `eos` stage), in cell order: the position, and the
    /// velocity and density the pass evaluates the rates with (the leapfrog's predicted values).
    pub neighbours: &'a [Neighbour<T, D>],
    /// Predicted scalars, `Terms::scalars` per particle, in cell order.
    pub scalars: &'a [T],
    /// rho - rho_H per particle (the `eos` stage), in cell order; empty without density diffusion.
    pub diffusion_density: &'a [T],
}

/// Runs the pass specialised for `terms`: each term is a const generic, so the loop a scene runs holds
/// only its own terms.
pub fn rates<T: Real, const D: usize>(terms: Terms, input: &RatesInput<'_, T, D>, out: &mut Rates<T, D>) {
    match input.params.kernel.kind {
        KernelKind::WendlandC2 => rates_for::<T, D, WendlandC2>(terms, input, out),
        KernelKind::CubicSpline => rates_for::<T, D, CubicSpline>(terms, input, out),
    }
}

fn rates_for<T: Real, const D: usize, K: Shape>(terms: Terms, input: &RatesInput<'_, T, D>, out: &mut Rates<T, D>) {
    fn a<T: Real, const D: usize, K: Shape, const P: bool, const DD: bool>(
        t: Terms,
        i: &RatesInput<'_, T, D>,
        o: &mut Rates<T, D>,
    ) {
        if t.artificial_viscosity { b::<T, D, K, P, DD, true>(t, i, o) } else { b::<T, D, K, P, DD, false>(t, i, o) }
    }
    fn b<T: Real, const D: usize, K: Shape, const P: bool, const DD: bool, const AV: bool>(
        t: Terms,
        i: &RatesInput<'_, T, D>,
        o: &mut Rates<T, D>,
    ) {
        if t.viscosity { c::<T, D, K, P, DD, AV, true>(t, i, o) } else { c::<T, D, K, P, DD, AV, false>(t, i, o) }
    }
    fn c<T: Real, const D: usize, K: Shape, const P: bool, const DD: bool, const AV: bool, const V: bool>(
        t: Terms,
        i: &RatesInput<'_, T, D>,
        o: &mut Rates<T, D>,
    ) {
        if t.shifting { d::<T, D, K, P, DD, AV, V, true>(t, i, o) } else { d::<T, D, K, P, DD, AV, V, false>(t, i, o) }
    }
    fn d<
        T: Real,
        const D: usize,
        K: Shape,
        const P: bool,
        const DD: bool,
        const AV: bool,
        const V: bool,
        const S: bool,
    >(
        t: Terms,
        i: &RatesInput<'_, T, D>,
        o: &mut Rates<T, D>,
    ) {
        match t.scalars {
            0 => run::<T, D, K, P, AV, V, S, DD, 0>(i, o),
            1 => run::<T, D, K, P, AV, V, S, DD, 1>(i, o),
            _ => run::<T, D, K, P, AV, V, S, DD, 2>(i, o),
        }
    }
    // Density diffusion is instantiated with pressure only (without pressure density acts on nothing).
    match (terms.pressure, terms.density_diffusion) {
        (true, true) => a::<T, D, K, true, true>(terms, input, out),
        (true, false) => a::<T, D, K, true, false>(terms, input, out),
        (false, _) => a::<T, D, K, false, false>(terms, input, out),
    }
}

fn run<
    T: Real,
    const D: usize,
    K: Shape,
    const PRESSURE: bool,
    const AV: bool,
    const VISC: bool,
    const SHIFT: bool,
    const DD: bool,
    const NS: usize,
>(
    input: &RatesInput<'_, T, D>,
    out: &mut Rates<T, D>,
) {
    let kind = input.kind;
    let body = input.params.body_force;
    let has_body_force = body.iter().any(|&g| g != T::ZERO);
    // Inflow and outlet particles carry the ambient's density (the `inject` and `outlet` stages set
    // it): no density rate.
    let density_rate = |i: usize, d: T| if kind[i] == INFLOW || kind[i] == OUTLET { T::ZERO } else { d };
    let finish = |i: usize, acc: Vector<T, D>| -> Vector<T, D> {
        if kind[i] != FLUID {
            return [T::ZERO; D];
        }
        let mut a = acc;
        if has_body_force {
            for k in 0..D {
                a[k] += body[k];
            }
        }
        a
    };
    // Scalar rates are written through a raw view so each branch below stays one zipped iterator.
    let dscalar = SyncSlice(out.dscalar.as_mut_ptr(), out.dscalar.len());
    let store = |i: usize, ds: [T; NS]| dscalar.store(i, &ds);
    let pairs = out.acc.par_iter_mut().zip(out.drho.par_iter_mut());
    if SHIFT {
        pairs.zip(out.shift.par_iter_mut()).enumerate().with_min_len(256).for_each(|(i, ((acc, drho), shift))| {
            let (d, a, ds) = particle_rates::<T, D, K, PRESSURE, AV, VISC, SHIFT, DD, NS>(i, input, Some(shift));
            *drho = density_rate(i, d);
            *acc = finish(i, a);
            store(i, ds);
        });
    } else {
        pairs.enumerate().with_min_len(256).for_each(|(i, (acc, drho))| {
            let (d, a, ds) = particle_rates::<T, D, K, PRESSURE, AV, VISC, SHIFT, DD, NS>(i, input, None);
            *drho = density_rate(i, d);
            *acc = finish(i, a);
            store(i, ds);
        });
    }
}

/// A raw mutable slice shared across the rayon workers, each writing its own particle's records.
#[derive(Clone, Copy)]
struct SyncSlice<T>(*mut T, usize);
unsafe impl<T: Send> Send for SyncSlice<T> {}
unsafe impl<T: Send> Sync for SyncSlice<T> {}

impl<T: Copy> SyncSlice<T> {
    /// Writes record i (records.len() values) of the slice.
    fn store(&self, i: usize, record: &[T]) {
        let n = record.len();
        if n == 0 {
            return;
        }
        assert!(i * n + n <= self.1);
        // SAFETY: in bounds (asserted); record i is written by the one worker that owns particle i.
        unsafe { std::ptr::copy_nonoverlapping(record.as_ptr(), self.0.add(i * n), n) };
    }
}

#[inline(always)]
fn particle_rates<
    T: Real,
    const D: usize,
    K: Shape,
    const PRESSURE: bool,
    const AV: bool,
    const VISC: bool,
    const SHIFT: bool,
    const DD: bool,
    const NS: usize,
>(
    i: usize,
    input: &RatesInput<'_, T, D>,
    shift_out: Option<&mut ShiftGradients<T, D>>,
) -> (T, Vector<T, D>, [T; NS]) {
    let RatesInput { params, grid, start, kind, neighbours, scalars, diffusion_density } = *input;
    let kernel = &params.kernel;
    let h = kernel.h;
    let eps_h2 = T::from_f64(0.01) * h * h;
    let me = &neighbours[i];
    let (xi, vi, rho_i, p_term_i) = (me.pos, me.vel, me.rho, me.p_term);
    let fluid_i = kind[i] == FLUID;
    let mut drho = T::ZERO;
    let mut acc = [T::ZERO; D];
    let mut sh = ShiftGradients::<T, D>::default();
    let mut ds = [T::ZERO; NS];
    let phi_i: [T; NS] = std::array::from_fn(|s| scalars[i * NS + s]);
    let eddy_i = params.eddy.map(|e| e.at(xi[D - 1]));
    let rho_dd_i = if DD { diffusion_density[i] } else { T::ZERO };
    let mut dd = T::ZERO;
    let cell = grid.coords(&xi);
    for &(first, last, shift) in grid.neighbour_runs(&cell).as_slice() {
        let (a, b) = (start[first] as usize, start[last + 1] as usize);
        let xi_shifted: Vector<T, D> = std::array::from_fn(|k| xi[k] - shift[k]);
        for (o, nj) in neighbours[a..b].iter().enumerate() {
            let mut r = [T::ZERO; D];
            for k in 0..D {
                r[k] = xi_shifted[k] - nj.pos[k];
            }
            let r2 = dot(&r, &r);
            if r2 >= kernel.support_sq || a + o == i {
                continue;
            }
            let f = kernel.gradient_factor_of::<K>(r2.sqrt());
            let m_j = nj.mass;
            let mut v = [T::ZERO; D];
            for k in 0..D {
                v[k] = vi[k] - nj.vel[k];
            }
            let v_dot_r = dot(&v, &r);
            if !fluid_i {
                // A fixed particle: the vertically symmetric part of its support (module notes).
                if -r[D - 1] <= xi[D - 1] - params.base_floor {
                    drho += m_j * f * v_dot_r;
                }
                continue;
            }
            drho += m_j * f * v_dot_r;
            let rho_j = nj.rho;
            if DD && kind[a + o] == FLUID {
                // psi_ij . grad_i W_ij without delta h c0 (module docs): -2 (rho~_j - rho~_i) F r^2/(r^2 + eps).
                dd -= T::from_f64(2.0) * (diffusion_density[a + o] - rho_dd_i) * f * r2 / (r2 + eps_h2) * m_j / rho_j;
            }
            if SHIFT {
                // grad_i W_ij = f x_ij, weighted by the volume V_j = m_j / rho_j.
                let vf = m_j / rho_j * f;
                let w_ratio = kernel.value_of::<K>(r2.sqrt()) * params.inv_w_dx;
                let w2 = w_ratio * w_ratio;
                let c = vf * (T::ONE + T::from_f64(SHIFT_TENSILE_R) * w2 * w2);
                let drho_ji = rho_j - rho_i;
                for k in 0..D {
                    sh.grad_c[k] += c * r[k];
                    sh.grad_rho[k] += vf * drho_ji * r[k];
                    for l in 0..D {
                        sh.grad_u[k][l] -= vf * v[k] * r[l];
                    }
                }
            }
            // Scalar coefficient of x_ij in the pressure/AV term; of u_ij in the viscous term.
            let mut c_r = T::ZERO;
            if PRESSURE {
                c_r -= m_j * (p_term_i + nj.p_term) * f;
            }
            if AV && v_dot_r < T::ZERO {
                let mu = h * v_dot_r / (r2 + eps_h2);
                let pi = (-params.av_alpha * params.c0 * mu + params.av_beta * mu * mu)
                    / (T::from_f64(0.5) * (rho_i + rho_j));
                c_r -= m_j * pi * f;
            }
            // Morris's diffusion coefficient without the diffusivity, shared by viscosity and scalars.
            let diffusion =
                if VISC || NS > 0 { m_j * f * r2 * (rho_i + rho_j) / (rho_i * rho_j * (r2 + eps_h2)) } else { T::ZERO };
            // The height-dependent eddy viscosity's pair factor (1 for a constant one).
            let eddy = match (params.eddy, eddy_i) {
                (Some(e), Some(at_i)) if VISC || NS > 0 => T::from_f64(0.5) * (at_i + e.at(nj.pos[D - 1])),
                _ => T::ONE,
            };
            let c_v = if VISC { params.nu * eddy * diffusion } else { T::ZERO };
            for s in 0..NS {
                let kappa = if params.kappa_follows[s] { params.kappa[s] * eddy } else { params.kappa[s] };
                ds[s] += kappa * diffusion * (phi_i[s] - scalars[(a + o) * NS + s]);
            }
            for k in 0..D {
                acc[k] += c_r * r[k];
                if VISC {
                    acc[k] += c_v * v[k];
                }
            }
        }
    }
    if let Some(out) = shift_out {
        *out = sh;
    }
    if DD {
        drho += params.density_diffusion * dd;
    }
    (drho, acc, ds)
}
