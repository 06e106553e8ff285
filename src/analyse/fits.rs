//! Least-squares fits over the self-similar range: the entrainment coefficient, spreading rates, power
//! laws and the constancy of the fluxes that theory holds constant.

use super::Profiles;

/// What the fits give; NaN where the range holds fewer than [`MIN_POINTS`] usable bands.
pub(crate) struct Fit {
    pub points: usize,
    pub alpha: f64,
    /// The same fit to the Gaussian definition's fluxes (Profiles::q_gauss, m_gauss).
    pub alpha_gauss: f64,
    pub spreading_top_hat: f64,
    pub spreading_half: f64,
    /// d b_1/2/dz of the jet-centred profile, and the mean of sway/b_1/2 (centred) over the range.
    pub spreading_half_centred: f64,
    pub sway_over_b_half: f64,
    pub virtual_origin: f64,
    pub exponent_q: f64,
    pub exponent_m: f64,
    /// The same about the virtual origin: n in Q, M ~ (z - z_v)^n (NaN where z_v is not below the range).
    pub exponent_q_virtual: f64,
    pub exponent_m_virtual: f64,
    pub exponent_wc_virtual: f64,
    /// Where the line fitted to b_1/2 is zero, and n in w_c ~ (z - that)^n: the half-width sees the
    /// core only, where the top-hat width Q/M^(1/2) (round) carries the jet region's truncation of a
    /// profile with tails (docs/physics.md, "What the model's alpha measures").
    pub virtual_origin_half: f64,
    pub exponent_wc_half_origin: f64,
    pub exponent_f: f64,
    pub exponent_wc: f64,
    /// (mean, max |value/mean - 1|) over the range.
    pub m: (f64, f64),
    /// The same for the flow force M + M_pressure.
    pub flow_force: (f64, f64),
    /// Means over the range of M_pressure / M and of lateral_stress / M.
    pub pressure_share: f64,
    pub lateral_stress_share: f64,
    pub f: (f64, f64),
    pub c: (f64, f64),
    pub q_ratio: f64,
    pub wc_ratio: f64,
    /// Slope s of the line fitted to 1/w_c^k over the range (k = 1 round, 2 planar): the jet's
    /// centreline decay, 1/w_c = s (z - z0) round, 1/w_c^2 = s (z - z0) planar.
    pub decay_slope: f64,
}

/// A line needs two points; three make its slope mean something.
const MIN_POINTS: usize = 3;

pub(crate) fn fit(p: &Profiles, dimension: usize, (z0, z1): (f64, f64)) -> Fit {
    // Bands in the range with a jet in them (upward flow on the axis, positive fluxes).
    let idx: Vec<usize> =
        (0..p.z.len()).filter(|&j| p.z[j] >= z0 && p.z[j] <= z1 && p.q[j] > 0.0 && p.m[j] > 0.0).collect();
    let pick = |v: &[f64]| -> (Vec<f64>, Vec<f64>) {
        idx.iter().filter(|&&j| v[j].is_finite()).map(|&j| (p.z[j], v[j])).unzip()
    };
    let (z, q) = pick(&p.q);
    let (_, m) = pick(&p.m);
    let (zb, b) = pick(&p.b_top_hat);
    let (zh, bh) = pick(&p.b_half);
    let (zw, wc) = pick(&p.w_c);
    let (zhc, bhc) = if p.b_half_centred.len() == p.z.len() { pick(&p.b_half_centred) } else { (vec![], vec![]) };
    let sway_ratio: Vec<f64> = if p.sway.len() == p.z.len() {
        let ratio: Vec<f64> = p.sway.iter().zip(&p.b_half_centred).map(|(s, b)| s / b).collect();
        pick(&ratio).1
    } else {
        vec![]
    };
    let (zf, f) = pick(&p.f);
    let (_, c) = pick(&p.c);
    // Bins::profiles fills M_pressure and lateral_stress for every band, as it does M.
    let per_m = |v: &[f64]| -> Vec<f64> { p.m.iter().zip(v).map(|(m, x)| x / m).collect() };
    let flow_force: Vec<f64> = p.m.iter().zip(&p.m_pressure).map(|(m, e)| m + e).collect();
    // The Gaussian fluxes exist where the half-width does.
    let gauss: Vec<usize> = idx.iter().copied().filter(|&j| p.q_gauss[j] > 0.0 && p.m_gauss[j] > 0.0).collect();
    let at = |v: &[f64]| -> Vec<f64> { gauss.iter().map(|&j| v[j]).collect() };
    let (zg, qg, mg) = (at(&p.z), at(&p.q_gauss), at(&p.m_gauss));
    let top_hat_line = linear(&zb, &b);
    let ratio = |v: &[f64]| if v.len() >= 2 { v[v.len() - 1] / v[0] } else { f64::NAN };
    let virtual_origin = top_hat_line.map_or(f64::NAN, |(a, s)| -a / s);
    let half_line = linear(&zh, &bh);
    let virtual_origin_half = half_line.map_or(f64::NAN, |(a, s)| -a / s);
    let about = |origin: f64| -> Vec<f64> { zw.iter().map(|z| z - origin).collect() };
    // Heights above the virtual origin: a finite source's plume grows like a point source's placed
    // there (a pure line plume's origin lies Q0 / (2 alpha)^(2/3) F0^(1/3) below the source, 4.6 slot
    // widths for the quick plume), so its power laws hold in z - z_v, not in z.
    let above: Vec<f64> = z.iter().map(|z| z - virtual_origin).collect();
    Fit {
        points: z.len(),
        alpha: entrainment(&z, &q, &m, dimension),
        alpha_gauss: entrainment(&zg, &qg, &mg, dimension),
        spreading_top_hat: top_hat_line.map_or(f64::NAN, |(_, s)| s),
        spreading_half: half_line.map_or(f64::NAN, |(_, s)| s),
        spreading_half_centred: linear(&zhc, &bhc).map_or(f64::NAN, |(_, s)| s),
        sway_over_b_half: deviation(&sway_ratio).0,
        virtual_origin,
        exponent_q: power_exponent(&z, &q),
        exponent_m: power_exponent(&z, &m),
        exponent_q_virtual: power_exponent(&above, &q),
        exponent_m_virtual: power_exponent(&above, &m),
        exponent_wc_virtual: power_exponent(&about(virtual_origin), &wc),
        virtual_origin_half,
        exponent_wc_half_origin: power_exponent(&about(virtual_origin_half), &wc),
        exponent_f: power_exponent(&zf, &f),
        exponent_wc: power_exponent(&zw, &wc),
        m: deviation(&m),
        flow_force: deviation(&pick(&flow_force).1),
        pressure_share: deviation(&pick(&per_m(&p.m_pressure)).1).0,
        lateral_stress_share: deviation(&pick(&per_m(&p.lateral_stress)).1).0,
        f: deviation(&f),
        c: deviation(&c),
        q_ratio: ratio(&q),
        wc_ratio: ratio(&wc),
        decay_slope: {
            // A similarity jet's w_c ~ (z - z0)^(-1) round, (z - z0)^(-1/2) planar: 1/w_c^k is a line
            // in z whatever its virtual origin z0.
            let k = if dimension == 2 { 2 } else { 1 };
            let inverse: Vec<f64> = wc.iter().map(|w| w.powi(-k)).collect();
            linear(&zw, &inverse).map_or(f64::NAN, |(_, s)| s)
        },
    }
}

/// Least-squares line y = a + b x: Some((a, b)) from at least [`MIN_POINTS`] points.
pub(crate) fn linear(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n < MIN_POINTS || y.len() != n {
        return None;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n as f64, y.iter().sum::<f64>() / n as f64);
    let sxx: f64 = x.iter().map(|x| (x - mx) * (x - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(x, y)| (x - mx) * (y - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    Some((my - b * mx, b))
}

/// Exponent n of y ~ z^n (a line through ln z, ln y; origin at the source): NaN unless every y > 0.
pub(crate) fn power_exponent(z: &[f64], y: &[f64]) -> f64 {
    if !z.iter().chain(y).all(|&v| v > 0.0) {
        return f64::NAN;
    }
    let lz: Vec<f64> = z.iter().map(|z| z.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|y| y.ln()).collect();
    linear(&lz, &ly).map_or(f64::NAN, |(_, n)| n)
}

/// Mean and the largest |y/mean - 1|.
pub(crate) fn deviation(y: &[f64]) -> (f64, f64) {
    if y.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    if mean == 0.0 || mean.is_nan() {
        return (mean, f64::NAN); // a flux that is zero throughout (F of a jet) has no relative variation
    }
    (mean, y.iter().map(|v| (v / mean - 1.0).abs()).fold(0.0, f64::max))
}

/// The top-hat entrainment coefficient from the MTT volume equation dQ/dz = 2 alpha g(z), with
/// g = M^(1/2) (round) or M/Q (planar). Fitted in integral form, Q(z) = Q(z0) + alpha G(z) with
/// G(z) = integral from z0 of 2 g (trapezoidal rule over the bands), by least squares on the line
/// Q = a + alpha G: integrating avoids differentiating noisy profiles, and holds for jets, plumes and
/// anything between (the law does not assume a power law).
pub(crate) fn entrainment(z: &[f64], q: &[f64], m: &[f64], dimension: usize) -> f64 {
    if z.len() < MIN_POINTS {
        return f64::NAN;
    }
    let g: Vec<f64> = (0..z.len()).map(|i| 2.0 * if dimension == 2 { m[i] / q[i] } else { m[i].sqrt() }).collect();
    let mut integral = vec![0.0; z.len()];
    for i in 1..z.len() {
        integral[i] = integral[i - 1] + 0.5 * (g[i] + g[i - 1]) * (z[i] - z[i - 1]);
    }
    linear(&integral, q).map_or(f64::NAN, |(_, alpha)| alpha)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entrainment_of_an_exact_planar_jet() {
        // Q = 2 (alpha M z)^(1/2) with M constant solves dQ/dz = 2 alpha M/Q exactly; on 40 points the
        // trapezoidal rule errs by O(dz^2 Q'''), far below 1e-3 here.
        let (alpha, m0) = (0.1, 0.05);
        let z: Vec<f64> = (0..40).map(|i| 0.3 + 0.02 * i as f64).collect();
        let q: Vec<f64> = z.iter().map(|z| 2.0 * (alpha * m0 * z).sqrt()).collect();
        let m = vec![m0; z.len()];
        assert!((entrainment(&z, &q, &m, 2) / alpha - 1.0).abs() < 1e-3);
        assert!((power_exponent(&z, &q) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn entrainment_of_an_exact_round_plume() {
        // MTT round plume (REFERENCE.md): M = (9 alpha F/10)^(2/3) z^(4/3), Q = (6 alpha/5)(9 alpha/10)^(1/3)
        // F^(1/3) z^(5/3).
        let (alpha, f): (f64, f64) = (0.12, 0.01);
        let z: Vec<f64> = (0..40).map(|i| 0.3 + 0.02 * i as f64).collect();
        let m: Vec<f64> = z.iter().map(|z| (0.9 * alpha * f).powf(2.0 / 3.0) * z.powf(4.0 / 3.0)).collect();
        let q: Vec<f64> = z.iter().map(|z| 1.2 * alpha * (0.9 * alpha).cbrt() * f.cbrt() * z.powf(5.0 / 3.0)).collect();
        assert!((entrainment(&z, &q, &m, 3) / alpha - 1.0).abs() < 1e-3);
    }
}
