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
//!
//! Each pair is evaluated once, by its lower (cell-order) index (except across the periodic seam of the
//! slowest axis, where each particle gathers its own terms: `pairs_of`): every pair term above is symmetric or
//! antisymmetric in i and j up to the other particle's mass (and volume), so one evaluation gives both
//! particles' terms. Consecutive particles form chunks, one rayon task each; a chunk writes its pairs'
//! terms into its own records for its particles and for those just beyond it (their neighbours of
//! higher index), and each particle's rates are the sum of the records that hold it, in chunk order.
//! The GPU twin (shaders/rates.wgsl) gathers over all neighbours instead, as a thread per particle
//! must; the two agree to round-off (tests/suite/gpu_stages.rs).

use super::grid::{Grid, REACH};
use super::particles::{Neighbour, Rates, ShiftGradients};
use crate::kernel::{CubicSpline, Kernel, KernelKind, Shape, WendlandC2};
use crate::real::{Real, Vector, dot};
use crate::step::layout::{FLUID, INFLOW, OUTLET};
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

/// Particles a chunk holds at least; a chunk grows past it until the sums it writes beyond its own
/// particles (its overhang) are no more than its own count.
const MIN_CHUNK: usize = 2048;

/// Largest record of one particle's sums: 1 + D + scalars, D <= 3, at most 2 scalars.
const MAX_RECORD: usize = 6;

/// Consecutive particles (in cell order) whose pairs one task evaluates: each pair is evaluated by the
/// chunk that holds its lower index, and the higher index lies in lo + 1..reach.
#[derive(Clone, Copy, Debug)]
struct Chunk {
    lo: usize,
    hi: usize,
    reach: usize,
}

/// What one chunk's pairs add to the particles lo..reach: `1 + D + NS` values per particle (density
/// rate, acceleration, scalar rates) and, when the scene shifts particles, the shifting gradients.
/// Kept between steps so that the pass does not allocate.
#[derive(Clone, Debug, Default)]
pub struct ChunkSums<T, const D: usize> {
    sums: Vec<T>,
    shift: Vec<ShiftGradients<T, D>>,
}

/// Splits the particles into chunks. A particle's neighbours of higher index lie in its own layer of
/// cells along the slowest axis (the last) or in the REACH layers above it, a wrap along any other
/// periodic axis included; pairs across the periodic seam of the slowest axis are gathered by both
/// particles (`pairs_of`). The chunk's overhang ends with the layer REACH above its last particle's.
fn plan_chunks<T: Real, const D: usize>(grid: &Grid<T, D>, start: &[u32], n: usize) -> Vec<Chunk> {
    let cells = grid.cell_count();
    let layer: usize = grid.cells[..D - 1].iter().product();
    let reach_of = |hi: usize| {
        let last_cell = start.partition_point(|&s| s as usize <= hi - 1) - 1;
        let end_cell = ((last_cell / layer + REACH + 1) * layer).min(cells);
        (start[end_cell] as usize).max(hi)
    };
    let mut chunks = Vec::new();
    let mut lo = 0;
    while lo < n {
        let mut len = MIN_CHUNK;
        let mut hi = (lo + len).min(n);
        // Bounds the sums to twice the particle count, whatever the particle distribution.
        while hi < n && reach_of(hi) - hi > hi - lo {
            len *= 2;
            hi = (lo + len).min(n);
        }
        chunks.push(Chunk { lo, hi, reach: reach_of(hi) });
        lo = hi;
    }
    chunks
}

/// Evaluates every pair once (each pair term is antisymmetric or symmetric, so one evaluation gives both
/// particles' terms: Newton's third law), then adds up each particle's sums over the chunks that wrote
/// them, in chunk order, so the result does not depend on the thread count.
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
    let n = input.neighbours.len();
    let w = 1 + D + NS;
    assert!(w <= MAX_RECORD, "a record of {w} values");
    let chunks = plan_chunks(input.grid, input.start, n);
    let scratch = &mut out.pair_sums;
    scratch.resize_with(chunks.len(), Default::default);
    scratch.par_iter_mut().zip(chunks.par_iter()).for_each(|(s, c)| {
        s.sums.clear();
        s.sums.resize((c.reach - c.lo) * w, T::ZERO);
        s.shift.clear();
        if SHIFT {
            s.shift.resize(c.reach - c.lo, ShiftGradients::default());
        }
        for i in c.lo..c.hi {
            pairs_of::<T, D, K, PRESSURE, AV, VISC, SHIFT, DD, NS>(i, input, c.lo, &mut s.sums, &mut s.shift);
        }
    });
    let scratch = &out.pair_sums;
    let kind = input.kind;
    let body = input.params.body_force;
    let parts = split_by(&mut out.acc, &chunks, 1)
        .into_iter()
        .zip(split_by(&mut out.drho, &chunks, 1))
        .zip(split_by(&mut out.dscalar, &chunks, NS))
        .zip(split_by(&mut out.shift, &chunks, SHIFT as usize));
    parts.collect::<Vec<_>>().into_par_iter().enumerate().for_each(|(q, (((acc, drho), dscalar), shift))| {
        let c = chunks[q];
        // The chunks whose overhang reaches into this one (overhangs end in memory order).
        let first = chunks[..q].partition_point(|o| o.reach <= c.lo);
        let writers = &chunks[first..=q];
        let sums = &scratch[first..=q];
        for k in c.lo..c.hi {
            let mut total = [T::ZERO; MAX_RECORD];
            let mut grads = ShiftGradients::<T, D>::default();
            for (wc, ws) in writers.iter().zip(sums) {
                if k < wc.reach {
                    let rec = &ws.sums[(k - wc.lo) * w..(k - wc.lo + 1) * w];
                    for x in 0..w {
                        total[x] += rec[x];
                    }
                    if SHIFT {
                        add_gradients(&mut grads, &ws.shift[k - wc.lo]);
                    }
                }
            }
            let o = k - c.lo;
            // Inflow and outlet particles carry the ambient's density (the `inject` and `outlet`
            // stages set it): no density rate. Only fluid particles move or diffuse their scalars.
            drho[o] = if kind[k] == INFLOW || kind[k] == OUTLET { T::ZERO } else { total[0] };
            let fluid = kind[k] == FLUID;
            acc[o] = std::array::from_fn(|d| if fluid { total[1 + d] + body[d] } else { T::ZERO });
            for s in 0..NS {
                dscalar[o * NS + s] = if fluid { total[1 + D + s] } else { T::ZERO };
            }
            if SHIFT {
                shift[o] = if fluid { grads } else { ShiftGradients::default() };
            }
        }
    });
}

/// `values` cut into the chunks' own ranges, `stride` values per particle.
fn split_by<'a, X>(mut values: &'a mut [X], chunks: &[Chunk], stride: usize) -> Vec<&'a mut [X]> {
    let mut parts = Vec::with_capacity(chunks.len());
    for c in chunks {
        let (part, rest) = std::mem::take(&mut values).split_at_mut((c.hi - c.lo) * stride);
        parts.push(part);
        values = rest;
    }
    parts
}

fn add_gradients<T: Real, const D: usize>(to: &mut ShiftGradients<T, D>, from: &ShiftGradients<T, D>) {
    for k in 0..D {
        to.grad_c[k] += from.grad_c[k];
        to.grad_rho[k] += from.grad_rho[k];
        for l in 0..D {
            to.grad_u[k][l] += from.grad_u[k][l];
        }
    }
}

/// Particle i's values that its pair terms use.
struct Pivot<T, const D: usize, const NS: usize> {
    pos: Vector<T, D>,
    vel: Vector<T, D>,
    rho: T,
    p_term: T,
    mass: T,
    fluid: bool,
    /// A fixed particle's continuity sum runs over the vertically symmetric part of its support (module
    /// notes): neighbours no higher above it than it stands above the base's floor.
    band: T,
    phi: [T; NS],
    eddy: Option<T>,
    rho_dd: T,
}

/// Particle i's sums, kept in registers over its pairs.
struct Own<T, const D: usize, const NS: usize> {
    drho: T,
    acc: Vector<T, D>,
    ds: [T; NS],
    shift: ShiftGradients<T, D>,
}

/// The pairs of particle i with its neighbours of higher index: i's terms are summed in registers and
/// added to its record at the end, the neighbours' terms go straight into theirs. `sums` and `shifts`
/// hold the records of the particles lo..reach of i's chunk. A run of cells across the periodic seam of
/// the slowest axis holds neighbours far away in memory, beyond any chunk's overhang: those pairs are
/// gathered instead, each particle adding only its own terms (both find the pair, each from its side).
#[inline(always)]
fn pairs_of<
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
    lo: usize,
    sums: &mut [T],
    shifts: &mut [ShiftGradients<T, D>],
) {
    let RatesInput { params, grid, start, kind, neighbours, scalars, diffusion_density } = *input;
    let w = 1 + D + NS;
    let support_sq = params.kernel.support_sq;
    let me = &neighbours[i];
    let pivot = Pivot::<T, D, NS> {
        pos: me.pos,
        vel: me.vel,
        rho: me.rho,
        p_term: me.p_term,
        mass: me.mass,
        fluid: kind[i] == FLUID,
        band: me.pos[D - 1] - params.base_floor,
        phi: std::array::from_fn(|s| scalars[i * NS + s]),
        eddy: params.eddy.map(|e| e.at(me.pos[D - 1])),
        rho_dd: if DD { diffusion_density[i] } else { T::ZERO },
    };
    let mut own = Own { drho: T::ZERO, acc: [T::ZERO; D], ds: [T::ZERO; NS], shift: ShiftGradients::<T, D>::default() };
    let cell = grid.coords(&pivot.pos);
    for &(first, last, shift) in grid.neighbour_runs(&cell).as_slice() {
        let across_seam = shift[D - 1] != T::ZERO;
        let b = start[last + 1] as usize;
        let a = if across_seam { start[first] as usize } else { (start[first] as usize).max(i + 1) };
        if a >= b {
            continue;
        }
        let xi: Vector<T, D> = std::array::from_fn(|k| pivot.pos[k] - shift[k]);
        let separation = |nj: &Neighbour<T, D>| -> (Vector<T, D>, T) {
            let r: Vector<T, D> = std::array::from_fn(|k| xi[k] - nj.pos[k]);
            (r, dot(&r, &r))
        };
        if across_seam {
            let (mut sink, mut sink_shift) = ([T::ZERO; MAX_RECORD], ShiftGradients::default());
            for (o, nj) in neighbours[a..b].iter().enumerate() {
                let (r, r2) = separation(nj);
                if r2 < support_sq {
                    pair::<T, D, K, PRESSURE, AV, VISC, SHIFT, DD, NS, false>(
                        params,
                        &pivot,
                        &mut own,
                        Other { j: a + o, n: nj, kind, scalars, diffusion_density },
                        r,
                        r2,
                        &mut sink[..w],
                        &mut sink_shift,
                    );
                }
            }
            continue;
        }
        let run_sums = sums[(a - lo) * w..(b - lo) * w].chunks_exact_mut(w);
        let run_shifts = if SHIFT { &mut shifts[a - lo..b - lo] } else { &mut [] };
        let mut sink_shift = ShiftGradients::default();
        for (o, (nj, rec)) in neighbours[a..b].iter().zip(run_sums).enumerate() {
            let (r, r2) = separation(nj);
            if r2 < support_sq {
                let sj = if SHIFT { &mut run_shifts[o] } else { &mut sink_shift };
                pair::<T, D, K, PRESSURE, AV, VISC, SHIFT, DD, NS, true>(
                    params,
                    &pivot,
                    &mut own,
                    Other { j: a + o, n: nj, kind, scalars, diffusion_density },
                    r,
                    r2,
                    rec,
                    sj,
                );
            }
        }
    }
    let rec = &mut sums[(i - lo) * w..(i - lo + 1) * w];
    rec[0] += own.drho;
    for k in 0..D {
        rec[1 + k] += own.acc[k];
    }
    for s in 0..NS {
        rec[1 + D + s] += own.ds[s];
    }
    if SHIFT {
        add_gradients(&mut shifts[i - lo], &own.shift);
    }
}

/// The other particle of a pair: its index, neighbour record and the arrays of its other values.
struct Other<'a, T, const D: usize> {
    j: usize,
    n: &'a Neighbour<T, D>,
    kind: &'a [u8],
    scalars: &'a [T],
    diffusion_density: &'a [T],
}

/// One pair's terms (module docs), with x_ij = r, added to i's sums and, when BOTH, j's to its record
/// (`rec`: density rate, acceleration, scalar rates) and shifting gradients (`sj`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair<
    T: Real,
    const D: usize,
    K: Shape,
    const PRESSURE: bool,
    const AV: bool,
    const VISC: bool,
    const SHIFT: bool,
    const DD: bool,
    const NS: usize,
    const BOTH: bool,
>(
    params: &RatesParams<T, D>,
    p: &Pivot<T, D, NS>,
    own: &mut Own<T, D, NS>,
    other: Other<'_, T, D>,
    r: Vector<T, D>,
    r2: T,
    rec: &mut [T],
    sj: &mut ShiftGradients<T, D>,
) {
    let Other { j, n: nj, kind, scalars, diffusion_density } = other;
    let kernel = &params.kernel;
    let h = kernel.h;
    let eps_h2 = T::from_f64(0.01) * h * h;
    let f = kernel.gradient_factor_of::<K>(r2.sqrt());
    let (m_i, m_j) = (p.mass, nj.mass);
    let mut v = [T::ZERO; D];
    for k in 0..D {
        v[k] = p.vel[k] - nj.vel[k];
    }
    let v_dot_r = dot(&v, &r);
    // Continuity: u_ij . grad_i W_ij is the same seen from either particle.
    let continuity = f * v_dot_r;
    let fluid_j = kind[j] == FLUID;
    if p.fluid || -r[D - 1] <= p.band {
        own.drho += m_j * continuity;
    }
    if BOTH && (fluid_j || r[D - 1] <= nj.pos[D - 1] - params.base_floor) {
        rec[0] += m_i * continuity;
    }
    if !(p.fluid || BOTH && fluid_j) {
        return;
    }
    // The rest of a fixed, inflow or outlet particle's terms is computed and dropped when the sums are
    // added up (fewer branches here).
    let (rho_i, rho_j) = (p.rho, nj.rho);
    if DD && p.fluid && fluid_j {
        // delta h c0 psi_ij . grad_i W_ij / (m_j / rho_j) (module docs); antisymmetric.
        let q =
            -T::from_f64(2.0) * params.density_diffusion * (diffusion_density[j] - p.rho_dd) * f * r2 / (r2 + eps_h2);
        own.drho += q * m_j / rho_j;
        if BOTH {
            rec[0] -= q * m_i / rho_i;
        }
    }
    if SHIFT {
        // grad_i W_ij = f x_ij, weighted by the other particle's volume.
        let w_ratio = kernel.value_of::<K>(r2.sqrt()) * params.inv_w_dx;
        let w2 = w_ratio * w_ratio;
        let tensile = T::ONE + T::from_f64(SHIFT_TENSILE_R) * w2 * w2;
        let drho_ji = rho_j - rho_i;
        let vf_i = m_j / rho_j * f;
        let sh = &mut own.shift;
        for k in 0..D {
            sh.grad_c[k] += vf_i * tensile * r[k];
            sh.grad_rho[k] += vf_i * drho_ji * r[k];
            for l in 0..D {
                sh.grad_u[k][l] -= vf_i * v[k] * r[l];
            }
        }
        if BOTH {
            let vf_j = m_i / rho_i * f;
            for k in 0..D {
                sj.grad_c[k] -= vf_j * tensile * r[k];
                sj.grad_rho[k] += vf_j * drho_ji * r[k];
                for l in 0..D {
                    sj.grad_u[k][l] -= vf_j * v[k] * r[l];
                }
            }
        }
    }
    // Per unit mass of the other particle: the coefficient of x_ij in the pressure and artificial
    // viscosity terms, and of u_ij in the viscous term.
    let mut c_r = T::ZERO;
    if PRESSURE {
        c_r -= (p.p_term + nj.p_term) * f;
    }
    if AV && v_dot_r < T::ZERO {
        let mu = h * v_dot_r / (r2 + eps_h2);
        let pi = (-params.av_alpha * params.c0 * mu + params.av_beta * mu * mu) / (T::from_f64(0.5) * (rho_i + rho_j));
        c_r -= pi * f;
    }
    // Morris's diffusion coefficient without the diffusivity, shared by viscosity and scalars.
    let diffusion = if VISC || NS > 0 { f * r2 * (rho_i + rho_j) / (rho_i * rho_j * (r2 + eps_h2)) } else { T::ZERO };
    // The height-dependent eddy viscosity's pair factor (1 for a constant one).
    let eddy = match (params.eddy, p.eddy) {
        (Some(e), Some(at_i)) if VISC || NS > 0 => T::from_f64(0.5) * (at_i + e.at(nj.pos[D - 1])),
        _ => T::ONE,
    };
    let c_v = if VISC { params.nu * eddy * diffusion } else { T::ZERO };
    for s in 0..NS {
        let kappa = if params.kappa_follows[s] { params.kappa[s] * eddy } else { params.kappa[s] };
        let flux = kappa * diffusion * (p.phi[s] - scalars[j * NS + s]);
        own.ds[s] += m_j * flux;
        if BOTH {
            rec[1 + D + s] -= m_i * flux;
        }
    }
    for k in 0..D {
        let a_k = if VISC { c_r * r[k] + c_v * v[k] } else { c_r * r[k] };
        own.acc[k] += m_j * a_k;
        if BOTH {
            rec[1 + k] -= m_i * a_k;
        }
    }
}
