//! `[particles]`: the spacing dx, the smoothing length h and the fluid's fill box.

use super::Validator;
use crate::scene::spec::{DomainSpec, FillSpec, ParticlesSpec};
use crate::scene::{Num, SceneError};

/// What `[particles]` resolves to.
pub(super) struct Particles {
    pub(super) dx: f64,
    pub(super) h: f64,
    pub(super) fill_lo: Vec<f64>,
    pub(super) fill_hi: Vec<f64>,
}

impl Validator<'_> {
    pub(super) fn particles(&self, p: &ParticlesSpec, dom: &DomainSpec, d: usize) -> Result<Particles, SceneError> {
        let (dx, h) = self.spacing(p, dom, d)?;
        let (fill_lo, fill_hi) = self.fill(&p.fill, dom, d, dx)?;
        Ok(Particles { dx, h, fill_lo, fill_hi })
    }

    /// dx and h, against the domain's extent and its periodic axes.
    fn spacing(&self, p: &ParticlesSpec, dom: &DomainSpec, d: usize) -> Result<(f64, f64), SceneError> {
        let dx = p.spacing;
        self.positive("particles.spacing", dx)?;
        if !(p.h_over_dx.is_finite() && p.h_over_dx >= 1.0 && p.h_over_dx <= 4.0) {
            return Err(self.err(
                "particles.h_over_dx",
                format!(
                    "is {}; h must not be smaller than dx, and above 4 the neighbour count explodes: give 1 to 4 (1.2-2 is usual)",
                    Num(p.h_over_dx)
                ),
            ));
        }
        let h = p.h_over_dx * dx;
        for k in 0..d {
            let len = dom.max[k] - dom.min[k];
            if dx > len {
                return Err(self.err(
                    "particles.spacing",
                    format!("dx = {dx} is larger than the domain's extent {len} along axis {k}"),
                ));
            }
            if dom.periodic[k] {
                let n = len / dx;
                if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
                    return Err(self.err(
                        "particles.spacing",
                        format!(
                            "the periodic axis {k} has length {len}, which is {n:.4} spacings; a periodic lattice needs a whole number: use dx = {}",
                            len / n.round().max(1.0)
                        ),
                    ));
                }
                if len < 6.0 * h {
                    return Err(self.err(
                        "domain.max",
                        format!(
                            "the periodic axis {k} is {len} long, less than three kernel supports (6h = {}); enlarge it or reduce dx",
                            6.0 * h
                        ),
                    ));
                }
            }
        }
        Ok((dx, h))
    }

    /// `[particles.fill]`: the box the lattice fills (the domain where min or max is absent).
    fn fill(&self, fill: &FillSpec, dom: &DomainSpec, d: usize, dx: f64) -> Result<(Vec<f64>, Vec<f64>), SceneError> {
        let fill_lo = fill.min.clone().unwrap_or_else(|| dom.min.clone());
        let fill_hi = fill.max.clone().unwrap_or_else(|| dom.max.clone());
        self.vector("particles.fill.min", &fill_lo, d)?;
        self.vector("particles.fill.max", &fill_hi, d)?;
        for k in 0..d {
            if fill_lo[k] < dom.min[k] - 1e-12 || fill_hi[k] > dom.max[k] + 1e-12 {
                return Err(self.err(
                    "particles.fill",
                    format!("the fill box leaves the domain along axis {k}; keep it within domain.min..domain.max"),
                ));
            }
            if fill_hi[k] - fill_lo[k] < dx {
                return Err(self.err(
                    "particles.fill.max",
                    format!("the fill box is thinner than dx along axis {k}; it would hold no particle"),
                ));
            }
            if dom.periodic[k] && (fill_lo[k] > dom.min[k] + 1e-12 || fill_hi[k] < dom.max[k] - 1e-12) {
                return Err(self.err(
                    "particles.fill",
                    format!("axis {k} is periodic, so the fill must span it whole (min and max as the domain's)"),
                ));
            }
        }
        if !(fill.perturbation.is_finite() && (0.0..0.5).contains(&fill.perturbation)) {
            return Err(self.err(
                "particles.fill.perturbation",
                format!("is {}; give a fraction of dx in [0, 0.5)", Num(fill.perturbation)),
            ));
        }
        Ok((fill_lo, fill_hi))
    }
}
