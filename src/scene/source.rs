//! The inflow [`Source`]: its slot or disc, the lattice columns it injects through, and its fluxes'
//! area.

use super::Num;
use super::lattice::{site, sites_along};

/// The most base-lattice sites `Source::lattice_columns` counts one by one (a second or so).
const MAX_COUNTED_SITES: f64 = 1e8;

/// An inflow slot (2-D) or disc (3-D) in the base.
#[derive(Clone, Debug)]
pub struct Source {
    /// Horizontal coordinates of the centre (dimension - 1 of them).
    pub centre: Vec<f64>,
    /// Slot width or disc diameter.
    pub width: f64,
    pub velocity: f64,
    pub buoyancy: f64,
    /// Lattice columns of the base inside the slot or disc: the source injects through these, each
    /// dx^(dimension - 1) across.
    pub columns: usize,
    /// The area those columns cover, in the top-hat convention of [`Source::area`].
    pub resolved_area: f64,
}

impl Source {
    pub(super) fn new(
        centre: Vec<f64>,
        width: f64,
        velocity: f64,
        buoyancy: f64,
        lo: &[f64],
        hi: &[f64],
        dx: f64,
    ) -> Source {
        let mut s = Source { centre, width, velocity, buoyancy, columns: 0, resolved_area: 0.0 };
        s.columns = s.lattice_columns(lo, hi, dx);
        let covered = s.columns as f64 * dx.powi(lo.len() as i32);
        let resolved = if lo.len() == 1 { covered } else { covered / std::f64::consts::PI };
        // A spacing that divides the width resolves it: keep the nominal value to the last bit, so that
        // such a run does not change with the rounding of columns x dx.
        let nominal = s.nominal_area(lo.len() + 1);
        s.resolved_area = if (resolved / nominal - 1.0).abs() < 1e-9 { nominal } else { resolved };
        s
    }

    /// Whether a horizontal position (the first dimension - 1 coordinates) lies in the slot or disc.
    /// A site on the edge counts as inside whatever the rounding of its coordinates: a slot n dx wide
    /// centred between two sites for an odd n has sites exactly on both edges, and a tie decided by
    /// rounding would make the source's width depend on the last bit of its centre.
    pub fn contains(&self, x: &[f64]) -> bool {
        let r2: f64 = self.centre.iter().zip(x).map(|(c, x)| (x - c) * (x - c)).sum();
        r2 <= 0.25 * self.width * self.width * (1.0 + 1e-9)
    }

    /// Columns of the base lattice (sites lo + (i + 1/2) dx, as `init::lattice` places them) that
    /// `contains` takes in, counted over the source's bounding box only.
    fn lattice_columns(&self, lo: &[f64], hi: &[f64], dx: f64) -> usize {
        let ranges: Vec<std::ops::Range<usize>> = (0..lo.len())
            .map(|k| {
                let n = sites_along(lo[k], hi[k], dx) as usize;
                let first = ((self.centre[k] - 0.5 * self.width - lo[k]) / dx - 1.0).floor().max(0.0) as usize;
                let last = (((self.centre[k] + 0.5 * self.width - lo[k]) / dx + 1.0).ceil().max(0.0) as usize).min(n);
                first.min(last)..last
            })
            .collect();
        // A disc of a million sites across (a slip in the spacing) would take hours to count here,
        // before the particle count refuses the scene: estimate its columns from its cross-section
        // instead, which that refusal needs no more precisely.
        let sites: f64 = ranges.iter().map(|r| r.len() as f64).product();
        if sites > MAX_COUNTED_SITES {
            let cross_section =
                if lo.len() == 1 { self.width } else { std::f64::consts::PI * 0.25 * self.width * self.width };
            return (cross_section / dx.powi(lo.len() as i32)).round() as usize;
        }
        let coordinate = |k: usize, i: usize| site(lo[k], i, dx);
        match ranges.len() {
            1 => ranges[0].clone().filter(|&i| self.contains(&[coordinate(0, i)])).count(),
            _ => ranges[0]
                .clone()
                .flat_map(|i| ranges[1].clone().map(move |j| (i, j)))
                .filter(|&(i, j)| self.contains(&[coordinate(0, i), coordinate(1, j)]))
                .count(),
        }
    }

    /// Top-hat source scales (docs/physics.md; no pi): area A (slot width, or disc radius squared),
    /// volume flux Q0 = A w0, momentum flux M0 = A w0^2, buoyancy flux F0 = A w0 b0. A is the area the
    /// lattice resolves (`resolved_area`): the source injects through whole columns of dx, so a slot
    /// 2.8 dx wide injects through 2 or 3 of them and a disc through the sites inside it, and these
    /// are the fluxes the run has (the eddy viscosity and the analysis use them).
    pub fn area(&self) -> f64 {
        self.resolved_area
    }

    /// A warning where the resolved area differs from the nominal one by more than 1 %: the fluxes
    /// then differ from what the scene's width implies, and the fix is a spacing that divides it.
    pub fn resolution_note(&self, dimension: usize, dx: f64) -> Option<String> {
        let ratio = self.resolved_area / self.nominal_area(dimension);
        if (ratio - 1.0).abs() <= 0.01 {
            return None;
        }
        let across = self.width / dx;
        let n = across.round().max(2.0);
        let (shape, fix) = if dimension == 3 {
            ("disc", "a finer spacing resolves it better".to_string())
        } else {
            // A slot n dx wide holds n columns unless its edges fall on sites, which happens for an odd
            // n centred between two sites or an even n centred on one.
            let spacing = if (across - n).abs() < 1e-6 {
                format!("the width is {n:.0} spacings")
            } else {
                format!("a spacing that divides the width (width / n, e.g. {} for n = {n:.0})", Num(self.width / n))
            };
            let fix = format!(
                "{spacing} resolves it when the slot's edges fall between sites (sites at domain.min + (i + 1/2) dx): centre it on a site for an odd count, between two for an even one"
            );
            ("slot", fix)
        };
        Some(format!(
            "note: the {shape} of width {} holds {} lattice column(s) of dx = {}, so it injects through {:+.1} % of its nominal area; Q0, M0, F0, the eddy viscosity and the analysis use the injected fluxes; {fix}",
            Num(self.width),
            self.columns,
            Num(dx),
            100.0 * (ratio - 1.0)
        ))
    }

    /// The area the scene asked for: the slot width, or the disc's radius squared.
    pub fn nominal_area(&self, dimension: usize) -> f64 {
        if dimension == 2 { self.width } else { 0.25 * self.width * self.width }
    }
}
