//! Top-hat similarity theory (Morton, Taylor & Turner 1956) and literature values, as collected in
//! ../shared/REFERENCE.md. Fluxes without pi (round Q = b^2 w, M = b^2 w^2, F = b^2 w g'; planar per
//! unit length Q = b w, ...), z the height above the virtual origin (the analysis puts it at the source).

use crate::scene::{Case, Similarity, similarity};

/// Planar jet velocity half-width spreading rate d b_1/2/dz, 0.10-0.11 (REFERENCE.md, "Planar"; Deo,
/// Mi & Nathan 2007 show it depends on the nozzle).
pub const PLANAR_JET_SPREADING: (f64, f64) = (0.10, 0.11);
/// Round jet half-width spreading rate: 0.094 (Hussein, Capp & George 1994), 0.096 (Panchapakesan &
/// Lumley 1993), 0.086 (Wygnanski & Fiedler 1969) (REFERENCE.md).
pub const ROUND_JET_SPREADING: (f64, f64) = (0.086, 0.096);
/// The two experiments issue 27 names: d b_1/2/dz 0.094 (Hussein, Capp & George 1994, JFM 258) and
/// 0.096 (Panchapakesan & Lumley 1993, JFM 246), and their centreline decay constants B in
/// w_c/w0 = B d/(z - z0), 5.8 and 6.06 (REFERENCE.md).
pub const ROUND_JET_SPREADING_HCG_PL: (f64, f64) = (0.094, 0.096);
pub const ROUND_JET_DECAY: (f64, f64) = (5.8, 6.06);

/// The round jet of a constant eddy viscosity nu = alpha M^(1/2)/4 (src/scene/eddy.rs) is Schlichting's
/// (1933) laminar jet, w = 3 M^(1/2)/(2 alpha z) (1 + xi^2/4)^(-2) with xi = (3/16)^(1/2) M^(1/2) r/(nu z)
/// (M without pi): its half-width, where (1 + xi^2/4)^2 = 2, spreads at 2 ((2^(1/2) - 1)/3)^(1/2) alpha
/// = 0.7432 alpha, and w_c/w0 = B d/z with B = 3/(4 alpha) (d = 2 A^(1/2), M = A w0^2). Both
/// experiments' pairs then ask for the same alpha within 2 %: 0.094/0.7432 = 0.126, 3/(4 x 5.8) = 0.129.
pub fn round_jet_model_spreading(alpha: f64) -> f64 {
    2.0 * ((std::f64::consts::SQRT_2 - 1.0) / 3.0).sqrt() * alpha
}

pub fn round_jet_model_decay(alpha: f64) -> f64 {
    0.75 / alpha
}

/// Top-hat alpha of a pure line plume, 0.11 +- 15 % (Richardson & Hunt 2022, REFERENCE.md).
pub const LINE_PLUME_ALPHA: f64 = 0.11;
pub const LINE_PLUME_ALPHA_TOLERANCE: f64 = 0.15;
/// Top-hat alpha of a round plume, about 0.12 (Fischer et al. 1979's Gaussian 0.083 x sqrt 2,
/// REFERENCE.md).
pub const ROUND_PLUME_ALPHA: f64 = 0.12;

/// The similarity solution of a scene's eddy viscosity where it has one (`scene::similarity`): nu_T
/// derived from `entrainment` and self-similar (the round jet's constant nu_T, above its potential
/// core where it has one; the "self_similar" profile of the others), the buoyancy's diffusivity
/// nu_T / Pr.
pub fn model_similarity(case: &Case) -> Option<Similarity> {
    case.entrainment?;
    let source = case.source.as_ref()?;
    let d = case.dimension;
    let buoyant = source.buoyancy != 0.0;
    let self_similar = match (d, buoyant) {
        // The potential core's profile reaches the constant far-field nu_T above the core.
        (3, false) => case.effects.eddy_profile.is_none_or(|p| p.is_potential_core()),
        _ => case.effects.eddy_profile.is_some(),
    };
    if !self_similar {
        return None;
    }
    let prandtl = match case.effects.buoyancy.as_ref() {
        Some(b) if buoyant => {
            if !b.follows_viscosity {
                return None;
            }
            case.effects.viscosity? / b.diffusivity
        }
        _ => 1.0,
    };
    similarity(d, buoyant, prandtl)
}

/// Jet volume flux for momentum flux m: planar Q = 2 (alpha M z)^(1/2), round Q = 2 alpha M^(1/2) z.
pub fn jet_q(dimension: usize, alpha: f64, m: f64, z: f64) -> f64 {
    if dimension == 2 { 2.0 * (alpha * m * z).sqrt() } else { 2.0 * alpha * m.sqrt() * z }
}

/// Top-hat width of a jet: planar b = Q^2/M = 4 alpha z (full width), round b = Q/M^(1/2) = 2 alpha z.
pub fn jet_b(dimension: usize, alpha: f64, z: f64) -> f64 {
    if dimension == 2 { 4.0 * alpha * z } else { 2.0 * alpha * z }
}

/// Plume volume flux for buoyancy flux f: planar (2 alpha)^(2/3) F^(1/3) z, round (6 alpha/5)
/// (9 alpha/10)^(1/3) F^(1/3) z^(5/3).
pub fn plume_q(dimension: usize, alpha: f64, f: f64, z: f64) -> f64 {
    if dimension == 2 {
        (2.0 * alpha).powf(2.0 / 3.0) * f.cbrt() * z
    } else {
        1.2 * alpha * (0.9 * alpha).cbrt() * f.cbrt() * z.powf(5.0 / 3.0)
    }
}

/// Plume momentum flux: planar (2 alpha)^(1/3) F^(2/3) z, round (9 alpha F/10)^(2/3) z^(4/3).
pub fn plume_m(dimension: usize, alpha: f64, f: f64, z: f64) -> f64 {
    if dimension == 2 {
        (2.0 * alpha).cbrt() * f.powf(2.0 / 3.0) * z
    } else {
        (0.9 * alpha * f).powf(2.0 / 3.0) * z.powf(4.0 / 3.0)
    }
}

/// Top-hat width of a plume: planar Q^2/M = 2 alpha z, round Q/M^(1/2) = (6/5) alpha z.
pub fn plume_b(dimension: usize, alpha: f64, z: f64) -> f64 {
    if dimension == 2 { 2.0 * alpha * z } else { 1.2 * alpha * z }
}

/// Maximum rise height of a plume from a point source of buoyancy flux f0 in an ambient of buoyancy
/// frequency n (integrated top-hat MTT equations, REFERENCE.md; re-derived by integrating them):
/// planar 1.661 alpha^(-1/3) F0^(1/3)/N, round 1.819 alpha^(-1/2) F0^(1/4) N^(-3/4).
pub fn stratified_z_max(dimension: usize, alpha: f64, f0: f64, n: f64) -> f64 {
    if dimension == 2 {
        1.661 * alpha.powf(-1.0 / 3.0) * f0.cbrt() / n
    } else {
        1.819 * alpha.powf(-0.5) * f0.powf(0.25) * n.powf(-0.75)
    }
}

/// z_n/z_max of the same solution: planar 0.689, round 0.760 (REFERENCE.md), independent of alpha.
pub fn stratified_zn_ratio(dimension: usize) -> f64 {
    if dimension == 2 { 0.689 } else { 0.760 }
}

/// Similarity exponents (Q, M, w) of z for a jet or a plume (REFERENCE.md): planar jet 1/2, 0, -1/2;
/// round jet 1, 0, -1; planar plume 1, 1, 0; round plume 5/3, 4/3, -1/3.
pub fn exponents(dimension: usize, buoyant: bool) -> (f64, f64, f64) {
    match (dimension, buoyant) {
        (2, false) => (0.5, 0.0, -0.5),
        (_, false) => (1.0, 0.0, -1.0),
        (2, true) => (1.0, 1.0, 0.0),
        (_, true) => (5.0 / 3.0, 4.0 / 3.0, -1.0 / 3.0),
    }
}

/// The alpha of a planar jet whose velocity profile is Gaussian, w = w_c exp(-x^2/b_g^2), and whose
/// half-width spreads at `spreading`: b_1/2 = b_g (ln 2)^(1/2) and the top-hat width Q^2/M =
/// (2 pi)^(1/2) b_g = 4 alpha z, so d b_1/2/dz = 4 alpha (ln 2/(2 pi))^(1/2) = 1.329 alpha.
pub fn planar_jet_alpha_from_spreading(spreading: f64) -> f64 {
    spreading / (4.0 * (std::f64::consts::LN_2 / std::f64::consts::TAU).sqrt())
}

/// The MTT equations for a plume in a linear stratification, integrated from a point source (the
/// pure-plume solution at a small height, then classical RK4): dQ/dz = 2 alpha M^(1/2) (round) or
/// 2 alpha M/Q (planar), dM/dz = F Q/M, dF/dz = -N^2 Q. Returns [z, Q, M, F] at the heights `z` up to
/// the rise height (where M reaches zero; the equations end there).
pub fn stratified_profile(dimension: usize, alpha: f64, f0: f64, n: f64, z: &[f64]) -> Vec<[f64; 4]> {
    if !(alpha > 0.0 && f0 > 0.0 && n > 0.0) {
        return Vec::new();
    }
    let scale = stratified_z_max(dimension, alpha, f0, n);
    let z_start = 1e-4 * scale;
    let y = [plume_q(dimension, alpha, f0, z_start), plume_m(dimension, alpha, f0, z_start), f0];
    let h = scale / 4000.0;
    let mut out = Vec::new();
    let mut next = z.iter().copied().filter(|&z| z > z_start).peekable();
    let end = march(dimension, alpha, n, (z_start, y), h, usize::MAX, |zc, y, y1| {
        while let Some(&zo) = next.peek() {
            if zo > zc + h {
                break;
            }
            let s = (zo - zc) / h;
            out.push([zo, y[0] + s * (y1[0] - y[0]), y[1] + s * (y1[1] - y[1]), y[2] + s * (y1[2] - y[2])]);
            next.next();
        }
        true
    });
    // The last state before M reaches zero ends the curve at the rise height.
    if let Some((zc, y)) = end {
        if out.last().is_none_or(|r: &[f64; 4]| r[0] < zc) && z.last().is_some_and(|&z| z > zc) {
            out.push([zc, y[0], y[1], y[2]]);
        }
    }
    out
}

/// d(Q, M, F)/dz of the top-hat MTT equations in a linear stratification (no pi): dQ/dz = 2 alpha M/Q
/// (planar) or 2 alpha M^(1/2) (round), dM/dz = F Q/M, dF/dz = -N^2 Q.
fn mtt_stratified_rates(dimension: usize, alpha: f64, n: f64, y: [f64; 3]) -> [f64; 3] {
    let [q, m, f] = y;
    let dq = 2.0 * alpha * if dimension == 2 { m / q } else { m.sqrt() };
    [dq, f * q / m, -n * n * q]
}

/// One classical Runge-Kutta step of length h.
fn rk4_step(rhs: &impl Fn([f64; 3]) -> [f64; 3], y: [f64; 3], h: f64) -> [f64; 3] {
    let add = |y: [f64; 3], k: [f64; 3], s: f64| [y[0] + s * k[0], y[1] + s * k[1], y[2] + s * k[2]];
    let k1 = rhs(y);
    let k2 = rhs(add(y, k1, 0.5 * h));
    let k3 = rhs(add(y, k2, 0.5 * h));
    let k4 = rhs(add(y, k3, h));
    std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Marches the MTT equations ([`mtt_stratified_rates`]) by RK4 in steps of h from the fluxes at a
/// height, `start` = (z, [Q, M, F]): `step(z, y, y1)` sees each step from z to z + h and says whether
/// to go on. Returns the last height and fluxes before M stops being positive (or a flux finite), the
/// rise height; None if `step` stopped the march first or it took `max_steps`.
fn march(
    dimension: usize,
    alpha: f64,
    n: f64,
    start: (f64, [f64; 3]),
    h: f64,
    max_steps: usize,
    mut step: impl FnMut(f64, [f64; 3], [f64; 3]) -> bool,
) -> Option<(f64, [f64; 3])> {
    let rhs = |y: [f64; 3]| mtt_stratified_rates(dimension, alpha, n, y);
    let (mut z, mut y) = start;
    for _ in 0..max_steps {
        let y1 = rk4_step(&rhs, y, h);
        if !(y1[1] > 0.0 && y1.iter().all(|v| v.is_finite())) {
            return Some((z, y));
        }
        if !step(z, y, y1) {
            return None;
        }
        y = y1;
        z += h;
    }
    None
}

/// Rise and spreading heights above a real source of fluxes (q0, m0, f0) (top-hat, no pi) in a linear
/// stratification: the same MTT equations as [`stratified_profile`] integrated from the source instead
/// of a point source (RK4, 20000 steps to the rise height). z_n is where F changes sign, z_max where M
/// reaches zero. A source with the fluxes of a pure plume at height z_v reaches z_max(point) - z_v; a
/// lazy source (less momentum) less far than its point-source equivalent. NaN without a solution.
pub fn stratified_heights_from_source(dimension: usize, alpha: f64, q0: f64, m0: f64, f0: f64, n: f64) -> (f64, f64) {
    if !(alpha > 0.0 && q0 > 0.0 && m0 > 0.0 && f0 > 0.0 && n > 0.0) {
        return (f64::NAN, f64::NAN);
    }
    let h = stratified_z_max(dimension, alpha, f0, n) / 20000.0;
    let mut z_n = f64::NAN;
    let rise = march(dimension, alpha, n, (0.0, [q0, m0, f0]), h, 200_000, |z, y, y1| {
        if z_n.is_nan() && y1[2] < 0.0 {
            z_n = z + h * y[2] / (y[2] - y1[2]);
        }
        true
    });
    rise.map_or((f64::NAN, f64::NAN), |(z_max, _)| (z_max, z_n))
}

/// The top-hat MTT equations (the rates of [`stratified_profile`]; N = 0 for a uniform ambient, F0 = 0
/// for a jet) integrated from the source's own fluxes (q0, m0, f0) (top-hat, no pi): [Q, M, F] at each
/// height `z` above the source (ascending), by RK4 in 20000 steps to the highest. NaN at heights above
/// the rise height (where M reaches zero) and everywhere without a solution. The model's own theory
/// for the run at every height, where a fit needs a self-similar range (a lazy or forced source
/// reaches it only far from the source).
pub fn mtt_from_source(dimension: usize, alpha: f64, q0: f64, m0: f64, f0: f64, n: f64, z: &[f64]) -> Vec<[f64; 3]> {
    let mut out = vec![[f64::NAN; 3]; z.len()];
    let top = z.iter().copied().fold(0.0, f64::max);
    if !(alpha > 0.0 && q0 > 0.0 && m0 > 0.0 && f0 >= 0.0 && n >= 0.0 && top > 0.0) {
        return out;
    }
    let h = top / 20000.0;
    let y0 = [q0, m0, f0];
    let mut next = 0;
    while next < z.len() && z[next] <= 0.0 {
        out[next] = y0;
        next += 1;
    }
    if next < z.len() {
        march(dimension, alpha, n, (0.0, y0), h, usize::MAX, |zc, y, y1| {
            while next < z.len() && z[next] <= zc + h * (1.0 + 1e-9) {
                let s = ((z[next] - zc) / h).clamp(0.0, 1.0);
                out[next] = std::array::from_fn(|i| y[i] + s * (y1[i] - y[i]));
                next += 1;
            }
            next < z.len()
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integrated_mtt_reaches_the_tabulated_rise_and_spreading_heights() {
        // The integration's rise height (last point with M > 0) and the height where F changes sign
        // match REFERENCE.md's coefficients to 0.5 %.
        for d in [2, 3] {
            let (alpha, f0, n) = (0.1, 0.0125, 1.5);
            let zm = stratified_z_max(d, alpha, f0, n);
            let grid: Vec<f64> = (1..2000).map(|i| i as f64 * 1.5 * zm / 2000.0).collect();
            let prof = stratified_profile(d, alpha, f0, n, &grid);
            let top = prof.last().unwrap()[0];
            assert!((top / zm - 1.0).abs() < 5e-3, "{d}-D: rise {top} against {zm}");
            let zn = prof.iter().find(|r| r[3] < 0.0).unwrap()[0];
            assert!((zn / zm - stratified_zn_ratio(d)).abs() < 5e-3, "{d}-D: z_n/z_max {}", zn / zm);
        }
    }

    #[test]
    fn mtt_from_a_pure_plume_source_follows_the_point_source_plume_above_its_virtual_origin() {
        // A source with the point-source fluxes at height z_v: Q, M, F at z are the point source's at
        // z + z_v (uniform ambient, both dimensions); a jet keeps M and grows Q as the jet equations say.
        let (alpha, f0, zv) = (0.12, 8e-4, 0.3);
        for d in [2, 3] {
            let (q0, m0) = (plume_q(d, alpha, f0, zv), plume_m(d, alpha, f0, zv));
            let z = [0.0, 0.1, 0.45, 1.2];
            let got = mtt_from_source(d, alpha, q0, m0, f0, 0.0, &z);
            for (zi, [q, m, f]) in z.iter().zip(got) {
                let (qp, mp) = (plume_q(d, alpha, f0, zi + zv), plume_m(d, alpha, f0, zi + zv));
                assert!(
                    (q / qp - 1.0).abs() < 1e-6 && (m / mp - 1.0).abs() < 1e-6,
                    "{d}-D at {zi}: {q}, {m} against {qp}, {mp}"
                );
                assert!((f / f0 - 1.0).abs() < 1e-12, "F is conserved in a uniform ambient");
            }
        }
        // The round jet: dQ/dz = 2 alpha M^(1/2), M constant.
        let got = mtt_from_source(3, 0.127, 1e-3, 1e-3, 0.0, 0.0, &[0.5]);
        assert!((got[0][0] - (1e-3 + 2.0 * 0.127 * 1e-3f64.sqrt() * 0.5)).abs() < 1e-12 && got[0][1] == 1e-3);
        // In a stratification the curve ends at the rise height that stratified_heights_from_source finds.
        let (zm, _) = stratified_heights_from_source(3, 0.12, 2e-3, 1e-3, 8e-4, 2.0);
        let got = mtt_from_source(3, 0.12, 2e-3, 1e-3, 8e-4, 2.0, &[0.99 * zm, 1.01 * zm]);
        assert!(got[0][1] > 0.0 && got[1][1].is_nan(), "{got:?} about z_max = {zm}");
    }

    #[test]
    fn heights_from_a_pure_plume_source_are_the_point_source_ones_less_its_height() {
        // A source with the fluxes of the pure plume at height z_v (planar: Q and M proportional to z,
        // F = F0) is that plume: it rises to z_max - z_v and spreads at z_n - z_v (N small over z_v:
        // F changes by N^2 Q z_v / 2, 0.1 % here).
        let (alpha, f0, n) = (0.11, 0.0125, 1.5);
        let zv = 0.01;
        let (q0, m0) = (plume_q(2, alpha, f0, zv), plume_m(2, alpha, f0, zv));
        let (zm, zn) = stratified_heights_from_source(2, alpha, q0, m0, f0, n);
        let point = stratified_z_max(2, alpha, f0, n);
        assert!((zm - (point - zv)).abs() < 3e-3 * point, "z_max {zm} against {}", point - zv);
        assert!((zn - (0.689 * point - zv)).abs() < 5e-3 * point, "z_n {zn} against {}", 0.689 * point - zv);
        // The quick scene's lazy source (w0 = 0.1, b0 = 2.5, W = 0.05) rises less far: 0.494 (numpy RK4).
        let (zm, zn) = stratified_heights_from_source(2, alpha, 0.005, 0.0005, 0.0125, n);
        assert!((zm - 0.494).abs() < 3e-3 && (zn - 0.327).abs() < 3e-3, "lazy source: {zm}, {zn}");
    }

    #[test]
    fn schlichting_jet_has_the_eddy_viscosity_relation_and_the_stated_constants() {
        // Schlichting's profile integrated over r (no pi: Q = 2 int w r dr, M = 2 int w^2 r dr) with
        // nu = alpha M^(1/2)/4 carries the momentum flux M and the volume flux 2 alpha M^(1/2) z of
        // src/scene/eddy.rs; its half-width and centreline are round_jet_model_*'s.
        let (alpha, w0, area, z) = (0.127, 1.3, 0.0036_f64, 0.9);
        let m = area * w0 * w0;
        let nu = alpha * m.sqrt() / 4.0;
        let w_c = 3.0 * m.sqrt() / (2.0 * alpha * z);
        let xi = |r: f64| (3.0_f64 / 16.0).sqrt() * m.sqrt() * r / (nu * z);
        let w = |r: f64| w_c / (1.0 + xi(r).powi(2) / 4.0).powi(2);
        let (dr, n) = (1e-5, 2_000_000);
        let (mut q, mut mm) = (0.0, 0.0);
        for i in 0..n {
            let r = (i as f64 + 0.5) * dr;
            q += 2.0 * w(r) * r * dr;
            mm += 2.0 * w(r).powi(2) * r * dr;
        }
        // The tail beyond r = 20 m (xi = 300) holds 4/xi^2 = 5e-5 of Q, none of M to this precision.
        assert!((mm / m - 1.0).abs() < 1e-6, "M {mm} against {m}");
        assert!((q / (2.0 * alpha * m.sqrt() * z) - 1.0).abs() < 1e-3, "Q {q}");
        let half = round_jet_model_spreading(alpha) * z;
        assert!((w(half) / w_c - 0.5).abs() < 1e-12);
        let d = 2.0 * area.sqrt();
        assert!((w_c / w0 - round_jet_model_decay(alpha) * d / z).abs() < 1e-12);
    }
}
