//! The eddy viscosity nu_T from the entrainment coefficient alpha and the source's scales
//! (docs/physics.md, "Eddy viscosity"). A constant-viscosity jet entrains at a rate set by nu alone:
//! the round (Schlichting) jet has Q = 8 nu z (top-hat fluxes without pi) and the planar (Bickley) jet
//! dQ/dz = 1.1006 (M nu)^(1/3) z^(-2/3). Equating these to the top-hat entrainment law of Morton,
//! Taylor & Turner (dQ/dz = 2 alpha b w round, 2 alpha w planar) gives the local relation
//!   nu_T = alpha (b w) / 4 (round, b the radius),  nu_T = 3 alpha (b w) / 8 (planar, b the full width),
//! with b w the product of the self-similar top-hat width and velocity at the matching height. For a
//! round jet b w = M^(1/2) is constant, so one nu_T holds at every height (the seed's nu_T = alpha/8pi
//! is this relation in its units, where the entrainment rate dQ/dz of the pi-convention flux is alpha).
//! Planar jets and plumes have b w growing with height, so a constant nu_T matches at one height only.

use super::Source;

/// nu_T for a source at height z_ref above it. Sources with buoyancy use the pure-plume solution (far
/// from the source buoyancy dominates); without buoyancy the pure jet's.
pub fn eddy_viscosity(dimension: usize, source: &Source, alpha: f64, z_ref: f64) -> f64 {
    let area = source.area();
    let w0 = source.velocity;
    let f0 = (area * w0 * source.buoyancy).abs();
    let m0 = area * w0 * w0;
    let bw = match (dimension, f0 > 0.0) {
        // Round jet: b w = M^(1/2).
        (3, false) => m0.sqrt(),
        // Round plume: b = 6 alpha z / 5 and Q = (6 alpha/5)(9 alpha/10)^(1/3) F^(1/3) z^(5/3).
        (3, true) => (0.9 * alpha * f0).cbrt() * z_ref.powf(2.0 / 3.0),
        // Planar jet: Q = b w = 2 (alpha M z)^(1/2).
        (_, false) => 2.0 * (alpha * m0 * z_ref).sqrt(),
        // Planar plume: Q = b w = (2 alpha)^(2/3) F^(1/3) z.
        (_, true) => (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt() * z_ref,
    };
    let c = if dimension == 3 { 0.25 } else { 0.375 };
    c * alpha * bw
}

/// A height-dependent eddy viscosity nu_T(z) = nu0 phi(z), phi(z) = min(((z - z_s)^+ + z_v)/z_v)^p, cap):
/// the self-similar planar jet (p = 1/2), line plume (p = 1) or round plume (p = 2/3) whose virtual
/// origin lies z_v below the source (at height z_s), so that nu0 = nu_T at the source (no cap); or the
/// round jet's potential core (p = 1 up to the cap, [`potential_core_eddy_viscosity`]). Below the
/// source phi = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EddyProfile {
    /// Height of the source (the top of the base).
    pub z_source: f64,
    /// Distance of the virtual origin below the source.
    pub z_virtual: f64,
    /// Exponent p: 1/2 (planar jet), 1 (line plume, potential core) or 2/3 (round plume).
    pub exponent: f64,
    /// The largest phi (infinite for the self-similar profiles).
    pub cap: f64,
}

impl EddyProfile {
    /// phi(z) = nu_T(z) / nu_T(source).
    pub fn factor(&self, z: f64) -> f64 {
        (((z - self.z_source).max(0.0) + self.z_virtual) / self.z_virtual).powf(self.exponent).min(self.cap)
    }

    /// Whether this is the round jet's potential core under its constant far-field nu_T.
    pub fn is_potential_core(&self) -> bool {
        self.cap.is_finite()
    }
}

/// nu_T at the source over its far-field value in the potential-core profile. A choice, not a
/// measurement: the shear layer starts with no thickness at the disc's edge, and a tenth rather than
/// nothing leaves the source some of the model's viscosity (w0 dx / nu_T there is about 160 at 4
/// particles across the disc).
pub const CORE_START: f64 = 0.1;

/// The default length of the round jet's potential core, in source diameters: 4-6 d in experiments
/// (Ball, Fellouah & Pollard 2012, Prog. Aerosp. Sci. 50, their review of round jets).
pub const CORE_DIAMETERS: f64 = 5.0;

/// The round jet's eddy viscosity with its potential core: the far field's constant nu_T =
/// [`eddy_viscosity`] reached at `core_length` above the source, growing linearly to it from
/// [`CORE_START`] of it at the source, as the annular shear layer around the core thickens
/// linearly with height (its nu_T ~ Delta w delta(z)). Returns nu_T at the source and the profile.
pub fn potential_core_eddy_viscosity(
    source: &Source,
    alpha: f64,
    z_source: f64,
    core_length: f64,
) -> (f64, EddyProfile) {
    let far = eddy_viscosity(3, source, alpha, 1.0);
    let cap = 1.0 / CORE_START;
    let profile = EddyProfile { z_source, z_virtual: core_length / (cap - 1.0), exponent: 1.0, cap };
    (far * CORE_START, profile)
}

/// The self-similar eddy viscosity of a source (docs/physics.md, "Self-similar eddy viscosity"):
/// nu_T(z) = c alpha (b w)(z) from the MTT top-hat solution of a virtual origin z_v below the source
/// chosen so that Q(0) = Q0:
/// - planar jet (Goertler 1942): nu_T = alpha Q / 6, Q = 2 (alpha M0 (z + z_v))^(1/2), z_v = W/(4 alpha);
/// - line plume (Schmidt 1941): nu_T = c alpha Q, c = [`planar_plume_coefficient`] for the buoyancy's
///   Prandtl number, Q = (2 alpha)^(2/3) F0^(1/3) (z + z_v), z_v = Q0 / ((2 alpha)^(2/3) F0^(1/3));
/// - round jet: the constant alpha M0^(1/2)/4 ([`eddy_viscosity`]) is already self-similar: no profile;
/// - round plume: nu_T = c alpha M^(1/2), c = [`round_plume_coefficient`], M^(1/2) = (9 alpha F0/10)^(1/3)
///   (z + z_v)^(2/3), z_v from Q0 = (6 alpha/5) (9 alpha/10)^(1/3) F0^(1/3) z_v^(5/3).
/// Returns nu0 = nu_T at the source and the profile (None where nu_T is constant), or why there is none.
pub fn self_similar_eddy_viscosity(
    dimension: usize,
    source: &Source,
    alpha: f64,
    z_source: f64,
    prandtl: f64,
) -> Result<(f64, Option<EddyProfile>), String> {
    // The source's resolved area (whole lattice columns): the fluxes the run injects.
    let area = source.area();
    let q0 = area * source.velocity;
    let f0 = (q0 * source.buoyancy).abs();
    let profile =
        |z_virtual: f64, exponent: f64| Some(EddyProfile { z_source, z_virtual, exponent, cap: f64::INFINITY });
    let buoyant = f0 > 0.0;
    // The coefficient c of each flow's similarity solution (`similarity`): one place for all four.
    let c = similarity(dimension, buoyant, prandtl).map(|s| s.coefficient).ok_or_else(|| {
        let flow = if dimension == 3 { "round plume" } else { "line plume" };
        format!("the {flow}'s similarity solution has no solution for Prandtl number {prandtl}")
    })?;
    match (dimension, buoyant) {
        (3, false) => Ok((eddy_viscosity(3, source, alpha, 1.0), None)),
        (3, true) => {
            let z_virtual = (q0 / (1.2 * alpha * (0.9 * alpha).cbrt() * f0.cbrt())).powf(0.6);
            let nu0 = c * alpha * (0.9 * alpha * f0).cbrt() * z_virtual.powf(2.0 / 3.0);
            Ok((nu0, profile(z_virtual, 2.0 / 3.0)))
        }
        (_, false) => Ok((c * alpha * q0, profile(area / (4.0 * alpha), 0.5))),
        (_, true) => {
            let growth = (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt();
            Ok((c * alpha * q0, profile(q0 / growth, 1.0)))
        }
    }
}

/// The coefficient c of nu_T = c alpha M^(1/2) of the self-similar turbulent round plume
/// ([`round_plume_similarity`]); NaN where the shooting finds no bracket.
pub fn round_plume_coefficient(prandtl: f64) -> f64 {
    round_plume_similarity(prandtl).map_or(f64::NAN, |s| s.coefficient)
}

/// What the similarity solution of a flow with an eddy viscosity uniform across it shows in the
/// analysis's definitions (docs/validation.md, "Definitions"), per unit of the alpha it entrains at.
/// The round flows' profiles have algebraic tails (the round jet's w ~ (1 + xi^2/4)^(-2)) that carry
/// 40 % of the volume flux outside what a Gaussian of the same w_c and b_1/2 holds, so the alpha of
/// the Gaussian definition is 0.63 of the model's; the planar flows' sech^2-like profiles lose 10 %.
/// Experiments report Gaussian fits and half-widths, so these are what to compare them with
/// (docs/physics.md, "What the model's alpha measures").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// c of nu_T = c alpha M^(1/2) (round plume), c alpha Q (planar flows), c alpha M0^(1/2) (the
    /// round jet's constant nu_T).
    pub coefficient: f64,
    /// alpha of the Gaussian definition's fluxes over the model's alpha.
    pub gaussian_alpha: f64,
    /// d b_1/2/dz over the model's alpha.
    pub half_width_spreading: f64,
}

impl Similarity {
    /// alpha of the Gaussian definition (Q_g, M_g from w_c and b_1/2: docs/validation.md) over the
    /// whole profile's, from the velocity half-width `half` in the similarity variable and the
    /// profile's flux integrals `q` and `m` in the same variable (w_c = 1; round: of 2 r w and 2 r w^2,
    /// planar: over both sides). Round: Q_g = half^2/ln 2 and M_g = half^2/(2 ln 2); planar: Q_g =
    /// (pi/ln 2)^(1/2) half and M_g = (pi/(2 ln 2))^(1/2) half. The entrainment law makes alpha go as
    /// Q/M^(1/2) (round) or Q^2/M (planar) in a self-similar flow.
    fn gaussian_alpha(dimension: usize, half: f64, q: f64, m: f64) -> f64 {
        let (ln2, pi) = (std::f64::consts::LN_2, std::f64::consts::PI);
        if dimension == 3 {
            let (rq, rm) = (half * half / ln2 / q, half * half / (2.0 * ln2) / m);
            rq / rm.sqrt()
        } else {
            let (rq, rm) = ((pi / ln2).sqrt() * half / q, (pi / (2.0 * ln2)).sqrt() * half / m);
            rq * rq / rm
        }
    }
}

/// The similarity solution behind a scene's derived eddy viscosity: the round jet's constant nu_T
/// (Schlichting), the planar jet's self-similar nu_T ~ z^(1/2) (Goertler), the plumes' self-similar
/// profiles ([`round_plume_similarity`], [`planar_plume_similarity`]) for the buoyancy's Prandtl
/// number. None where a plume's shooting finds no solution.
pub fn similarity(dimension: usize, buoyant: bool, prandtl: f64) -> Option<Similarity> {
    use std::f64::consts::SQRT_2;
    match (dimension, buoyant) {
        // Schlichting: w/w_c = (1 + xi^2/4)^(-2), half-width at xi^2 = 4 (2^(1/2) - 1); Q = 4 and
        // M = 4/3 in xi; spreading 2 ((2^(1/2) - 1)/3)^(1/2) alpha (analyse::theory).
        (3, false) => Some(Similarity {
            coefficient: 0.25,
            gaussian_alpha: Similarity::gaussian_alpha(3, (4.0 * (SQRT_2 - 1.0)).sqrt(), 4.0, 4.0 / 3.0),
            half_width_spreading: 2.0 * ((SQRT_2 - 1.0) / 3.0).sqrt(),
        }),
        // Goertler: w/w_c = sech^2 eta, half-width acosh(2^(1/2)); Q = 2 and M = 4/3 in eta; b_1/2 =
        // 0.8814 z/sigma with alpha = 3/(4 sigma) (docs/physics.md).
        (_, false) => Some(Similarity {
            coefficient: 1.0 / 6.0,
            gaussian_alpha: Similarity::gaussian_alpha(2, SQRT_2.acosh(), 2.0, 4.0 / 3.0),
            half_width_spreading: SQRT_2.acosh() * 4.0 / 3.0,
        }),
        (3, true) => round_plume_similarity(prandtl),
        (_, true) => planar_plume_similarity(prandtl),
    }
}

/// The self-similar turbulent round plume with an eddy viscosity nu_T = eps z^(2/3) independent of r
/// and a buoyancy diffusivity nu_T / Pr (the round counterpart of [`planar_plume_similarity`]). With
/// the Stokes stream function psi = nu_T z F(eta), eta = sigma r/z, and g' = G z^(-5/3) H(eta), the
/// axisymmetric boundary-layer equations become
///   3 eta^2 F''' = -3 K eta^3 H - eta F'^2 - 5 eta F F'' + 5 F F' + 3 eta F'' - 3 F',
///   3 eta H' = -5 Pr F H      (K = G / (eps^2 sigma^4)),
/// regular on the axis, F = eta^2/2 - (1 + 3 K) eta^4/48 + ..., H = 1 - 5 Pr eta^2/12 + ... (F''(0) = 1
/// is a scale: F(eta) -> F(a eta) with K -> a^4 K solves them too), and K is found by shooting for
/// F'(infinity) = 0. w/w_c = F'/eta; the top-hat fluxes (no pi) are Q = 2 eps z^(5/3) F_inf and M =
/// 2 eps^2 sigma^2 z^(4/3) I2 (I2 the integral of F'^2/eta), so alpha = (5/3) F_inf/(sigma (2 I2)^(1/2))
/// and c = nu_T/(alpha M^(1/2)) = 3/(5 F_inf): 0.1737 for Pr = 1 (the round jet's constant nu_T has
/// c = 1/4); b_1/2 = eta_1/2 z/sigma. Derived and solved independently in Python (sympy for the
/// equations, RK4 shooting; that solution satisfies the momentum integral dM/dz = 2 int g' r dr to
/// 2e-4). None where the shooting finds no bracket.
pub fn round_plume_similarity(prandtl: f64) -> Option<Similarity> {
    const STEP: f64 = 2e-3;
    const START: f64 = 1e-3;
    const END: f64 = 30.0;
    // Integrates from the axis: whether F' went negative (K too large), F at the end, I2 and eta_1/2.
    let shoot = |k: f64| -> (bool, f64, f64, f64) {
        let rhs = |e: f64, y: [f64; 4]| {
            let [f, fp, fpp, h] = y;
            let fppp = (-3.0 * k * e.powi(3) * h - e * fp * fp - 5.0 * e * f * fpp + 5.0 * f * fp + 3.0 * e * fpp
                - 3.0 * fp)
                / (3.0 * e * e);
            [fp, fpp, fppp, -5.0 * prandtl * f * h / (3.0 * e)]
        };
        let add = |y: [f64; 4], d: [f64; 4], s: f64| std::array::from_fn::<f64, 4, _>(|i| y[i] + s * d[i]);
        let (a4, h2) = (-(1.0 + 3.0 * k) / 48.0, -5.0 * prandtl / 12.0);
        let e0 = START;
        let mut y = [
            e0 * e0 / 2.0 + a4 * e0.powi(4),
            e0 + 4.0 * a4 * e0.powi(3),
            1.0 + 12.0 * a4 * e0 * e0,
            1.0 + h2 * e0 * e0,
        ];
        let (mut e, mut i2, mut half) = (e0, 0.0, f64::NAN);
        while e < END {
            let k1 = rhs(e, y);
            let k2 = rhs(e + 0.5 * STEP, add(y, k1, 0.5 * STEP));
            let k3 = rhs(e + 0.5 * STEP, add(y, k2, 0.5 * STEP));
            let k4 = rhs(e + STEP, add(y, k3, STEP));
            let next: [f64; 4] =
                std::array::from_fn(|i| y[i] + STEP / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            // w/w_c = F'/eta; the trapezoidal rule for I2 = int F' (F'/eta).
            let (w, w_next) = (y[1] / e, next[1] / (e + STEP));
            i2 += 0.5 * STEP * (y[1] * w + next[1] * w_next);
            if half.is_nan() && w_next <= 0.5 {
                half = e + STEP * (w - 0.5) / (w - w_next);
            }
            y = next;
            e += STEP;
            if y[1] < 0.0 {
                return (true, y[0], i2, half);
            }
        }
        (false, y[0], i2, half)
    };
    if !(prandtl.is_finite() && prandtl > 0.0) {
        return None;
    }
    let k = shooting_parameter(|k| shoot(k).0, 1e-3, 100.0)?;
    let (_, f_inf, i2, half) = shoot(k);
    Some(Similarity {
        coefficient: 3.0 / (5.0 * f_inf),
        gaussian_alpha: Similarity::gaussian_alpha(3, half, 2.0 * f_inf, 2.0 * i2),
        half_width_spreading: half * 3.0 * (2.0 * i2).sqrt() / (5.0 * f_inf),
    })
}

/// The buoyancy parameter K of a plume's similarity solution, bisected (geometrically, 64 times) between
/// `lo`, where the solution's F' stays positive, and `hi`, where it turns negative (`overshoots`):
/// the last K that stays positive, the one whose F' decays to zero. None without a bracket.
fn shooting_parameter(overshoots: impl Fn(f64) -> bool, lo: f64, hi: f64) -> Option<f64> {
    if overshoots(lo) || !overshoots(hi) {
        return None;
    }
    let (mut lo, mut hi) = (lo, hi);
    for _ in 0..64 {
        let mid = (lo * hi).sqrt();
        if overshoots(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(lo)
}

/// The coefficient c of nu_T = c alpha Q of the self-similar turbulent line plume
/// ([`planar_plume_similarity`]); NaN if the shooting finds no bracket.
pub fn planar_plume_coefficient(prandtl: f64) -> f64 {
    planar_plume_similarity(prandtl).map_or(f64::NAN, |s| s.coefficient)
}

/// The self-similar turbulent line plume with an eddy viscosity nu_T = eps z independent of the
/// horizontal coordinate x and a buoyancy diffusivity nu_T / Pr (Schmidt 1941's plume). With the
/// stream function psi = A z F(eta), eta = sigma x / z and sigma = A / eps, the boundary-layer
/// equations become
///   F''' + F F'' + K H = 0,   H' + Pr F H = 0   (g' = (G / z) H(eta), K = G / (eps A sigma^3)),
/// with F(0) = F''(0) = 0 (symmetry), F'(0) = 1 (a scale: the equations are invariant under
/// F -> a F(a eta), K -> a^4 K), H(0) = 1, and K found by shooting for F'(infinity) = 0. w/w_c = F';
/// the top-hat fluxes are Q = 2 A z F_inf and M = 2 A^2 sigma z I2 (I2 the integral of F'^2 from 0 to
/// infinity), so alpha = (dQ/dz) Q / (2 M) = F_inf^2 / (sigma I2) and c = eps / (alpha dQ/dz) = I2 /
/// (2 F_inf^3): 0.1344 for Pr = 1; b_1/2 = eta_1/2 z/sigma. None if the shooting finds no bracket.
pub fn planar_plume_similarity(prandtl: f64) -> Option<Similarity> {
    const STEP: f64 = 2e-3;
    const END: f64 = 25.0;
    // Integrates from the axis: whether F' went negative (K too large), F at the end, I2 and eta_1/2.
    let shoot = |k: f64| -> (bool, f64, f64, f64) {
        let rhs = |y: [f64; 4]| [y[1], y[2], -y[0] * y[2] - k * y[3].exp(), -prandtl * y[0]];
        let add = |y: [f64; 4], d: [f64; 4], s: f64| std::array::from_fn::<f64, 4, _>(|i| y[i] + s * d[i]);
        let mut y = [0.0, 1.0, 0.0, 0.0];
        let (mut i2, mut half) = (0.0, f64::NAN);
        for step in 0..(END / STEP) as usize {
            let k1 = rhs(y);
            let k2 = rhs(add(y, k1, 0.5 * STEP));
            let k3 = rhs(add(y, k2, 0.5 * STEP));
            let k4 = rhs(add(y, k3, STEP));
            let next: [f64; 4] =
                std::array::from_fn(|i| y[i] + STEP / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            i2 += 0.5 * STEP * (y[1] * y[1] + next[1] * next[1]);
            if half.is_nan() && next[1] <= 0.5 {
                half = STEP * (step as f64 + (y[1] - 0.5) / (y[1] - next[1]));
            }
            y = next;
            if y[1] < 0.0 {
                return (true, y[0], i2, half);
            }
        }
        (false, y[0], i2, half)
    };
    if !(prandtl.is_finite() && prandtl > 0.0) {
        return None;
    }
    let k = shooting_parameter(|k| shoot(k).0, 1e-4, 100.0)?;
    let (_, f_inf, i2, half) = shoot(k);
    Some(Similarity {
        coefficient: i2 / (2.0 * f_inf.powi(3)),
        gaussian_alpha: Similarity::gaussian_alpha(2, half, 2.0 * f_inf, 2.0 * i2),
        half_width_spreading: half * i2 / (f_inf * f_inf),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_plume_coefficient_matches_the_similarity_solution() {
        // Solved independently (numpy RK4 with shooting, step 5e-4): c = 0.13437 for Pr = 1 and
        // 0.11399 for Pr = 0.7.
        let c1 = planar_plume_coefficient(1.0);
        assert!((c1 - 0.13437).abs() < 2e-4, "Pr 1: {c1}");
        let c07 = planar_plume_coefficient(0.7);
        assert!((c07 - 0.11399).abs() < 2e-4, "Pr 0.7: {c07}");
        assert!(planar_plume_coefficient(-1.0).is_nan());
    }

    #[test]
    fn round_plume_coefficient_matches_the_similarity_solution() {
        // Solved independently (the equations derived with sympy, pure-Python RK4 shooting at steps 2e-3
        // and 1e-3, which agree to 1e-8): c = 3/(5 F_inf) = 0.173745 for Pr = 1 and 0.131145 for Pr = 0.7.
        let c1 = round_plume_coefficient(1.0);
        assert!((c1 - 0.173745).abs() < 1e-4, "Pr 1: {c1}");
        let c07 = round_plume_coefficient(0.7);
        assert!((c07 - 0.131145).abs() < 1e-4, "Pr 0.7: {c07}");
        assert!(round_plume_coefficient(f64::NAN).is_nan());
    }

    #[test]
    fn round_plume_profile_starts_at_the_source_fluxes() {
        // The profile's virtual origin gives the MTT plume the source's Q0 at the source, and nu_T(z)
        // = c alpha M(z)^(1/2) with M from the same plume at every height above it.
        let disc = |velocity: f64, buoyancy: f64| Source {
            centre: vec![0.3, 0.3],
            width: 0.12,
            velocity,
            buoyancy,
            columns: 32,
            resolved_area: 0.0036,
        };
        let (source, alpha) = (disc(0.25, 1.0), 0.12);
        let (nu0, profile) = self_similar_eddy_viscosity(3, &source, alpha, 0.06, 1.0).unwrap();
        let p = profile.unwrap();
        assert_eq!(p.exponent, 2.0 / 3.0);
        let q0: f64 = 0.0036 * 0.25;
        let f0 = q0;
        let q = |z: f64| 1.2 * alpha * (0.9 * alpha).cbrt() * f0.cbrt() * z.powf(5.0 / 3.0);
        assert!((q(p.z_virtual) / q0 - 1.0).abs() < 1e-12);
        let c = round_plume_coefficient(1.0);
        for dz in [0.0, 0.1, 0.5] {
            let nu = c * alpha * (0.9 * alpha * f0).cbrt() * (dz + p.z_virtual).powf(2.0 / 3.0);
            assert!((nu0 * p.factor(0.06 + dz) / nu - 1.0).abs() < 1e-12, "at {dz}");
        }
        // The round jet keeps its constant nu_T.
        let jet = disc(1.0, 0.0);
        let (nu, none) = self_similar_eddy_viscosity(3, &jet, 0.127, 0.06, 1.0).unwrap();
        assert!(none.is_none() && nu == eddy_viscosity(3, &jet, 0.127, 1.0));
    }

    #[test]
    fn the_potential_core_grows_linearly_to_the_round_jet_s_constant_nu_t() {
        let jet = Source {
            centre: vec![0.3, 0.3],
            width: 0.12,
            velocity: 1.0,
            buoyancy: 0.0,
            columns: 32,
            resolved_area: 0.0036,
        };
        let (alpha, z_source, core) = (0.127, 0.06, 0.6);
        let far = eddy_viscosity(3, &jet, alpha, 1.0);
        let (nu0, p) = potential_core_eddy_viscosity(&jet, alpha, z_source, core);
        assert!(p.is_potential_core());
        let nu = |dz: f64| nu0 * p.factor(z_source + dz);
        // A tenth of the far field at the source and below it, the far field from the core's end on,
        // and a straight line between (equal steps of height, equal steps of nu_T).
        for (dz, want) in [(-0.05, CORE_START * far), (0.0, CORE_START * far), (core, far), (2.0 * core, far)] {
            assert!((nu(dz) / want - 1.0).abs() < 1e-12, "at {dz}: {} against {want}", nu(dz));
        }
        let steps: Vec<f64> = (0..4).map(|k| nu(0.25 * core * (k + 1) as f64) - nu(0.25 * core * k as f64)).collect();
        assert!(steps.iter().all(|s| (s / steps[0] - 1.0).abs() < 1e-9), "{steps:?}");
        // The self-similar profiles have no cap.
        let (_, plume) = self_similar_eddy_viscosity(3, &Source { buoyancy: 1.0, ..jet }, 0.12, 0.06, 1.0).unwrap();
        assert!(!plume.unwrap().is_potential_core());
    }

    #[test]
    fn the_models_similarity_profiles_measure_as_the_analysis_measures_them() {
        // The jets' profiles are closed forms: integrate them here by the midpoint rule and find the
        // half-width by bisection, apart from the formulas in `similarity`.
        let measure = |dimension: usize, w: &dyn Fn(f64) -> f64| {
            let (n, end) = (400_000, 400.0);
            let dx = end / n as f64;
            let weight = |x: f64| if dimension == 3 { 2.0 * x } else { 2.0 };
            let (mut q, mut m) = (0.0, 0.0);
            for i in 0..n {
                let x = (i as f64 + 0.5) * dx;
                q += weight(x) * w(x) * dx;
                m += weight(x) * w(x) * w(x) * dx;
            }
            let (mut lo, mut hi) = (0.0, 10.0);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if w(mid) > 0.5 { lo = mid } else { hi = mid }
            }
            let half = lo;
            let ln2 = std::f64::consts::LN_2;
            let pi = std::f64::consts::PI;
            if dimension == 3 {
                (half * half / ln2 / q) / (half * half / (2.0 * ln2) / m).sqrt()
            } else {
                ((pi / ln2).sqrt() * half / q).powi(2) / ((pi / (2.0 * ln2)).sqrt() * half / m)
            }
        };
        let round_jet = similarity(3, false, 1.0).unwrap();
        let schlichting = measure(3, &|xi: f64| (1.0 + xi * xi / 4.0).powi(-2));
        assert!((round_jet.gaussian_alpha - schlichting).abs() < 1e-3, "{round_jet:?} against {schlichting}");
        assert!((round_jet.gaussian_alpha - 0.631).abs() < 1e-3);
        let planar_jet = similarity(2, false, 1.0).unwrap();
        let goertler = measure(2, &|eta: f64| 1.0 / eta.cosh().powi(2));
        assert!((planar_jet.gaussian_alpha - goertler).abs() < 1e-3, "{planar_jet:?} against {goertler}");
        assert!((planar_jet.half_width_spreading - 1.175).abs() < 1e-3);
        // The plumes against the same equations solved independently (pure-Python RK4 shooting, step
        // 2e-3; session 26, docs/physics.md): round Pr 1: Gaussian alpha 0.6299 alpha, d b_1/2/dz 0.4450
        // alpha; Pr 0.7: 0.5793, 0.4093; line plume Pr 1: 0.9018, 0.5991.
        let round = round_plume_similarity(1.0).unwrap();
        assert!(
            (round.gaussian_alpha - 0.6299).abs() < 5e-4 && (round.half_width_spreading - 0.4450).abs() < 5e-4,
            "{round:?}"
        );
        let round07 = round_plume_similarity(0.7).unwrap();
        assert!(
            (round07.gaussian_alpha - 0.5793).abs() < 5e-4 && (round07.half_width_spreading - 0.4093).abs() < 5e-4,
            "{round07:?}"
        );
        let line = planar_plume_similarity(1.0).unwrap();
        assert!(
            (line.gaussian_alpha - 0.9018).abs() < 5e-4 && (line.half_width_spreading - 0.5991).abs() < 5e-4,
            "{line:?}"
        );
        assert!(round_plume_similarity(-1.0).is_none() && planar_plume_similarity(f64::NAN).is_none());
    }
}
