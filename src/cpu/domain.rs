//! Stages `migrate`, `halo` and `trim`: a run split over MPI ranks in slabs of whole cell layers
//! along the last (slowest) axis (`step::slabs`), each rank stepping the particles of its slab.
//!
//! The split is made so that a rank's step gives its particles the bits one rank would give them:
//! - The cells are numbered with the last axis slowest, so the whole run's cell order is rank 0's
//!   cells, then rank 1's, ...: the particles of all ranks in rank order are one rank's array.
//!   Every stage that changes the order keeps it so: `migrate` puts the particles that came from
//!   lower ranks before a rank's own and those from higher ranks after (what one rank's array holds
//!   between them), injection appends (as one rank's does), and the sort keeps each cell's
//!   particles in the order they were stored, so each cell lists its particles as one rank does.
//! - `halo` appends copies of the particles within [`halo_layers`] of a slab's faces (the
//!   neighbours' halo, in their order) before the sort; positions stay as they are and the grid's
//!   window gives the periodic image offsets (`cpu::grid::Window`), so a pair's separation is the
//!   same float.
//! - The rates pass chunks by fixed layers of the whole grid (`cpu::rates::chunk_layers`), so each
//!   particle's sums are added in the same order; `trim` then drops the copies.
//! - dt and the guard are reduced with maxima, which do not depend on the order (`Solver::control`);
//!   new ids are numbered by the crossing particles' ids over all ranks.
//!
//! The source's inflow buffer and the base stay on rank 0 and the outlet on the last rank (faces
//! are kept clear of them: [`Domain::new`]): their transfers create particles a buffer depth away.

use super::grid::{Grid, REACH};
use super::inject::Predicted;
use crate::ranks::Ranks;
use crate::real::{Real, Vector};
use crate::scene::Case;
use crate::step::slabs::{REBALANCE_ABOVE, Slabs, split};
use crate::step::state::{Particles, State, Tally};

/// This rank's slab: layers `first..end` of the whole grid's `layers` along the last axis.
#[derive(Clone, Debug)]
pub struct Domain {
    pub slabs: Slabs,
    pub rank: usize,
    pub layers: usize,
    pub periodic: bool,
    /// Cells per layer (the product of the other axes' cells).
    pub layer_cells: usize,
    /// Copies appended by the last `halo` (dropped by `trim`).
    pub ghosts: usize,
    /// The window's depth beyond each face ([`halo_layers`]).
    pub halo_layers: usize,
    /// What this rank has sent: particle records of the halo and of the migration, and the steps.
    pub sent: Traffic,
    /// The busiest rank's load over the mean above which the slabs are split again
    /// ([`REBALANCE_ABOVE`] unless `run --rebalance-above` says otherwise), and how often they were.
    pub rebalance_above: f64,
    pub rebalanced: u64,
    /// The exchanges' buffers, kept from step to step.
    scratch: Scratch,
}

/// What `migrate` and `halo` pack, send and receive, kept between steps so that once the buffers
/// have grown to a step's traffic a step allocates nothing for its particles (issue 26; the MPI
/// exchange itself allocates its few per-rank counts).
#[derive(Clone, Debug, Default)]
struct Scratch {
    keep: Vec<bool>,
    /// (destination rank, index) of the particles leaving the slab, in array order.
    leaving: Vec<(usize, usize)>,
    /// The halo's records for the second of the (at most two) neighbours, before they join `send`
    /// after the first's.
    second: Vec<f64>,
    send: Vec<f64>,
    send_counts: Vec<usize>,
    recv: Vec<f64>,
    recv_counts: Vec<usize>,
}

/// Steps between two checks of the balance: a collective of one count per cell layer, cheap beside
/// a step, while the counts change over many steps (`step::slabs::REBALANCE_ABOVE`).
pub const REBALANCE_EVERY: u64 = 100;

/// How many cell layers beyond its slab's faces a rank's window holds: REACH (one kernel support),
/// or twice that with `[effects.gradient_correction]`, whose pair terms need the neighbours' own
/// correction matrices, each from that neighbour's whole support: the inner REACH layers of the
/// deeper halo then get the same matrices as on one rank (the outer layers' are cut and unused).
pub fn halo_layers(case: &Case) -> usize {
    if case.effects.gradient_correction.is_some() { 2 * REACH } else { REACH }
}

/// Splits the layers by their particle counts with the faces clear of the base and the outlet (module
/// notes); too many ranks for the box is refused with the most it takes.
fn split_pinned<T: Real, const D: usize>(
    case: &Case,
    grid: &Grid<T, D>,
    counts: &[u64],
    size: usize,
) -> anyhow::Result<Slabs> {
    let layers = counts.len();
    let periodic = grid.periodic[D - 1];
    let halo = halo_layers(case);
    // A periodic axis cut in two: each slab's window (slab and a halo each side) must not wrap onto
    // itself, so each half needs two halos' thickness.
    let min_layers = if periodic && size == 2 { 2 * halo } else { halo };
    let at = |z: f64| grid.layer_of(&std::array::from_fn(|k| if k == D - 1 { T::from_f64(z) } else { grid.lo[k] }));
    let v = D - 1;
    // Faces above the base's top (where inflow particles cross) by more than the halo, and below the
    // outlet's sampling reach (its bottom less h, less the kernel's 2h) by more than the halo.
    let lowest_face = if case.source.is_some() || case.base_layers > 0 { at(case.lo[v]) + halo + 1 } else { 0 };
    let highest_face = match case.effects.outlet {
        Some(o) => at(case.hi[v] - o.depth - 3.0 * case.h).saturating_sub(halo),
        None => layers,
    };
    let too_many =
        |why: String| anyhow::anyhow!("{}: {size} ranks cannot split this domain: {why}", case.path.display());
    let mut slabs = split(counts, size, min_layers).map_err(|e| too_many(e.to_string()))?;
    if size > 1 {
        let s = &mut slabs.starts;
        s[1] = s[1].max(lowest_face);
        s[size - 1] = s[size - 1].min(highest_face);
        for r in 2..size {
            s[r] = s[r].max(s[r - 1] + min_layers);
        }
        for r in (1..size - 1).rev() {
            s[r] = s[r].min(s[r + 1].saturating_sub(min_layers));
        }
        let thin = (0..size).any(|r| s[r + 1] < s[r] + min_layers);
        if s[1] < lowest_face || s[size - 1] > highest_face || thin {
            let most = (highest_face.saturating_sub(lowest_face) / min_layers + 2).min(layers / min_layers);
            return Err(too_many(format!(
                "rank 0 must hold the base and the source (layers up to {lowest_face} of {layers}), the last rank the outlet and its reach (from layer {highest_face}), and every slab at least {min_layers} layers (the halo): use at most {most} ranks (mpirun -np {most}), or a taller domain"
            )));
        }
    }
    Ok(slabs)
}

/// Particle records a rank sent, and over how many steps.
#[derive(Clone, Copy, Debug, Default)]
pub struct Traffic {
    pub halo: u64,
    pub migrated: u64,
    pub steps: u64,
}

impl Domain {
    /// Splits the whole grid's layers over the ranks by the particles in each (`layer[i]`: particle
    /// i's layer). Rank 0 holds the base and the inflow buffer, the last rank the outlet and what lies
    /// within the outlet's reach below it; too many ranks for the box is refused with the most it takes.
    pub fn new<T: Real, const D: usize>(
        case: &Case,
        grid: &Grid<T, D>,
        layer: &[usize],
        ranks: &Ranks,
    ) -> anyhow::Result<Self> {
        let layers = grid.global_layers();
        let mut counts = vec![0u64; layers];
        for &l in layer {
            counts[l] += 1;
        }
        Ok(Domain {
            slabs: split_pinned(case, grid, &counts, ranks.size())?,
            rank: ranks.rank(),
            layers,
            periodic: grid.periodic[D - 1],
            layer_cells: grid.cells[..D - 1].iter().product(),
            ghosts: 0,
            halo_layers: halo_layers(case),
            sent: Traffic::default(),
            rebalance_above: REBALANCE_ABOVE,
            rebalanced: 0,
            scratch: Scratch::default(),
        })
    }

    /// Every rank's particles per layer (a collective), and a new split if the busiest rank holds
    /// more than `rebalance_above` times the mean; false where the slabs stay.
    pub fn rebalance<T: Real, const D: usize>(
        &mut self,
        case: &Case,
        grid: &Grid<T, D>,
        positions: &[Vector<T, D>],
        ranks: &Ranks,
    ) -> bool {
        let mut mine = vec![0.0; self.layers];
        for x in positions {
            mine[grid.layer_of(x)] += 1.0;
        }
        self.rebalance_by_counts(case, grid, &mine, ranks).is_some()
    }

    /// The same from this rank's particles per whole-grid layer (the GPU path reads them off its
    /// cell starts); the whole run's counts per layer where the slabs were split again.
    pub fn rebalance_by_counts<T: Real, const D: usize>(
        &mut self,
        case: &Case,
        grid: &Grid<T, D>,
        mine: &[f64],
        ranks: &Ranks,
    ) -> Option<Vec<u64>> {
        let all = ranks.gather(mine);
        let counts: Vec<u64> = (0..self.layers).map(|l| all.iter().map(|r| r[l] as u64).sum()).collect();
        if self.slabs.imbalance(&counts) <= self.rebalance_above {
            return None;
        }
        match split_pinned(case, grid, &counts, self.slabs.ranks()) {
            Ok(slabs) if slabs != self.slabs => {
                self.slabs = slabs;
                self.rebalanced += 1;
                Some(counts)
            }
            _ => None,
        }
    }

    pub fn first(&self) -> usize {
        self.slabs.starts[self.rank]
    }

    pub fn end(&self) -> usize {
        self.slabs.starts[self.rank + 1]
    }

    /// The layers (unwrapped) rank r's grid holds: its slab and `halo_layers` each side, clipped at
    /// the ends of a closed axis.
    pub fn window(&self, r: usize) -> (isize, isize) {
        let (first, end) = (self.slabs.starts[r] as isize, self.slabs.starts[r + 1] as isize);
        let reach = self.halo_layers as isize;
        if self.periodic {
            (first - reach, end + reach)
        } else {
            ((first - reach).max(0), (end + reach).min(self.layers as isize))
        }
    }

    /// This rank's grid: the whole grid cut to its window.
    pub fn grid<T: Real, const D: usize>(&self, whole: Grid<T, D>) -> Grid<T, D> {
        let (first, end) = self.window(self.rank);
        whole.with_window(first, end)
    }

    /// Whether rank r's window holds global layer `layer` (or, on a periodic axis, an image of it).
    fn holds(&self, r: usize, layer: usize) -> bool {
        let (a, b) = self.window(r);
        let n = self.layers as isize;
        let l = layer as isize;
        (a..b).contains(&l) || (self.periodic && ((a..b).contains(&(l - n)) || (a..b).contains(&(l + n))))
    }

    /// The neighbouring ranks (below and above, on a periodic axis across the ends), each once, in
    /// rank order: the first `count` of the array.
    pub fn neighbours(&self) -> ([usize; 2], usize) {
        let size = self.slabs.ranks();
        let below = self.rank.checked_sub(1).or(if self.periodic { Some(size - 1) } else { None });
        let above = if self.rank + 1 < size {
            Some(self.rank + 1)
        } else if self.periodic {
            Some(0)
        } else {
            None
        };
        let mut near = [0; 2];
        let mut count = 0;
        for r in [below, above].into_iter().flatten() {
            if r != self.rank && !near[..count].contains(&r) {
                near[count] = r;
                count += 1;
            }
        }
        if count == 2 && near[0] > near[1] {
            near.swap(0, 1);
        }
        (near, count)
    }

    /// Sends each particle outside the slab to the rank whose slab holds it; keeps the order of
    /// one rank's array (module notes). Returns (arrived from lower ranks, left this rank), which
    /// shift the indices of the particles that stayed above the faces.
    pub fn migrate<T: Real, const D: usize>(
        &mut self,
        grid: &Grid<T, D>,
        s: &mut Particles<T, D>,
        pred: &mut Predicted<T, D>,
        ranks: &Ranks,
    ) -> (usize, usize) {
        let size = self.slabs.ranks();
        let (first, end) = (self.first(), self.end());
        let len = record_len::<D>(s.scalar_count);
        let Scratch { keep, leaving, send, send_counts, recv, recv_counts, .. } = &mut self.scratch;
        keep.clear();
        keep.extend(s.pos.iter().map(|x| (first..end).contains(&grid.layer_of(x))));
        leaving.clear();
        for (i, _) in keep.iter().enumerate().filter(|(_, k)| !**k) {
            leaving.push((self.slabs.rank_of(grid.layer_of(&s.pos[i])), i));
        }
        // Each destination's records together, in rank order, each in this rank's array order: sorted
        // by (rank, index), keys that are all distinct, so the in-place unstable sort is exact.
        leaving.sort_unstable();
        send.clear();
        send_counts.clear();
        send_counts.resize(size, 0);
        for &(r, i) in leaving.iter() {
            let at = send.len();
            pack(s, pred, i, send);
            send_counts[r] += send.len() - at;
        }
        let left = leaving.len();
        self.sent.migrated += left as u64;
        self.sent.steps += 1;
        ranks.exchange_into(send, send_counts, recv, recv_counts);
        if left > 0 {
            s.retain(keep);
            pred.retain(s.scalar_count, keep);
        }
        // Nothing comes from this rank itself: what lower ranks sent, then what higher ranks sent.
        let below: usize = recv_counts[..self.rank].iter().sum();
        let arrived_below = prepend(s, pred, &recv[..below]);
        for record in recv[below..].chunks(len) {
            unpack(record, s, pred);
        }
        (arrived_below, left)
    }

    /// Appends copies of the neighbours' particles within `halo_layers` of this slab, in their
    /// ranks' order and each rank's array order; returns how many.
    pub fn halo<T: Real, const D: usize>(
        &mut self,
        grid: &Grid<T, D>,
        s: &mut Particles<T, D>,
        pred: &mut Predicted<T, D>,
        ranks: &Ranks,
    ) -> usize {
        let size = self.slabs.ranks();
        let (near, count) = self.neighbours();
        let near = &near[..count];
        let (first, end) = (self.first(), self.end());
        let len = record_len::<D>(s.scalar_count);
        // Taken out for the loop, which asks `self.holds`, and put back after it.
        let mut sc = std::mem::take(&mut self.scratch);
        // The neighbours are in rank order and `send` holds their records in it: the first one's are
        // packed straight into `send`, the second's beside it and appended (one copy, of half the halo).
        sc.send.clear();
        sc.second.clear();
        for i in 0..s.len() {
            let l = grid.layer_of(&s.pos[i]);
            if l >= first + self.halo_layers && l + self.halo_layers < end {
                continue;
            }
            for (k, &r) in near.iter().enumerate() {
                if self.holds(r, l) {
                    pack(s, pred, i, if k == 0 { &mut sc.send } else { &mut sc.second });
                }
            }
        }
        sc.send_counts.clear();
        sc.send_counts.resize(size, 0);
        if let Some(&r) = near.first() {
            sc.send_counts[r] = sc.send.len();
        }
        if let Some(&r) = near.get(1) {
            sc.send_counts[r] = sc.second.len();
            sc.send.extend_from_slice(&sc.second);
        }
        let before = s.len();
        self.sent.halo += (sc.send.len() / len) as u64;
        ranks.exchange_into(&sc.send, &sc.send_counts, &mut sc.recv, &mut sc.recv_counts);
        for record in sc.recv.chunks(len) {
            unpack(record, s, pred);
        }
        self.scratch = sc;
        self.ghosts = s.len() - before;
        self.ghosts
    }

    /// After the sort: the range of this rank's own particles (its slab's cells).
    pub fn owned(&self, start: &[u32]) -> (usize, usize) {
        let (w0, _) = self.window(self.rank);
        let cell = |layer: usize| (layer as isize - w0) as usize * self.layer_cells;
        (start[cell(self.first())] as usize, start[cell(self.end())] as usize)
    }

    /// The cell starts of this rank's cells, from its own `start` (after `trim`, which counts them
    /// from its first own particle).
    pub fn own_cell_starts(&self, start: &[u32]) -> Vec<u32> {
        let (w0, _) = self.window(self.rank);
        let cell = |layer: usize| (layer as isize - w0) as usize * self.layer_cells;
        start[cell(self.first())..cell(self.end())].to_vec()
    }

    /// Whether global layer `layer` is this rank's.
    pub fn owns(&self, layer: usize) -> bool {
        (self.first()..self.end()).contains(&layer)
    }
}

/// On one rank of several, the slabs split by the whole state's particles and this rank's part of
/// it: its slab's particles, rates and cell starts (the state is in the whole run's order, so the
/// part keeps one rank's order: module notes). Both backends start from it.
pub fn split_state<T: Real, const D: usize>(
    case: &Case,
    state: State<T, D>,
) -> anyhow::Result<(Option<Domain>, State<T, D>)> {
    let ranks = crate::ranks::world();
    if !ranks.is_parallel() {
        return Ok((None, state));
    }
    let grid = Grid::<T, D>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
    let layers: Vec<usize> = state.particles.pos.iter().map(|x| grid.layer_of(x)).collect();
    let domain = Domain::new(case, &grid, &layers, ranks)?;
    let keep: Vec<bool> = layers.iter().map(|&l| domain.owns(l)).collect();
    let State { mut particles, mut tally, time, step, rates, cell_starts } = state;
    if !ranks.is_root() {
        // The counts so far are the whole run's: rank 0 carries them on; the snapshot sums the
        // ranks' (the next id is every rank's).
        tally = Tally { next_id: tally.next_id, ..Tally::default() };
    }
    let ns = particles.scalar_count;
    let first_kept = keep.iter().position(|&k| k).unwrap_or(keep.len());
    particles.retain(&keep);
    let rates = rates.map(|mut r| {
        let mut it = keep.iter();
        r.acc.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        r.drho.retain(|_| *it.next().unwrap());
        crate::step::state::retain_strided(&mut r.dscalar, ns, &keep);
        r
    });
    // The whole grid's starts of this slab's cells, from this rank's first particle; the halo's
    // cells are empty (`trim` leaves them so).
    let cell_starts = cell_starts.map(|whole| {
        let local = domain.grid(grid.clone());
        let (w0, _) = domain.window(domain.rank);
        let cell = |layer: isize| ((layer - w0) as usize) * domain.layer_cells;
        let (a, b) = (domain.first() * domain.layer_cells, domain.end() * domain.layer_cells);
        let own = particles.len() as u32;
        let mut starts = vec![0u32; local.cell_count() + 1];
        let at = cell(domain.first() as isize);
        for (k, c) in (a..b).enumerate() {
            starts[at + k] = whole[c].saturating_sub(first_kept as u32);
        }
        for s in starts.iter_mut().skip(cell(domain.end() as isize)) {
            *s = own;
        }
        starts
    });
    Ok((Some(domain), State { particles, tally, time, step, rates, cell_starts }))
}

/// Values per particle record: position, velocity, density, mass, kind, id, scalars, and the
/// predicted velocity, density and scalars (as f64, which holds f32 and f64 exactly; the id's bits).
pub fn record_len<const D: usize>(scalars: usize) -> usize {
    3 * D + 5 + 2 * scalars
}

fn pack<T: Real, const D: usize>(s: &Particles<T, D>, pred: &Predicted<T, D>, i: usize, out: &mut Vec<f64>) {
    let ns = s.scalar_count;
    out.extend(s.pos[i].iter().map(|x| x.to_f64()));
    out.extend(s.vel[i].iter().map(|x| x.to_f64()));
    out.push(s.rho[i].to_f64());
    out.push(s.mass[i].to_f64());
    out.push(s.kind[i] as f64);
    out.push(f64::from_bits(s.id[i]));
    out.extend(s.scalars[i * ns..(i + 1) * ns].iter().map(|x| x.to_f64()));
    out.extend(pred.vel[i].iter().map(|x| x.to_f64()));
    out.push(pred.rho[i].to_f64());
    out.extend(pred.scalars[i * ns..(i + 1) * ns].iter().map(|x| x.to_f64()));
}

fn unpack<T: Real, const D: usize>(r: &[f64], s: &mut Particles<T, D>, pred: &mut Predicted<T, D>) {
    let ns = s.scalar_count;
    let vector = |at: usize| -> Vector<T, D> { std::array::from_fn(|k| T::from_f64(r[at + k])) };
    let d = D;
    s.push_with_id(
        vector(0),
        vector(d),
        T::from_f64(r[2 * d]),
        T::from_f64(r[2 * d + 1]),
        r[2 * d + 2] as u8,
        r[2 * d + 3].to_bits(),
    );
    let at = 2 * d + 4;
    let first = s.scalars.len() - ns;
    for k in 0..ns {
        s.scalars[first + k] = T::from_f64(r[at + k]);
    }
    pred.vel.push(vector(at + ns));
    pred.rho.push(T::from_f64(r[at + ns + d]));
    pred.scalars.extend(r[at + ns + d + 1..at + 2 * ns + d + 1].iter().map(|&x| T::from_f64(x)));
}

/// Puts the records before the particles held (in their order); returns how many. The held
/// particles move up in place (one memmove per array, no new arrays), since this runs in every step
/// where a particle arrives from a lower rank.
fn prepend<T: Real, const D: usize>(s: &mut Particles<T, D>, pred: &mut Predicted<T, D>, records: &[f64]) -> usize {
    let ns = s.scalar_count;
    let n = records.len() / record_len::<D>(ns);
    if n == 0 {
        return 0;
    }
    let mut front = Particles::with_scalars(0, ns);
    let mut front_pred = Predicted::default();
    for r in records.chunks(record_len::<D>(ns)) {
        unpack(r, &mut front, &mut front_pred);
    }
    s.pos.splice(0..0, front.pos);
    s.vel.splice(0..0, front.vel);
    s.rho.splice(0..0, front.rho);
    s.mass.splice(0..0, front.mass);
    s.kind.splice(0..0, front.kind);
    s.id.splice(0..0, front.id);
    s.scalars.splice(0..0, front.scalars);
    pred.vel.splice(0..0, front_pred.vel);
    pred.rho.splice(0..0, front_pred.rho);
    pred.scalars.splice(0..0, front_pred.scalars);
    n
}

/// Keeps values `a..b` of per-particle arrays (`stride` values per particle).
pub fn keep_range<X: Copy>(values: &mut Vec<X>, (a, b): (usize, usize), stride: usize) {
    values.copy_within(a * stride..b * stride, 0);
    values.truncate((b - a) * stride);
}

/// What every rank sent per step, as one line (rank 0's; a collective).
pub fn traffic_report(sent: &Traffic, record_bytes: usize, ranks: &Ranks) -> String {
    let steps = sent.steps.max(1) as f64;
    let all = ranks.gather(&[sent.halo as f64 / steps, sent.migrated as f64 / steps]);
    let bytes = record_bytes as f64;
    let per_rank: Vec<String> = all
        .iter()
        .enumerate()
        .map(|(r, t)| format!("rank {r}: halo {:.0} B, migration {:.0} B", t[0] * bytes, t[1] * bytes))
        .collect();
    format!("sent per step ({} B per particle record, {} steps): {}", bytes, sent.steps, per_rank.join("; "))
}
