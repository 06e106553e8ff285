//! The domain split over ranks (issue 26, a first piece; no rank runs it yet): slabs of whole cell
//! layers along one axis, balanced by particle count. A rank's halo is the `REACH` layers of cells
//! next to each face of its slab, and it must come from one neighbour, so a slab is at least `REACH`
//! layers thick.

use super::layout::REACH;
use std::fmt;

/// How far the busiest rank may lie above the mean before the slabs are split again: a rank 10 %
/// above the mean makes every step 10 % slower than a balanced split would, while a new split moves
/// the particles between the old and the new faces once. A plume changes its particle counts per
/// layer over many steps (the flow fills an ambient that is already there; only the source, the
/// outlet and the open top change the count), so 10 %, checked now and then, rebalances rarely.
pub const REBALANCE_ABOVE: f64 = 1.10;

/// Each rank's slab: layers `starts[r]..starts[r + 1]` of the split axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slabs {
    pub starts: Vec<usize>,
}

/// Why a split cannot be made.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TooThin {
    pub layers: usize,
    pub ranks: usize,
    pub min_layers: usize,
}

impl fmt::Display for TooThin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ranks need slabs of at least {} cell layers each (the halo's reach), {} layers, but the split axis has {}: use at most {} ranks, or a longer domain",
            self.ranks,
            self.min_layers,
            self.ranks * self.min_layers,
            self.layers,
            self.layers / self.min_layers.max(1)
        )
    }
}

impl std::error::Error for TooThin {}

/// Splits the layers (`counts[i]`: the particles in layer i) into `ranks` slabs of at least
/// `min_layers` layers each, balanced by particle count: each face goes where the running count
/// first reaches its share of the total, moved only as far as the thickness bound needs. Without
/// that bound, each slab's count is then within the largest layer's count of total / ranks.
pub fn split(counts: &[u64], ranks: usize, min_layers: usize) -> Result<Slabs, TooThin> {
    let layers = counts.len();
    let min_layers = min_layers.max(1);
    if ranks == 0 || ranks * min_layers > layers {
        return Err(TooThin { layers, ranks, min_layers });
    }
    let total: u64 = counts.iter().sum();
    let mut below = vec![0u64; layers + 1];
    for (i, c) in counts.iter().enumerate() {
        below[i + 1] = below[i] + c;
    }
    let mut starts = vec![0usize; ranks + 1];
    starts[ranks] = layers;
    for r in 1..ranks {
        // The share of ranks 0..r, in integers so that no rounding moves a face.
        let share = |at: usize| below[at] as u128 * ranks as u128 >= total as u128 * r as u128;
        let ideal = (1..=layers).find(|&at| share(at)).unwrap_or(layers);
        // The nearer of the two layers' edges around the share point.
        let ideal = if ideal > 0 && nearer_below(&below, ideal, total, r, ranks) { ideal - 1 } else { ideal };
        let lowest = starts[r - 1] + min_layers;
        let highest = layers - (ranks - r) * min_layers;
        starts[r] = ideal.clamp(lowest, highest);
    }
    Ok(Slabs { starts })
}

/// Whether the face at `at - 1` is nearer the share of ranks 0..r than the face at `at`.
fn nearer_below(below: &[u64], at: usize, total: u64, r: usize, ranks: usize) -> bool {
    let want = total as f64 * r as f64 / ranks as f64;
    (want - below[at - 1] as f64) < (below[at] as f64 - want)
}

/// The split's own check: the slabs of at least `REACH` layers each.
pub fn split_with_halo(counts: &[u64], ranks: usize) -> Result<Slabs, TooThin> {
    split(counts, ranks, REACH)
}

impl Slabs {
    pub fn ranks(&self) -> usize {
        self.starts.len() - 1
    }

    /// The rank whose slab holds layer `layer`.
    pub fn rank_of(&self, layer: usize) -> usize {
        self.starts[1..].partition_point(|&s| s <= layer).min(self.ranks() - 1)
    }

    /// The particles in each rank's slab.
    pub fn loads(&self, counts: &[u64]) -> Vec<u64> {
        self.starts.windows(2).map(|w| counts[w[0]..w[1]].iter().sum()).collect()
    }

    /// The busiest rank's particles over the mean (1 when balanced); rebalance above [`REBALANCE_ABOVE`].
    pub fn imbalance(&self, counts: &[u64]) -> f64 {
        let loads = self.loads(counts);
        let total: u64 = loads.iter().sum();
        if total == 0 {
            return 1.0;
        }
        *loads.iter().max().unwrap() as f64 * loads.len() as f64 / total as f64
    }
}

/// The particles per cell layer along `axis` for positions in a box from `lo` with `layers` layers
/// of width `width` (the neighbour grid's cells, 2h); positions outside are counted in the end layers.
pub fn layer_counts<const D: usize>(
    positions: &[[f64; D]],
    axis: usize,
    lo: f64,
    width: f64,
    layers: usize,
) -> Vec<u64> {
    let mut counts = vec![0u64; layers];
    for x in positions {
        let at = ((x[axis] - lo) / width).floor();
        let at = if at.is_finite() { (at.max(0.0) as usize).min(layers - 1) } else { 0 };
        counts[at] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> u64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *seed >> 33
    }

    fn check_cover(s: &Slabs, layers: usize, ranks: usize, min: usize) {
        assert_eq!((s.starts[0], s.starts[ranks], s.ranks()), (0, layers, ranks));
        assert!(s.starts.windows(2).all(|w| w[1] - w[0] >= min), "{s:?}");
    }

    #[test]
    fn slabs_are_balanced_within_one_layer_and_cover_every_layer() {
        let mut seed = 7;
        let mut free_trials = 0;
        for trial in 0..200 {
            let layers = 8 + (lcg(&mut seed) % 120) as usize;
            let counts: Vec<u64> = (0..layers).map(|_| lcg(&mut seed) % 1000).collect();
            let ranks = 1 + (lcg(&mut seed) as usize % (layers / REACH).min(7));
            let s = split_with_halo(&counts, ranks).unwrap();
            check_cover(&s, layers, ranks, REACH);
            let total: u64 = counts.iter().sum();
            let largest = *counts.iter().max().unwrap() as f64;
            let mean = total as f64 / ranks as f64;
            // Where the thickness bound moved no face, each face lies within half a layer's count of
            // its share, so each slab lies within one layer's count of the mean.
            let free = (1..ranks).all(|r| {
                let (lo, hi) = (s.starts[r - 1] + REACH, layers - (ranks - r) * REACH);
                s.starts[r] > lo && s.starts[r] < hi
            });
            if free {
                free_trials += 1;
                for (r, load) in s.loads(&counts).iter().enumerate() {
                    assert!((*load as f64 - mean).abs() <= largest, "trial {trial}, rank {r}: {load} against {mean}");
                }
            }
        }
        assert!(free_trials > 100, "only {free_trials} trials tested the balance");
    }

    #[test]
    fn uniform_layers_give_equal_slabs_and_a_thin_axis_is_refused_with_the_minimum() {
        let counts = vec![100u64; 60];
        let s = split_with_halo(&counts, 4).unwrap();
        assert_eq!(s.starts, vec![0, 15, 30, 45, 60]);
        assert_eq!(s.imbalance(&counts), 1.0);
        assert_eq!((s.rank_of(0), s.rank_of(14), s.rank_of(15), s.rank_of(59)), (0, 0, 1, 3));
        let err = split_with_halo(&counts[..7], 4).unwrap_err();
        assert_eq!(err, TooThin { layers: 7, ranks: 4, min_layers: REACH });
        let message = err.to_string();
        assert!(message.contains("at least 2 cell layers") && message.contains("at most 3 ranks"), "{message}");
    }

    #[test]
    fn all_particles_in_one_layer_still_give_every_rank_a_halo_thick_slab() {
        let mut counts = vec![0u64; 20];
        counts[3] = 5000;
        let s = split(&counts, 7, 3).unwrap_err();
        assert_eq!((s.layers, s.ranks * s.min_layers), (20, 21));
        let s = split(&counts, 4, 3).unwrap();
        check_cover(&s, 20, 4, 3);
        assert!(s.imbalance(&counts) > REBALANCE_ABOVE);
        assert_eq!(s.loads(&counts).iter().sum::<u64>(), 5000);
    }

    #[test]
    fn layer_counts_put_each_position_in_its_layer() {
        let x = [[0.05, 0.0], [0.15, 0.0], [0.19, 1.0], [-0.5, 0.0], [9.0, 0.0], [f64::NAN, 0.0]];
        assert_eq!(layer_counts(&x, 0, 0.0, 0.1, 3), vec![3, 2, 1]);
        assert_eq!(layer_counts(&x, 1, 0.0, 0.5, 2), vec![5, 1]);
    }
}
