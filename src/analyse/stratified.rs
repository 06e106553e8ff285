//! Per-snapshot numbers (the top of the tracer, the lateral extent of the marked fluid) and, for a
//! plume in a stratified ambient, the rise height z_max and the spreading height z_n.

use super::Profiles;
use super::profiles::{Bins, Frame};

/// Fluid with more than this tracer concentration counts as plume fluid (5 % source fluid): low
/// enough to follow the diluted intrusion, high enough to ignore the diffusion halo.
pub const TRACER_THRESHOLD: f64 = 0.05;
/// The k-th highest (or farthest) marked particle defines the top (or lateral extent), so that up to
/// K_OUTLIER - 1 isolated particles (shed from the cap, or diffused) do not set it.
pub const K_OUTLIER: usize = 5;
/// The intrusion is the marked fluid farther from the axis than this fraction of z_max: about 2.5
/// plume half-widths at z_max (planar top-hat half-width alpha z with alpha about 0.1), so the plume
/// itself and its cap are left out.
pub const INTRUSION_RADIUS: f64 = 0.25;

/// One snapshot's numbers for the time series (timeseries.csv).
#[derive(Clone, Debug)]
pub struct FrameStats {
    pub time: f64,
    pub step: u64,
    pub fluid: usize,
    /// Sum of V c over the fluid: the volume of source fluid (NaN without a tracer).
    pub tracer_volume: f64,
    /// Height above the source of the K_OUTLIER-th highest particle with c > TRACER_THRESHOLD.
    pub top: f64,
    /// Horizontal distance from the axis of the K_OUTLIER-th farthest such particle: the front of the
    /// intrusion (capped by half the periodic box).
    pub lateral: f64,
}

pub(crate) fn frame_stats(frame: &Frame) -> FrameStats {
    let nan = f64::NAN;
    let mut stats = FrameStats {
        time: frame.time,
        step: frame.step,
        fluid: frame.samples.len(),
        tracer_volume: nan,
        top: nan,
        lateral: nan,
    };
    if !frame.has_tracer {
        return stats;
    }
    stats.tracer_volume = frame.samples.iter().map(|s| s.volume * s.c).sum();
    let marked: Vec<_> = frame.samples.iter().filter(|s| s.c > TRACER_THRESHOLD && s.z >= 0.0).collect();
    stats.top = kth_largest(marked.iter().map(|s| s.z).collect());
    stats.lateral = kth_largest(marked.iter().map(|s| s.r).collect());
    stats
}

/// The K_OUTLIER-th largest value, or the smallest where there are fewer; NaN for none.
fn kth_largest(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| b.total_cmp(a));
    v[(K_OUTLIER - 1).min(v.len() - 1)]
}

/// The highest rise of the marked fluid over the run (the initial plume's overshoot included).
pub(crate) fn z_max(frames: &[FrameStats]) -> f64 {
    frames.iter().map(|f| f.top).filter(|t| t.is_finite()).fold(f64::NAN, f64::max)
}

/// The mean top of the marked fluid over the averaging window: the steady plume's rise height.
pub(crate) fn mean_top(frames: &[FrameStats], (t0, t1): (f64, f64)) -> f64 {
    let tops: Vec<f64> =
        frames.iter().filter(|f| f.time >= t0 && f.time <= t1 && f.top.is_finite()).map(|f| f.top).collect();
    if tops.is_empty() { f64::NAN } else { tops.iter().sum::<f64>() / tops.len() as f64 }
}

/// The spreading height: the tracer-weighted (sum of V c) mean height of the fluid farther than
/// INTRUSION_RADIUS z_max from the axis, over the averaging window.
pub(crate) fn z_n(bins: &Bins, z_max: f64) -> f64 {
    if !z_max.is_finite() {
        return f64::NAN;
    }
    let r_min = INTRUSION_RADIUS * z_max;
    let (mut weight, mut moment) = (0.0, 0.0);
    for j in 0..bins.nz {
        for k in (0..bins.nr).filter(|&k| k as f64 * bins.dr >= r_min) {
            let v = bins.tracer_volume(j, k);
            weight += v;
            moment += v * bins.z(j);
        }
    }
    if weight > 0.0 { moment / weight } else { f64::NAN }
}

/// The momentum flux has fallen to this fraction of its peak at the rise height z_M: MTT's M reaches
/// zero there, but the measured one keeps a floor from the net outflow through the box (w = Q0/L
/// everywhere above the intrusion) and the noise.
pub const M_FRACTION: f64 = 0.05;

/// The rise height of the time-averaged plume: the lowest height above the peak of M(z) where M falls
/// below M_FRACTION of the peak.
pub(crate) fn z_m(p: &Profiles) -> f64 {
    let Some((peak, m_peak)) =
        p.m.iter().enumerate().filter(|(_, m)| m.is_finite()).max_by(|a, b| a.1.total_cmp(b.1)).map(|(j, &m)| (j, m))
    else {
        return f64::NAN;
    };
    (peak..p.z.len()).find(|&j| p.m[j].is_nan() || p.m[j] < M_FRACTION * m_peak).map_or(f64::NAN, |j| p.z[j])
}

/// The neutral buoyancy height of the time-averaged plume, MTT's z_n: the lowest height where the
/// mean buoyancy flux F(z), positive above the source, reaches zero (linear between the bands).
pub(crate) fn z_f(p: &Profiles) -> f64 {
    let rising = p.f.iter().position(|f| f.is_finite() && *f > 0.0);
    let Some(first) = rising else { return f64::NAN };
    for j in first..p.z.len().saturating_sub(1) {
        let (a, b) = (p.f[j], p.f[j + 1]);
        if a > 0.0 && b <= 0.0 {
            return p.z[j] + (p.z[j + 1] - p.z[j]) * a / (a - b);
        }
    }
    f64::NAN
}
