//! The jet's meander apart from its spreading. A time-averaged profile is wider than the jet ever is
//! when the jet sways from side to side: the mean half-width grows by both. This pass measures each
//! snapshot's centre of the flow per height band and averages the profiles about those centres (the
//! jet-centred, or meandering-frame, average), so that the spreading of the jet itself and the rms
//! sway of its centre can be told apart.
//!
//! The centre of band j in one snapshot is the w-weighted mean horizontal position of the fluid within
//! the time-averaged jet region (r below the mean profile's edge) over bands j-2..j+2, 10 dx of height
//! with the default bands. A centre from one band (about 100 particles in the quick 2-D jet, some 20
//! of them carrying most of the weight) would follow the particle noise, and centring on noise makes
//! the centred profile narrower by about b^2/N in variance; five bands cut that bias fivefold, while a
//! sway is coherent over heights of several widths (b is 4-8 dx over the quick jet's fit range).

use super::profiles::{Bins, Frame, Geometry};

/// Bands above and below a band whose fluid also sets its centre.
const CENTRE_HALF_BANDS: usize = 2;

/// The profiles averaged about each snapshot's own centre, and the sway of those centres.
pub(crate) struct Meander {
    /// Bins of the particles shifted by their band's centre in their snapshot.
    pub centred: Bins,
    /// Per band: sums over snapshots of S0 = sum of V w, and of S0 |centre|^2.
    weight: Vec<f64>,
    sway: Vec<f64>,
}

impl Meander {
    pub fn new(g: &Geometry) -> Meander {
        Meander { centred: Bins::new(g), weight: vec![0.0; g.nz], sway: vec![0.0; g.nz] }
    }

    /// Adds one snapshot; `edge` is the mean profile's jet region per band (NaN where no jet).
    pub fn add(&mut self, frame: &Frame, edge: &[f64]) {
        let (nz, dz) = (self.centred.nz, self.centred.dz);
        // Per band: sum of V w, V w x, V w y inside the jet region.
        let mut sums = vec![[0.0f64; 3]; nz];
        let band = |z: f64| (z >= 0.0).then(|| (z / dz) as usize).filter(|&j| j < nz);
        for s in &frame.samples {
            if let Some(j) = band(s.z) {
                if s.r < edge[j] {
                    let vw = s.volume * s.w;
                    let acc = &mut sums[j];
                    acc[0] += vw;
                    acc[1] += vw * s.x;
                    acc[2] += vw * s.y;
                }
            }
        }
        let centres: Vec<Option<(f64, f64)>> = (0..nz)
            .map(|j| {
                let lo = j.saturating_sub(CENTRE_HALF_BANDS);
                let hi = (j + CENTRE_HALF_BANDS).min(nz - 1);
                let [s0, sx, sy] = sums[lo..=hi].iter().fold([0.0; 3], |a, s| [a[0] + s[0], a[1] + s[1], a[2] + s[2]]);
                (edge[j].is_finite() && s0 > 0.0).then(|| (sx / s0, sy / s0))
            })
            .collect();
        for j in 0..nz {
            if let Some((cx, cy)) = centres[j] {
                self.weight[j] += sums[j][0];
                self.sway[j] += sums[j][0] * (cx * cx + cy * cy);
            }
        }
        let shifted: Vec<_> = frame
            .samples
            .iter()
            .map(|s| {
                let mut s = *s;
                if let Some((cx, cy)) = band(s.z).and_then(|j| centres[j]) {
                    s.x -= cx;
                    s.y -= cy;
                    s.r = (s.x * s.x + s.y * s.y).sqrt();
                }
                s
            })
            .collect();
        self.centred.add_samples(&shifted);
    }

    /// Per band, the rms distance of the centre from the source axis, weighted by each snapshot's
    /// volume flux in the band (NaN where no snapshot had a jet there).
    pub fn sway(&self) -> Vec<f64> {
        self.weight.iter().zip(&self.sway).map(|(w, s)| if *w > 0.0 { (s / w).sqrt() } else { f64::NAN }).collect()
    }
}
