//! The uniform cell grid for neighbour search: cells at least half a kernel support (h) wide, so the
//! neighbours of a particle lie within REACH = 2 cells of its own along every axis: 5^D cells, whose
//! volume (5h)^D is 30 % (2-D) to 42 % (3-D) smaller than the 3^D cells of side 2h, and so are the
//! candidates tested. Periodic axes wrap; on the others, positions outside the grid are clamped into
//! the edge cells, which keeps the search exact.

use crate::real::{Real, Vector};

pub use crate::step::layout::REACH;
const WIDTH: usize = 2 * REACH + 1;
/// Largest number of runs: one per row of the 5^D block, split in up to three at a periodic seam.
const MAX_RUNS: usize = 3 * WIDTH.pow(2);

#[derive(Clone, Debug)]
pub struct Grid<T, const D: usize> {
    pub lo: Vector<T, D>,
    pub length: Vector<T, D>,
    pub cells: [usize; D],
    pub periodic: [bool; D],
    pub inv_cell: Vector<T, D>,
    /// On one rank of several, the layers along the last axis that this rank's grid holds.
    pub window: Option<Window>,
}

/// A rank's part of the grid along the last (slowest) axis: layers `first..first + cells[D - 1]` of
/// the whole grid's `layers`, numbered without wrapping, so that a periodic axis's halo below layer
/// 0 is at -1, -2 (`cpu::domain`). A position's layer is found on the whole grid (the same
/// arithmetic as one rank's, so every rank puts a particle in the same cell) and then placed in the
/// window; a neighbour cell's periodic image offset is the difference of the two layers' images,
/// as the whole grid's wrap gives it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    pub first: isize,
    pub layers: usize,
}

impl<T: Real, const D: usize> Grid<T, D> {
    /// Grid over [lo, hi) for a kernel of support radius `support`.
    pub fn new(lo: &[f64], hi: &[f64], periodic: &[bool], support: f64) -> Self {
        let min_cell = support / REACH as f64;
        let cells: [usize; D] = std::array::from_fn(|k| (((hi[k] - lo[k]) / min_cell).floor() as usize).max(1));
        // Scene validation keeps periodic axes at least 6h long, so that no cell is visited twice.
        debug_assert!((0..D).all(|k| !periodic[k] || cells[k] >= WIDTH), "periodic axis shorter than 5 cells");
        Grid {
            lo: std::array::from_fn(|k| T::from_f64(lo[k])),
            length: std::array::from_fn(|k| T::from_f64(hi[k] - lo[k])),
            cells,
            periodic: std::array::from_fn(|k| periodic[k]),
            inv_cell: std::array::from_fn(|k| T::from_f64(cells[k] as f64 / (hi[k] - lo[k]))),
            window: None,
        }
    }

    /// Sets the window's extent: layers `first..end` (unwrapped) of the whole grid.
    pub fn with_window(mut self, first: isize, end: isize) -> Self {
        let layers = match self.window {
            Some(w) => w.layers,
            None => self.cells[D - 1],
        };
        debug_assert!(end - first <= layers as isize || !self.periodic[D - 1], "a window longer than the axis");
        self.window = Some(Window { first, layers });
        self.cells[D - 1] = (end - first) as usize;
        self
    }

    /// The whole grid's layers along the last axis.
    pub fn global_layers(&self) -> usize {
        self.window.map_or(self.cells[D - 1], |w| w.layers)
    }

    /// The unwrapped global layer of local layer `l` along the last axis.
    pub fn global_layer(&self, l: usize) -> isize {
        l as isize + self.window.map_or(0, |w| w.first)
    }

    /// A position's layer along the last axis on the whole grid (clamped as `coords` clamps).
    #[inline(always)]
    pub fn layer_of(&self, x: &Vector<T, D>) -> usize {
        let k = D - 1;
        let c = ((x[k] - self.lo[k]) * self.inv_cell[k]).floor().to_f64();
        c.max(0.0).min((self.global_layers() - 1) as f64) as usize
    }

    pub fn cell_count(&self) -> usize {
        self.cells.iter().product()
    }

    #[inline(always)]
    pub fn coords(&self, x: &Vector<T, D>) -> [usize; D] {
        let mut c: [usize; D] = std::array::from_fn(|k| {
            let c = ((x[k] - self.lo[k]) * self.inv_cell[k]).floor().to_f64();
            // Clamp: rounding at the periodic seam, and particles beyond a non-periodic side.
            c.max(0.0).min((self.cells[k] - 1) as f64) as usize
        });
        if let Some(w) = self.window {
            c[D - 1] = self.window_layer(self.layer_of(x), w);
        }
        c
    }

    /// Where global layer `layer` lies in the window: itself, or on a periodic axis its image one
    /// axis length below or above (a window shorter than the axis holds at most one of them).
    #[inline(always)]
    fn window_layer(&self, layer: usize, w: Window) -> usize {
        let (n, local) = (w.layers as isize, self.cells[D - 1] as isize);
        let at = |u: isize| (u - w.first >= 0 && u - w.first < local).then_some((u - w.first) as usize);
        let l = layer as isize;
        let found = at(l).or_else(|| if self.periodic[D - 1] { at(l - n).or_else(|| at(l + n)) } else { None });
        debug_assert!(found.is_some(), "layer {layer} outside the window {w:?} of {local} layers");
        found.unwrap_or(if l < w.first { 0 } else { (local - 1) as usize })
    }

    #[inline(always)]
    pub fn linear(&self, c: &[usize; D]) -> usize {
        let mut idx = 0;
        for k in (0..D).rev() {
            idx = idx * self.cells[k] + c[k];
        }
        idx
    }

    #[inline(always)]
    pub fn cell_of(&self, x: &Vector<T, D>) -> usize {
        self.linear(&self.coords(x))
    }

    /// The runs of `for_each_neighbour_run` as a list, so that a caller's loop over them can keep its
    /// sums in registers (sums captured by a closure go through memory at every pair).
    #[inline(always)]
    pub fn neighbour_runs(&self, c: &[usize; D]) -> NeighbourRuns<T, D> {
        let mut runs = NeighbourRuns { len: 0, runs: [(0, 0, [T::ZERO; D]); MAX_RUNS] };
        self.for_each_neighbour_run(c, |first, last, shift| {
            runs.runs[runs.len] = (first, last, shift);
            runs.len += 1;
        });
        runs
    }

    /// Calls `f(first_cell, last_cell, shift)` for each run of neighbouring cells that lie next to each
    /// other in memory (a row along axis 0); `shift` is the periodic image offset to add to positions
    /// in that run. Cells are visited in a fixed order, so sums over them are deterministic.
    #[inline(always)]
    pub fn for_each_neighbour_run(&self, c: &[usize; D], mut f: impl FnMut(usize, usize, Vector<T, D>)) {
        // Offsets of the axes above 0, as a base-WIDTH counter.
        let rows = WIDTH.pow(D as u32 - 1);
        let reach = REACH as isize;
        'rows: for r in 0..rows {
            let mut cell = *c;
            let mut shift = [T::ZERO; D];
            let mut code = r;
            for k in 1..D {
                let o = (code % WIDTH) as isize - reach;
                code /= WIDTH;
                let n = self.cells[k] as isize;
                if let (Some(w), true) = (self.window, k == D - 1) {
                    // A rank's window: no wrap inside it; the image offset is the difference of the
                    // two layers' images on the whole axis (0 on a closed axis, where the window
                    // never reaches past the ends).
                    let ck = c[k] as isize + o;
                    if ck < 0 || ck >= n {
                        continue 'rows;
                    }
                    let layers = w.layers as isize;
                    let image = |local: isize| (local + w.first).div_euclid(layers);
                    let images = image(ck) - image(c[k] as isize);
                    if images != 0 {
                        shift[k] = if images < 0 { -self.length[k] } else { self.length[k] };
                    }
                    cell[k] = ck as usize;
                    continue;
                }
                let mut ck = c[k] as isize + o;
                if ck < 0 || ck >= n {
                    if !self.periodic[k] {
                        continue 'rows;
                    }
                    shift[k] = if ck < 0 { -self.length[k] } else { self.length[k] };
                    ck = ck.rem_euclid(n);
                }
                cell[k] = ck as usize;
            }
            let n0 = self.cells[0] as isize;
            let c0 = c[0] as isize;
            let (a, b) = (c0 - reach, c0 + reach);
            // The part inside the grid is one run; on a periodic axis the parts past either edge wrap
            // to the other edge as one run each (the grid has at least WIDTH cells there).
            let lo = a.max(0);
            let hi = b.min(n0 - 1);
            cell[0] = lo as usize;
            let first = self.linear(&cell);
            f(first, first + (hi - lo) as usize, shift);
            if self.periodic[0] && n0 >= WIDTH as isize {
                if a < 0 {
                    let mut s = shift;
                    s[0] = -self.length[0];
                    cell[0] = (n0 + a) as usize;
                    let w = self.linear(&cell);
                    f(w, w + (-a - 1) as usize, s);
                }
                if b >= n0 {
                    let mut s = shift;
                    s[0] = self.length[0];
                    cell[0] = 0;
                    let w = self.linear(&cell);
                    f(w, w + (b - n0) as usize, s);
                }
            }
        }
    }
}

pub struct NeighbourRuns<T, const D: usize> {
    len: usize,
    runs: [(usize, usize, Vector<T, D>); MAX_RUNS],
}

impl<T, const D: usize> NeighbourRuns<T, D> {
    pub fn as_slice(&self) -> &[(usize, usize, Vector<T, D>)] {
        &self.runs[..self.len]
    }
}
