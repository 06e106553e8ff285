//! The jet region's vertical momentum budget (docs/validation.md, "The jet region's momentum budget").
//! Integrated over the jet region, out to its outer face R (the face of the last bin before the
//! mean w crosses zero, within dr/2 of the crossing), the steady momentum equation reads
//!   dM/dz = buoyancy_force + pressure_force + edge_shear + edge_advection,
//! pressure_force minus the integral of dh/dz over the region (h = p/rho + g z: the change of
//! M_pressure, the ambient's gradient and the pressure on the flanks where the region widens; the
//! flow-force form d(M + M_pressure)/dz keeps only the first), edge_shear the eddy-viscous stress
//! nu dw/dr on the face's perimeter and edge_advection the radial flux of vertical momentum through
//! it, -mean(u_r w): mostly the resolved turbulence's u_r'w', the mean w being near zero there. Every
//! term is taken on the same surface, so the budget is one control volume's. An unbounded jet has
//! both edge terms -> 0 far out and MTT neither; in a periodic box the return flow crosses w = 0 with
//! a finite slope and fluctuates, so both can take momentum MTT's M keeps.

use super::profiles::{Bins, Profiles, edge_bins};
use super::series::standard_error_of_mean;

/// The mean w about band j's edge: the two sampled bins either side of the region's outer face R (the
/// last bin inside and the first with w <= 0), at their mean radii (on a lattice a bin's fluid can sit
/// a good part of a bin from its centre). Their chord is a central difference about their midpoint,
/// near the face: its slope error there is w''' dr^2 / 24. The curvature of a least-squares quadratic
/// through them and one more bin either side moves it from the midpoint to R (the quadratic's own
/// slope at R, a four-point fit's, would be wrong by about w''' dr^2 / 4).
struct Edge {
    /// The chord's slope, about the midpoint of the two bins' mean radii, and the fitted curvature
    /// (w'' / 2; None with too few sampled bins).
    chord: f64,
    midpoint: f64,
    curvature: Option<f64>,
    /// The sampled bins either side of the face and their mean radii.
    inner: usize,
    outer: usize,
    inner_radius: f64,
    outer_radius: f64,
}

impl Edge {
    /// dw/dr at radius r near the face.
    fn slope_at(&self, r: f64) -> f64 {
        self.chord + self.curvature.map_or(0.0, |c2| 2.0 * c2 * (r - self.midpoint))
    }
}

/// Band j's edge about the bins either side of `edge` (the region's outer face, on a bin boundary).
fn edge_of(bins: &Bins, j: usize, edge: f64) -> Option<Edge> {
    let outer = edge_bins(edge, bins.dr).filter(|&n| n >= 1 && n < bins.nr)?;
    let (w, radius) = (bins.radial_w(j), bins.radial_r(j));
    let sampled = |i: &usize| w[*i].is_finite();
    let inner = (0..outer).rev().find(sampled)?;
    let chord = (w[outer] - w[inner]) / (radius[outer] - radius[inner]);
    let midpoint = 0.5 * (radius[inner] + radius[outer]);
    let mut points: Vec<usize> = (0..inner).rev().filter(sampled).take(1).collect();
    points.extend([inner, outer]);
    points.extend((outer + 1..bins.nr).filter(sampled).take(1));
    let curvature = quadratic(points.iter().map(|&i| (radius[i] - midpoint, w[i]))).map(|[_, _, c2]| c2);
    Some(Edge { chord, midpoint, curvature, inner, outer, inner_radius: radius[inner], outer_radius: radius[outer] })
}

/// Least-squares c0 + c1 x + c2 x^2 through the points; None with fewer than 3 or a singular system.
fn quadratic(points: impl Iterator<Item = (f64, f64)>) -> Option<[f64; 3]> {
    let (mut a, mut y, mut n) = ([[0.0f64; 3]; 3], [0.0f64; 3], 0);
    for (x, v) in points {
        let p = [1.0, x, x * x];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += p[r] * p[c];
            }
            y[r] += p[r] * v;
        }
        n += 1;
    }
    if n < 3 {
        return None;
    }
    // Cramer's rule on the 3x3 normal equations.
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    if d.abs() < 1e-300 {
        return None;
    }
    let mut c = [0.0; 3];
    for (k, ck) in c.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = y[r];
        }
        *ck = det(&m) / d;
    }
    Some(c)
}

/// Per band: the shear force on the jet region per unit height at its outer face r = R (the face of
/// its last bin, within dr/2 of the mean w's zero crossing; the region M, pressure_force and the
/// solver's forces are summed over), perimeter x nu(z) x dw/dr (negative where the return flow drags
/// the jet down), and the vertical momentum the radial flow carries out through that face, -perimeter x
/// mean(u_r w) interpolated to R: the resolved turbulence's u_r'w', and the mean inflow's u_r w where
/// the face is not exactly at the crossing. The perimeter in the fluxes' convention (2 R round without
/// pi, 2 planar for both edges). NaN where a band has no jet or no edge inside the box. `nu(z)` at
/// height z above the source.
pub(crate) fn edge_terms(bins: &Bins, edge: &[f64], dimension: usize, nu: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
    (0..bins.nz)
        .map(|j| {
            let Some(e) = edge_of(bins, j, edge[j]) else { return (f64::NAN, f64::NAN) };
            let face = edge[j];
            let perimeter = if dimension == 2 { 2.0 } else { 2.0 * face };
            let flux = bins.radial_ur_w(j);
            let (r0, r1) = (e.inner_radius, e.outer_radius);
            let flux_at_face = flux[e.inner] + (flux[e.outer] - flux[e.inner]) * (face - r0) / (r1 - r0);
            (perimeter * nu(bins.z(j)) * e.slope_at(face), -perimeter * flux_at_face)
        })
        .unzip()
}

/// The budget over the fit range [z0, z1], as shares of `m_mean`: the momentum the edge's shear and
/// its advection take from the jet (minus their integrals over height), and what the budget leaves
/// unexplained, the change of M less the integrals of buoyancy_force, pressure_force, edge_shear and
/// edge_advection (trapezoidal over the bands). NaN where a band in the range lacks a term.
pub(crate) struct RangeBudget {
    pub shear_loss: f64,
    pub advection_loss: f64,
    pub residual: f64,
    /// What the ambient's pressure gradient takes: the integral of A dh_a/dz, A the jet region's area
    /// (round R^2 without pi, planar 2 R) and h_a the ambient head. A periodic box's return flow is
    /// driven down by a head rising with height, and the same gradient acts on the jet. A part of
    /// the pressure force.
    pub ambient_gradient_loss: f64,
    /// What the whole pressure force takes (minus the integral of `pressure_force`).
    pub pressure_force_loss: f64,
}

/// The bands of the fit range [z0, z1] as their first and last index; None where it holds fewer than two.
fn span_of(z: &[f64], (z0, z1): (f64, f64)) -> Option<(usize, usize)> {
    let first = z.iter().position(|&zj| zj >= z0 && zj <= z1)?;
    let last = z.iter().rposition(|&zj| zj >= z0 && zj <= z1)?;
    (last > first).then_some((first, last))
}

/// The trapezoidal integral of q(j) over the heights z from band `first` to band `last`.
fn trapezoid(z: &[f64], (first, last): (usize, usize), q: impl Fn(usize) -> f64) -> f64 {
    (first..last).map(|j| 0.5 * (q(j) + q(j + 1)) * (z[j + 1] - z[j])).sum()
}

/// The jet region's budget over the fit range.
pub(crate) fn over_range(p: &Profiles, range: (f64, f64), m_mean: f64, dimension: usize) -> RangeBudget {
    let Some(span) = span_of(&p.z, range) else {
        let nan = f64::NAN;
        return RangeBudget {
            shear_loss: nan,
            advection_loss: nan,
            residual: nan,
            ambient_gradient_loss: nan,
            pressure_force_loss: nan,
        };
    };
    let area = |j: usize| if dimension == 2 { 2.0 * p.edge[j] } else { p.edge[j] * p.edge[j] };
    let ambient_gradient: f64 =
        (span.0..span.1).map(|j| 0.5 * (area(j) + area(j + 1)) * (p.ambient_head[j + 1] - p.ambient_head[j])).sum();
    let integral = |q: &[f64]| trapezoid(&p.z, span, |j| q[j]);
    let (shear, advection) = (integral(&p.edge_shear), integral(&p.edge_advection));
    let pressure = integral(&p.pressure_force);
    let residual = p.m[span.1] - p.m[span.0] - integral(&p.buoyancy_force) - pressure - shear - advection;
    RangeBudget {
        shear_loss: -shear / m_mean,
        advection_loss: -advection / m_mean,
        residual: residual / m_mean,
        ambient_gradient_loss: ambient_gradient / m_mean,
        pressure_force_loss: -pressure / m_mean,
    }
}

/// The solver's own forces on the jet region over the fit range (analyse::forces), as shares of
/// `m_mean` taken from the jet: the eddy viscosity's and the artificial viscosity's (minus their
/// integrals), and what the other terms (pressure, body force, buoyancy) take beyond the continuum's
/// share of them, buoyancy_force + pressure_force from the mean fields; and the gap the solver's forces
/// leave, the change of M less their integral and the edge's advection (a steady flow's is zero, a
/// flow still accelerating has `unsteady`'s), and its standard error: the spread of the same residual
/// taken with each snapshot's own forces and M (the edge's advection the window's mean in each: its
/// own scatter is left out), over sqrt(n/tau), n their number and tau their autocorrelation time
/// (series::standard_error_of_mean; NaN with fewer than two). NaN without `--forces`.
pub(crate) struct ForceLosses {
    pub viscous: f64,
    pub artificial: f64,
    pub other: f64,
    pub residual: f64,
    pub residual_error: f64,
}

pub(crate) fn forces_over_range(p: &Profiles, range: (f64, f64), m_mean: f64) -> ForceLosses {
    let nan = f64::NAN;
    let nan = ForceLosses { viscous: nan, artificial: nan, other: nan, residual: nan, residual_error: nan };
    let Some(span) = span_of(&p.z, range) else { return nan };
    if p.viscous_force.len() != p.z.len() {
        return nan;
    }
    let integral = |q: &[f64]| trapezoid(&p.z, span, |j| q[j]);
    let continuum = integral(&p.buoyancy_force) + integral(&p.pressure_force);
    let (viscous, artificial, other) =
        (integral(&p.viscous_force), integral(&p.artificial_force), integral(&p.other_force));
    let advection = integral(&p.edge_advection);
    let gain = p.m[span.1] - p.m[span.0] - viscous - artificial - other - advection;
    let each: Vec<f64> = p
        .force_frames
        .iter()
        .map(|f| (f.m[span.1] - f.m[span.0] - trapezoid(&p.z, span, |j| f.force[j]) - advection) / m_mean)
        .collect();
    ForceLosses {
        viscous: -viscous / m_mean,
        artificial: -artificial / m_mean,
        other: -(other - continuum) / m_mean,
        residual: gain / m_mean,
        residual_error: standard_error_of_mean(&each),
    }
}

/// Minus the integral over [z0, z1] of d/dt (integral of w dA over the jet) between the window's
/// halves, whose mean times lie `span` apart, over `m_mean`: the unsteady term of the budget, on the
/// same side as its residual (a flow still accelerating has a negative one). Each half's jet region
/// is its own (out to its own edge).
pub(crate) fn unsteady(
    all: &Profiles,
    early: &Profiles,
    late: &Profiles,
    span: f64,
    range: (f64, f64),
    m_mean: f64,
) -> f64 {
    let Some(bands) = span_of(&all.z, range) else { return f64::NAN };
    if span <= 0.0 {
        return f64::NAN;
    }
    -trapezoid(&all.z, bands, |j| (late.q[j] - early.q[j]) / span) / m_mean
}
