//! The GPU path's slabs split again during a run over ranks (issue 26, docs/ranks.md). Every
//! `cpu::domain::REBALANCE_EVERY` steps, at a step's start, the ranks count their particles per layer
//! off their own cell starts (a few integers a layer read back); where the busiest holds more than
//! `rebalance_above` times the mean, the slabs are split again by the CPU path's rule (from the last
//! sort's counts, where the CPU counts after the drift: the two may split at different steps; either
//! keeps one rank's bits), each rank reads
//! its particles back, sends each one whose layer another rank's new slab holds to that rank, and
//! builds its solver again from what it then holds (`GpuSolver::from_part`). That is the state a
//! restart from a snapshot of this step would start each rank from on the new split, in the same
//! order, so the run keeps its one-rank bits as a restart does (tested in tests/suite/ranks.rs).

use super::solver::Live;
use crate::cpu::domain::Domain;
use crate::ranks::Ranks;
use crate::scene::Case;
use crate::step::layout::Scalars;
use crate::step::slabs::Slabs;
use crate::step::state::{Particles, SavedRates, State, Tally};

/// Values a moving particle takes: its position, velocity, rates and scalars (a vec4 each: the mass,
/// the density and the density's rate in w), its scalars' rates, its kind and its id, as f64 (which
/// holds each f32 and u32 exactly).
const VALUES: usize = 20;

/// This rank's particles per layer of the whole grid, off its own cells' starts (own layers first,
/// shaders/common/grid.wgsl; `layer_cells` cells a layer, and the end after the last).
pub(super) fn own_layer_counts(d: &Domain, starts: &[u32]) -> Vec<f64> {
    let lc = d.layer_cells;
    let mut counts = vec![0.0; d.layers];
    for (k, layer) in (d.first()..d.end()).enumerate() {
        counts[layer] = (starts[(k + 1) * lc] - starts[k * lc]) as f64;
    }
    counts
}

/// A rank's particles (`live`, in slot order: its cells' order after the last sort, `starts` their
/// cell starts) on the slabs `old`, exchanged for the part that `new`'s slab holds: each particle
/// goes, with the counts of the cells it came in, to the rank whose new slab holds its layer (its
/// layer at the last sort, as its cell says). What arrives is put together in rank order, which is
/// layer order and so one rank's order; the cell starts are those of the new window (CPU layout,
/// as `cpu::domain::split_state` gives them) where the scene's outlet needs them.
#[allow(clippy::too_many_arguments)]
pub(super) fn exchange_part<const D: usize>(
    case: &Case,
    old: &Slabs,
    new: &Domain,
    live: &Live,
    starts: &[u32],
    (tally, time, step): (Tally, f64, u64),
    window_cells: usize,
    ranks: &Ranks,
) -> State<f32, D> {
    let lc = new.layer_cells;
    let me = new.rank;
    let size = new.slabs.ranks();
    let (mut cells_to, mut records_to) = (vec![Vec::new(); size], vec![Vec::new(); size]);
    for (k, layer) in (old.starts[me]..old.starts[me + 1]).enumerate() {
        let to = new.slabs.rank_of(layer);
        cells_to[to].extend((k * lc..(k + 1) * lc).map(|c| (starts[c + 1] - starts[c]) as f64));
        for i in starts[k * lc] as usize..starts[(k + 1) * lc] as usize {
            pack(live, i, &mut records_to[to]);
        }
    }
    let messages: Vec<Vec<f64>> = cells_to.into_iter().zip(records_to).map(|(c, r)| [c, r].concat()).collect();
    let got = ranks.exchange(&messages);
    let ns = Scalars::of(case).count();
    let mut p = Particles::<f32, D>::with_scalars(0, ns);
    let mut rates = SavedRates::<f32, D>::default();
    let mut counts = Vec::new();
    for (from, m) in got.iter().enumerate() {
        // Rank `from` sent the cells of the layers its old slab shares with this rank's new one.
        let shared = old.starts[from + 1].min(new.end()).saturating_sub(old.starts[from].max(new.first()));
        let (cells, records) = m.split_at(shared * lc);
        counts.extend(cells.iter().map(|&c| c as u32));
        for r in records.chunks(VALUES) {
            unpack(r, ns, &mut p, &mut rates);
        }
    }
    let cell_starts = case.effects.outlet.is_some().then(|| {
        let below = (new.first() as isize - new.window(me).0) as usize * lc;
        let mut starts = vec![0u32; window_cells + 1];
        let mut at = 0;
        for (c, n) in counts.iter().enumerate() {
            starts[below + c] = at;
            at += n;
        }
        for s in starts.iter_mut().skip(below + counts.len()) {
            *s = at;
        }
        starts
    });
    State { particles: p, tally, time, step, rates: Some(rates), cell_starts }
}

fn pack(live: &Live, i: usize, out: &mut Vec<f64>) {
    let scal = live.scal.get(i).copied().unwrap_or_default();
    let dscal = live.dscal.get(i).copied().unwrap_or_default();
    for v in [live.pos[i], live.vel[i], live.acc[i], scal] {
        out.extend(v.iter().map(|&x| x as f64));
    }
    out.extend(dscal.iter().map(|&x| x as f64));
    out.push(live.kind[i] as f64);
    out.push(live.id[i] as f64);
}

fn unpack<const D: usize>(r: &[f64], ns: usize, p: &mut Particles<f32, D>, rates: &mut SavedRates<f32, D>) {
    let vector = |at: usize| -> [f32; D] { std::array::from_fn(|k| r[at + k] as f32) };
    p.pos.push(vector(0));
    p.mass.push(r[3] as f32);
    p.vel.push(vector(4));
    p.rho.push(r[7] as f32);
    rates.acc.push(vector(8));
    rates.drho.push(r[11] as f32);
    p.scalars.extend(r[12..12 + ns].iter().map(|&x| x as f32));
    rates.dscalar.extend(r[16..16 + ns].iter().map(|&x| x as f32));
    p.kind.push(r[18] as u8);
    p.id.push(r[19] as u64);
}
