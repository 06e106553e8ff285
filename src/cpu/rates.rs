//! Stage `rates`: one neighbour pass giving the density rate (continuity) and the acceleration of every
//! particle. Density comes from the continuity equation, not a summation, so both rates need only the
//! state at the start of the pass and one loop computes them together (the fused pass).
//!
//! For particles i and neighbours j within 2h, with x_ij = x_i - x_j, u_ij = u_i - u_j and
//! grad_i W_ij = F(r) x_ij (F = (dW/dr)/r), the pass adds up the pair terms of src/cpu/terms/, one module
//! each with its equation and source (the list: `step::terms::Term`): continuity, pressure, artificial
//! viscosity, viscosity (Morris's operator, with the eddy profile), scalar diffusion, density diffusion
//! and the shifting gradients; then the body force (the scene's constant acceleration).
//!
//! Fixed particles get a density rate (so their pressure holds the fluid up) and zero acceleration.
//! A fixed particle's continuity sum runs over the part of its support that is symmetric about it in
//! the vertical: neighbours no higher above it than its height above the base's floor (the lower edge
//! of the base). The base stands for a solid that continues below, and the source's inflow buffer for
//! a pipe flow that does: a uniform flow up the pipe compresses nothing. Cut by the floor, the support
//! saw the buffer's particles above it streaming away and none coming from below, so the base beside the
//! buffer expanded without bound (density below zero by t = 0.25 in the quick 3-D jet, whose base is
//! only 2h deep; docs/validation.md). The band changes nothing for a particle at least 2h above the
//! floor. Inflow particles get neither rate: their density is the ambient's, set by the `inject` stage.
//! The switchable terms are type parameters (`terms::Composed`, each the term or `Off`): a scene without
//! viscosity runs a loop with no viscous code.
//!
//! Each pair is evaluated once, by its lower (cell-order) index (except across the periodic seam of the
//! slowest axis, where each particle gathers its own terms: `pairs_of`): every pair term above is symmetric or
//! antisymmetric in i and j up to the other particle's mass (and volume), so one evaluation gives both
//! particles' terms. Consecutive particles form chunks, one rayon task each; a chunk writes its pairs'
//! terms into its own records for its particles and for those just beyond it (their neighbours of
//! higher index), and each particle's rates are the sum of the records that hold it, in chunk order.
//! The GPU twin (shaders/rates.wgsl) gathers over all neighbours instead, as a thread per particle
//! must; the two agree to round-off (tests/suite/gpu_stages.rs).

use super::correction::{corrected, identity, laplacian_of, stride};
use super::grid::{Grid, REACH};
use super::particles::{Neighbour, Rates, ShiftGradients};
use super::terms::{
    ArtificialViscosity, Composed, Continuity, DensityDiffusion, Morris, MorrisPair, Off, Own, Pair, PairTerm, Pivot,
    Pressure, ScalarDiffusion, ShiftingGradients, Sums, TermSet, Viscosity,
};
use crate::kernel::{CubicSpline, Kernel, KernelKind, REGULARISATION, Shape, WendlandC2};
use crate::real::{Real, Vector, dot};
use crate::scene::Case;
use crate::step::layout::{FLUID, INFLOW, OUTLET};
use rayon::prelude::*;

/// Parameters of the rates stage, in the working precision: the kernel, the body force and each
/// term's own (src/cpu/terms/), `None` where the scene does not call for the term.
#[derive(Clone, Copy, Debug)]
pub struct RatesParams<T, const D: usize> {
    pub kernel: Kernel<T>,
    pub body_force: Vector<T, D>,
    pub continuity: Continuity<T>,
    pub pressure: Option<Pressure>,
    pub artificial_viscosity: Option<ArtificialViscosity<T>>,
    pub viscosity: Option<Viscosity<T>>,
    pub density_diffusion: Option<DensityDiffusion<T>>,
    pub shifting: Option<ShiftingGradients<T>>,
    /// Morris's diffusion operator, shared by viscosity and scalar diffusion.
    pub morris: Morris<T>,
    /// Switched by the record width: no scalars, no scalar diffusion.
    pub scalar_diffusion: ScalarDiffusion<T>,
    /// Cell layers along the slowest axis per chunk of the pass ([`chunk_layers`]).
    pub chunk_layers: usize,
}

impl<T: Real, const D: usize> RatesParams<T, D> {
    pub fn of(case: &Case) -> Self {
        let body = case.effects.body_force.clone().unwrap_or_else(|| vec![0.0; D]);
        RatesParams {
            kernel: Kernel::new(case.kernel, case.h, D),
            body_force: std::array::from_fn(|k| T::from_f64(body[k])),
            continuity: Continuity::of(case),
            pressure: Pressure::of(case),
            artificial_viscosity: ArtificialViscosity::of(case),
            viscosity: Viscosity::of(case),
            density_diffusion: DensityDiffusion::of(case),
            shifting: ShiftingGradients::of(case),
            morris: Morris::of(case),
            scalar_diffusion: ScalarDiffusion::of(case),
            chunk_layers: chunk_layers(case, D),
        }
    }
}

/// The chunk's thickness in cell layers: a multiple of REACH (so that a chunk's overhang, REACH
/// layers, is no more than the chunk) holding about MIN_CHUNK particles at the scene's spacing. It
/// depends on the scene alone, and chunks begin at fixed layers of the whole grid, so a rank of a
/// run split in slabs adds each particle's sums in the same order as one rank does (`cpu::domain`).
pub fn chunk_layers(case: &Case, d: usize) -> usize {
    let v = d - 1;
    let lo = case.grid_lo();
    let cell = |k: usize| {
        let cells = (((case.hi[k] - lo[k]) * REACH as f64 / (2.0 * case.h)).floor()).max(1.0);
        (case.hi[k] - lo[k]) / cells
    };
    let per_layer: f64 = (0..v).map(|k| (case.hi[k] - lo[k]) / case.dx).product::<f64>() * cell(v) / case.dx;
    let groups = (MIN_CHUNK as f64 / (REACH as f64 * per_layer.max(1.0))).ceil().max(1.0);
    REACH * groups as usize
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
    /// Predicted scalars, NS per particle, in cell order.
    pub scalars: &'a [T],
    /// rho - rho_H per particle (the `eos` stage), in cell order; empty without density diffusion.
    pub diffusion_density: &'a [T],
    /// Each particle's kernel gradient correction and Laplacian normalisation (the `correction`
    /// stage), `correction::stride(D)` values in cell order; empty without it.
    pub correction: &'a [T],
}

/// Runs the pass composed of the scene's terms: each is a type (the term or `Off`), so the loop a
/// scene runs holds only its own terms. `scalars`: the record's scalar count (0, 1 or 2).
pub fn rates<T: Real, const D: usize>(scalars: usize, input: &RatesInput<'_, T, D>, out: &mut Rates<T, D>) {
    match input.params.kernel.kind {
        KernelKind::WendlandC2 => rates_for::<T, D, WendlandC2>(scalars, input, out),
        KernelKind::CubicSpline => rates_for::<T, D, CubicSpline>(scalars, input, out),
    }
}

/// Picks each switchable term's type from its parameters, one level per term, then the record width.
fn rates_for<T: Real, const D: usize, K: Shape>(scalars: usize, input: &RatesInput<'_, T, D>, out: &mut Rates<T, D>) {
    type Io<'x, 'y, T, const D: usize> = (&'x RatesInput<'y, T, D>, &'x mut Rates<T, D>);
    fn av<T: Real, const D: usize, K: Shape, P: PairTerm<T, D>, DD: PairTerm<T, D>>(
        ns: usize,
        (p, dd): (P, DD),
        io: Io<'_, '_, T, D>,
    ) {
        match io.0.params.artificial_viscosity {
            Some(x) => visc::<T, D, K, P, DD, _>(ns, (p, dd, x), io),
            None => visc::<T, D, K, P, DD, Off>(ns, (p, dd, Off), io),
        }
    }
    fn visc<T: Real, const D: usize, K: Shape, P: PairTerm<T, D>, DD: PairTerm<T, D>, AV: PairTerm<T, D>>(
        ns: usize,
        (p, dd, av): (P, DD, AV),
        io: Io<'_, '_, T, D>,
    ) {
        match io.0.params.viscosity {
            Some(x) => shift::<T, D, K, P, DD, AV, _>(ns, (p, dd, av, x), io),
            None => shift::<T, D, K, P, DD, AV, Off>(ns, (p, dd, av, Off), io),
        }
    }
    #[allow(clippy::type_complexity)]
    fn shift<
        T: Real,
        const D: usize,
        K: Shape,
        P: PairTerm<T, D>,
        DD: PairTerm<T, D>,
        AV: PairTerm<T, D>,
        V: PairTerm<T, D>,
    >(
        ns: usize,
        (p, dd, av, v): (P, DD, AV, V),
        io: Io<'_, '_, T, D>,
    ) {
        fn composed<P, AV, V, DD, SH>((p, dd, av, v): (P, DD, AV, V), shifting: SH) -> Composed<P, AV, V, DD, SH> {
            Composed { pressure: p, artificial_viscosity: av, viscosity: v, density_diffusion: dd, shifting }
        }
        match io.0.params.shifting {
            Some(x) => width::<T, D, K, _>(ns, composed((p, dd, av, v), x), io),
            None => width::<T, D, K, _>(ns, composed((p, dd, av, v), Off), io),
        }
    }
    fn width<T: Real, const D: usize, K: Shape, C: TermSet<T, D>>(ns: usize, terms: C, (i, o): Io<'_, '_, T, D>) {
        match ns {
            0 => run::<T, D, K, C, 0>(terms, i, o),
            1 => run::<T, D, K, C, 1>(terms, i, o),
            _ => run::<T, D, K, C, 2>(terms, i, o),
        }
    }
    // Density diffusion is instantiated with pressure only (without pressure density acts on nothing).
    let params = input.params;
    match (params.pressure, params.density_diffusion) {
        (Some(p), Some(dd)) => av::<T, D, K, _, _>(scalars, (p, dd), (input, out)),
        (Some(p), None) => av::<T, D, K, _, Off>(scalars, (p, Off), (input, out)),
        (None, _) => av::<T, D, K, Off, Off>(scalars, (Off, Off), (input, out)),
    }
}

/// Particles a chunk holds, about (`chunk_layers`).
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

/// Splits the particles into chunks of `chunk_layers` cell layers along the slowest axis (the last),
/// counted from the whole grid's first layer. A particle's neighbours of higher index lie in its own
/// layer or in the REACH layers above it, a wrap along any other periodic axis included; pairs across
/// the periodic seam of the slowest axis are gathered by both particles (`pairs_of`). The chunk's
/// overhang ends REACH layers above its last layer.
fn plan_chunks<T: Real, const D: usize>(grid: &Grid<T, D>, start: &[u32], chunk_layers: usize) -> Vec<Chunk> {
    let layer: usize = grid.cells[..D - 1].iter().product();
    let layers = grid.cells[D - 1];
    let group = |l: usize| grid.global_layer(l).div_euclid(chunk_layers as isize);
    let mut chunks = Vec::new();
    let mut l = 0;
    while l < layers {
        let mut end = l + 1;
        while end < layers && group(end) == group(l) {
            end += 1;
        }
        let (lo, hi) = (start[l * layer] as usize, start[end * layer] as usize);
        if hi > lo {
            chunks.push(Chunk { lo, hi, reach: start[(end + REACH).min(layers) * layer] as usize });
        }
        l = end;
    }
    chunks
}

/// Evaluates every pair once (each pair term is antisymmetric or symmetric, so one evaluation gives both
/// particles' terms: Newton's third law), then adds up each particle's sums over the chunks that wrote
/// them, in chunk order, so the result does not depend on the thread count.
fn run<T: Real, const D: usize, K: Shape, C: TermSet<T, D>, const NS: usize>(
    terms: C,
    input: &RatesInput<'_, T, D>,
    out: &mut Rates<T, D>,
) {
    let n = input.neighbours.len();
    let w = 1 + D + NS;
    assert!(w <= MAX_RECORD, "a record of {w} values");
    let chunks = plan_chunks(input.grid, input.start, input.params.chunk_layers);
    debug_assert_eq!(chunks.last().map_or(0, |c| c.hi), n, "every particle in a chunk");
    let shifting = input.params.shifting.is_some();
    let scratch = &mut out.pair_sums;
    scratch.resize_with(chunks.len(), Default::default);
    scratch.par_iter_mut().zip(chunks.par_iter()).for_each(|(s, c)| {
        s.sums.clear();
        s.sums.resize((c.reach - c.lo) * w, T::ZERO);
        s.shift.clear();
        if shifting {
            s.shift.resize(c.reach - c.lo, ShiftGradients::default());
        }
        for i in c.lo..c.hi {
            pairs_of::<T, D, K, C, NS>(&terms, i, input, c.lo, &mut s.sums, &mut s.shift);
        }
    });
    let scratch = &out.pair_sums;
    let kind = input.kind;
    let body = input.params.body_force;
    let parts = split_by(&mut out.acc, &chunks, 1)
        .into_iter()
        .zip(split_by(&mut out.drho, &chunks, 1))
        .zip(split_by(&mut out.dscalar, &chunks, NS))
        .zip(split_by(&mut out.shift, &chunks, shifting as usize));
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
                    if shifting {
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
            if shifting {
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

/// The pairs of particle i with its neighbours of higher index: i's terms are summed in registers and
/// added to its record at the end, the neighbours' terms go straight into theirs. `sums` and `shifts`
/// hold the records of the particles lo..reach of i's chunk. A run of cells across the periodic seam of
/// the slowest axis holds neighbours far away in memory, beyond any chunk's overhang: those pairs are
/// gathered instead, each particle adding only its own terms (both find the pair, each from its side).
#[inline(always)]
fn pairs_of<T: Real, const D: usize, K: Shape, C: TermSet<T, D>, const NS: usize>(
    terms: &C,
    i: usize,
    input: &RatesInput<'_, T, D>,
    lo: usize,
    sums: &mut [T],
    shifts: &mut [ShiftGradients<T, D>],
) {
    let RatesInput { params, grid, start, kind, neighbours, scalars, diffusion_density, correction } = *input;
    let shifting = params.shifting.is_some();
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
        band: me.pos[D - 1] - params.continuity.base_floor,
        phi: std::array::from_fn(|s| scalars[i * NS + s]),
        eddy: params.morris.eddy.map(|e| e.at(me.pos[D - 1])),
        rho_dd: if C::DENSITY_DIFFUSION { diffusion_density[i] } else { T::ZERO },
        laplacian: if correction.is_empty() { T::ONE } else { laplacian_of::<T, D>(correction, i) },
        correction: if correction.is_empty() {
            identity()
        } else {
            std::array::from_fn(|a| std::array::from_fn(|b| correction[i * stride(D) + a * D + b]))
        },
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
        let at = |j: usize, r: Vector<T, D>, r2: T| Located { j, r, r2, kind, scalars, diffusion_density, correction };
        if across_seam {
            let (mut sink, mut sink_shift) = ([T::ZERO; MAX_RECORD], ShiftGradients::default());
            for (o, nj) in neighbours[a..b].iter().enumerate() {
                let (r, r2) = separation(nj);
                if r2 < support_sq {
                    pair::<T, D, K, C, NS, false>(
                        terms,
                        params,
                        &pivot,
                        &mut own,
                        nj,
                        at(a + o, r, r2),
                        &mut sink[..w],
                        &mut sink_shift,
                    );
                }
            }
            continue;
        }
        let run_sums = sums[(a - lo) * w..(b - lo) * w].chunks_exact_mut(w);
        let run_shifts = if shifting { &mut shifts[a - lo..b - lo] } else { &mut [] };
        let mut sink_shift = ShiftGradients::default();
        for (o, (nj, rec)) in neighbours[a..b].iter().zip(run_sums).enumerate() {
            let (r, r2) = separation(nj);
            if r2 < support_sq {
                let sj = if shifting { &mut run_shifts[o] } else { &mut sink_shift };
                pair::<T, D, K, C, NS, true>(terms, params, &pivot, &mut own, nj, at(a + o, r, r2), rec, sj);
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
    if shifting {
        add_gradients(&mut shifts[i - lo], &own.shift);
    }
}

/// Where the other particle of a pair is (its index and x_ij) and the arrays of its other values.
struct Located<'a, T, const D: usize> {
    j: usize,
    r: Vector<T, D>,
    r2: T,
    kind: &'a [u8],
    scalars: &'a [T],
    diffusion_density: &'a [T],
    correction: &'a [T],
}

/// One pair's terms (src/cpu/terms/), added to i's sums and, when BOTH, j's to its record (`rec`:
/// density rate, acceleration, scalar rates) and shifting gradients (`sj`): continuity for every pair,
/// the composed terms where a fluid particle takes part, then the acceleration from the coefficients
/// of x_ij and u_ij they built.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair<T: Real, const D: usize, K: Shape, C: TermSet<T, D>, const NS: usize, const BOTH: bool>(
    terms: &C,
    params: &RatesParams<T, D>,
    p: &Pivot<T, D, NS>,
    own: &mut Own<T, D, NS>,
    nj: &Neighbour<T, D>,
    at: Located<'_, T, D>,
    rec: &mut [T],
    sj: &mut ShiftGradients<T, D>,
) {
    let Located { j, r, r2, kind, scalars, diffusion_density, correction } = at;
    let kernel = &params.kernel;
    let h = kernel.h;
    let f = kernel.gradient_factor_of::<K>(r2.sqrt());
    let mut v = [T::ZERO; D];
    for k in 0..D {
        v[k] = p.vel[k] - nj.vel[k];
    }
    let fluid_j = kind[j] == FLUID;
    let g = if correction.is_empty() { r } else { corrected(&p.correction, &correction[j * stride(D)..], &r) };
    let mut pair = Pair {
        kernel,
        pivot: p,
        j,
        nj,
        fluid_j,
        scalars,
        diffusion_density,
        correction,
        r,
        g,
        r2,
        f,
        v,
        v_dot_r: dot(&v, &r),
        eps_h2: T::from_f64(REGULARISATION) * h * h,
        morris: MorrisPair::default(),
    };
    let mut sums = Sums { own, rec, sj, c_r: T::ZERO, c_v: T::ZERO };
    params.continuity.add::<K, NS, BOTH>(&pair, &mut sums);
    if !(p.fluid || BOTH && fluid_j) {
        return;
    }
    // The rest of a fixed, inflow or outlet particle's terms is computed and dropped when the sums are
    // added up (fewer branches here).
    terms.add::<K, NS, BOTH>(&params.morris, &params.scalar_diffusion, &mut pair, &mut sums);
    let Sums { own, rec, c_r, c_v, .. } = sums;
    let (m_i, m_j) = (p.mass, nj.mass);
    for k in 0..D {
        let a_k = if C::VISCOUS { c_r * r[k] + c_v * v[k] } else { c_r * r[k] };
        own.acc[k] += m_j * a_k;
        if BOTH {
            rec[1 + k] -= m_i * a_k;
        }
    }
}
