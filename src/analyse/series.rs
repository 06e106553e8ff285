//! Statistics of a quantity sampled once per snapshot. Snapshots a fraction of the flow's correlation
//! time apart are not independent samples: the error of their mean is larger than the spread over
//! sqrt(n) by sqrt(tau), tau the integrated autocorrelation time in snapshot intervals.

/// The standard error of the mean of a series of snapshots: sqrt(s^2 tau / n), s^2 the sample
/// variance and tau = 1 + 2 sum_{k=1}^{W} rho_k the integrated autocorrelation time, summed over the
/// smallest window W >= 5 tau(W) (Sokal 1997, "Monte Carlo methods in statistical mechanics",
/// section 3; the window emcee uses). tau is held at 1 or more: on a series of tens of snapshots a
/// sum below 1 (an anti-correlation, as an oscillation sampled at about half its period gives) is
/// as much the estimate's noise as the flow's, so the error claimed is never below independent
/// samples'. NaN with fewer than two samples.
pub fn standard_error_of_mean(samples: &[f64]) -> f64 {
    let n = samples.len();
    if n < 2 {
        return f64::NAN;
    }
    let mean = samples.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = samples.iter().map(|x| x - mean).collect();
    let autocovariance = |k: usize| d.iter().zip(&d[k..]).map(|(a, b)| a * b).sum::<f64>() / n as f64;
    let c0 = autocovariance(0);
    if c0 == 0.0 {
        return 0.0;
    }
    let variance = c0 * n as f64 / (n - 1) as f64;
    let mut tau = 1.0;
    for k in 1..n {
        tau += 2.0 * autocovariance(k) / c0;
        if k as f64 >= 5.0 * tau {
            break;
        }
    }
    (variance * tau.max(1.0) / n as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standard normal deviates from a fixed seed (xorshift64* and Box-Muller).
    fn normals(n: usize, mut seed: u64) -> Vec<f64> {
        let mut uniform = move || {
            seed ^= seed >> 12;
            seed ^= seed << 25;
            seed ^= seed >> 27;
            ((seed.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n).map(|_| (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos()).collect()
    }

    #[test]
    fn independent_samples_have_the_spread_over_root_n() {
        // tau's estimate over its window of about 5 lags scatters by sqrt(2 (2W + 1)/n) = 7 % here, the
        // error's by half that: 15 % is four times it.
        let x = normals(4000, 7);
        let se = standard_error_of_mean(&x);
        let naive = 1.0 / (x.len() as f64).sqrt();
        assert!((se / naive - 1.0).abs() < 0.15, "standard error {se} against {naive}");
    }

    #[test]
    fn correlated_samples_have_a_larger_error_by_the_root_of_their_correlation_time() {
        // AR(1), x_k = phi x_{k-1} + e_k: variance 1/(1 - phi^2), tau = (1 + phi)/(1 - phi) = 9 at 0.8,
        // so the mean's error is 3 times the spread over sqrt(n). tau's estimate over W of about 45 lags
        // scatters by sqrt(2 (2W + 1)/n) = 10 % at n = 20,000, the error's by 5 %: 15 % is three times it.
        let phi: f64 = 0.8;
        let e = normals(20_000, 11);
        let mut x = Vec::with_capacity(e.len());
        let mut last = 0.0;
        for &ek in &e {
            last = phi * last + ek;
            x.push(last);
        }
        let n = x.len() as f64;
        let exact = (1.0 / (1.0 - phi * phi) * (1.0 + phi) / (1.0 - phi) / n).sqrt();
        let se = standard_error_of_mean(&x);
        assert!((se / exact - 1.0).abs() < 0.15, "standard error {se} against AR(1)'s {exact}");
        let mean = x.iter().sum::<f64>() / n;
        let spread = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
        assert!(se > 2.5 * spread, "standard error {se} against the naive {spread}");
    }

    #[test]
    fn two_snapshots_give_their_half_difference_and_one_gives_nan() {
        assert!((standard_error_of_mean(&[1.0, 3.0]) - 1.0).abs() < 1e-15);
        assert!(standard_error_of_mean(&[1.0]).is_nan());
        assert_eq!(standard_error_of_mean(&[2.0, 2.0, 2.0]), 0.0);
    }
}
