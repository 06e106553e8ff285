//! Stage `correction` (WGSL twin: shaders/correction.wgsl): the kernel gradient correction of Bonet &
//! Lok (1999, CMAME 180, 97, eq. 45; Randles & Libersky 1996). Each fluid particle's moment matrix
//! M_i = sum_j V_j x_ji (x) grad_i W_ij = -sum_j V_j F_ij x_ij (x) x_ij (V_j = m_j / rho_j, x_ji =
//! x_j - x_i) is the identity on a full, regular support and is not on a disordered or cut one; its
//! inverse L_i makes sum_j V_j (phi_j - phi_i) L_i grad_i W_ij exact for every linear phi. The
//! pressure term (src/cpu/terms/pressure.rs) and, unless `continuity = false`, the continuity term use
//! (L_i + L_j)/2 grad_i W_ij, so the pair forces stay antisymmetric and momentum is conserved.
//!
//! With `laplacian = true` the stage also gives each fluid particle the normalisation of Morris's
//! diffusion operator (src/cpu/terms/morris.rs): per unit diffusivity and with rho_i = rho_j the
//! operator applied to phi = |x - x_i|^2 is -2 sum_j V_j F_ij r^4/(r^2 + 0.01 h^2), where the Laplacian
//! is 2D; n_i = D / (-sum_j V_j F_ij r^4/(r^2 + 0.01 h^2)) makes it exact (1.039 at h/dx = 1.3 on the
//! square lattice, 1.015 at 1.5), and a pair uses (n_i + n_j)/2, which keeps the viscous forces
//! antisymmetric.
//!
//! Fixed, inflow and outlet particles keep the identity (their supports are cut by the base's floor or
//! stand for the flow beyond the domain), as does a fluid particle whose M is near singular
//! (det M < [`SINGULAR`]: a support with too few neighbours to fix a gradient).

use super::grid::Grid;
use super::particles::Neighbour;
use crate::kernel::{CubicSpline, Kernel, KernelKind, REGULARISATION, Shape, WendlandC2};
use crate::real::{Real, Vector, dot};
use crate::step::layout::FLUID;
use rayon::prelude::*;

/// det M below which a particle keeps the uncorrected gradient. M is the identity on a full support
/// (to the lattice sums' few per cent, docs/accuracy-cost.md); in the continuum half a support gives
/// det 0.25 in 2-D and 0.125 in 3-D (corrected), a quarter (a corner) about 0.037 in 2-D (corrected)
/// and 0.009 in 3-D (not). A bound on det does not bound L's largest eigenvalue (up to 1/SINGULAR in
/// one direction); the scenes so far give every fluid particle a full support (periodic sides, the
/// base below, the outlet above), where this never binds.
pub const SINGULAR: f64 = 0.01;

/// A particle's correction matrix, row-major.
pub type Matrix<T, const D: usize> = [[T; D]; D];

/// Values per particle the stage writes: L (D x D, row-major), then n.
pub const fn stride(d: usize) -> usize {
    d * d + 1
}

/// Where particle j's normalisation n_j lies in the stage's output.
#[inline(always)]
pub fn laplacian_of<T: Real, const D: usize>(correction: &[T], j: usize) -> T {
    correction[j * stride(D) + D * D]
}

pub fn identity<T: Real, const D: usize>() -> Matrix<T, D> {
    std::array::from_fn(|a| std::array::from_fn(|b| if a == b { T::ONE } else { T::ZERO }))
}

/// Adds one neighbour's part of M: -V_j F x_ij (x) x_ij.
#[inline(always)]
pub fn add_moment<T: Real, const D: usize>(m: &mut Matrix<T, D>, r: &Vector<T, D>, f: T, volume: T) {
    let w = -volume * f;
    for a in 0..D {
        for b in 0..D {
            m[a][b] += w * r[a] * r[b];
        }
    }
}

/// M^-1 (D = 2 or 3), or none where det M < SINGULAR.
pub fn inverse<T: Real, const D: usize>(m: &Matrix<T, D>) -> Option<Matrix<T, D>> {
    let mut l = identity::<T, D>();
    if D == 2 {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if det.to_f64() < SINGULAR {
            return None;
        }
        let inv = T::ONE / det;
        l[0][0] = m[1][1] * inv;
        l[0][1] = -m[0][1] * inv;
        l[1][0] = -m[1][0] * inv;
        l[1][1] = m[0][0] * inv;
    } else {
        // The adjugate over the determinant (indices computed, so that D = 2's instance holds no
        // out-of-range constant index).
        let c = |a: usize, b: usize| {
            let (a1, a2) = ((a + 1) % D, (a + 2) % D);
            let (b1, b2) = ((b + 1) % D, (b + 2) % D);
            m[a1][b1] * m[a2][b2] - m[a1][b2] * m[a2][b1]
        };
        let mut det = T::ZERO;
        for b in 0..D {
            det += m[0][b] * c(0, b);
        }
        if det.to_f64() < SINGULAR {
            return None;
        }
        let inv = T::ONE / det;
        for a in 0..D {
            for b in 0..D {
                l[a][b] = c(b, a) * inv;
            }
        }
    }
    Some(l)
}

/// (L_i + L_j)/2 x_ij: the direction of the pair's corrected gradient, which is this times F.
#[inline(always)]
pub fn corrected<T: Real, const D: usize>(li: &Matrix<T, D>, lj: &[T], r: &Vector<T, D>) -> Vector<T, D> {
    let half = T::from_f64(0.5);
    std::array::from_fn(|a| {
        let mut g = T::ZERO;
        for b in 0..D {
            g += half * (li[a][b] + lj[a * D + b]) * r[b];
        }
        g
    })
}

/// Every particle's L (D x D values, row-major) and n, in cell order: the fluid's from its neighbours'
/// positions and volumes (their neighbour records, from the `eos` stage), the identity and 1 for the
/// others and where det M < SINGULAR.
pub fn correction<T: Real, const D: usize>(
    kernel: &Kernel<T>,
    grid: &Grid<T, D>,
    start: &[u32],
    kind: &[u8],
    neighbours: &[Neighbour<T, D>],
    out: &mut Vec<T>,
) {
    match kernel.kind {
        KernelKind::WendlandC2 => correction_for::<T, D, WendlandC2>(kernel, grid, start, kind, neighbours, out),
        KernelKind::CubicSpline => correction_for::<T, D, CubicSpline>(kernel, grid, start, kind, neighbours, out),
    }
}

/// The stage for a kernel shape known at compile time (as the rates pass is specialised).
fn correction_for<T: Real, const D: usize, K: Shape>(
    kernel: &Kernel<T>,
    grid: &Grid<T, D>,
    start: &[u32],
    kind: &[u8],
    neighbours: &[Neighbour<T, D>],
    out: &mut Vec<T>,
) {
    let n = neighbours.len();
    out.resize(n * stride(D), T::ZERO);
    let support_sq = kernel.support_sq;
    let eps_h2 = T::from_f64(REGULARISATION) * kernel.h * kernel.h;
    out.par_chunks_mut(stride(D)).enumerate().for_each(|(i, l)| {
        let (matrix, norm) = if kind[i] == FLUID {
            let me = &neighbours[i];
            let mut m = [[T::ZERO; D]; D];
            let mut quartic = T::ZERO;
            for &(first, last, shift) in grid.neighbour_runs(&grid.coords(&me.pos)).as_slice() {
                let xi: Vector<T, D> = std::array::from_fn(|k| me.pos[k] - shift[k]);
                for (o, nj) in neighbours[start[first] as usize..start[last + 1] as usize].iter().enumerate() {
                    let r: Vector<T, D> = std::array::from_fn(|k| xi[k] - nj.pos[k]);
                    let r2 = dot(&r, &r);
                    if r2 < support_sq && start[first] as usize + o != i {
                        let (f, volume) = (kernel.gradient_factor_of::<K>(r2.sqrt()), nj.mass / nj.rho);
                        add_moment(&mut m, &r, f, volume);
                        quartic -= volume * f * r2 * r2 / (r2 + eps_h2);
                    }
                }
            }
            match inverse(&m) {
                Some(l) => (l, T::from_f64(D as f64) / quartic),
                None => (identity(), T::ONE),
            }
        } else {
            (identity(), T::ONE)
        };
        for a in 0..D {
            l[a * D..(a + 1) * D].copy_from_slice(&matrix[a]);
        }
        l[D * D] = norm;
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disordered cloud about the origin: a lattice of spacing 1 with each site moved by up to
    /// `disorder` in each direction (a fixed linear congruential sequence).
    fn cloud<const D: usize>(disorder: f64) -> Vec<Vector<f64, D>> {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let side = 9i64;
        let mut points = Vec::new();
        for k in 0..(2 * side + 1).pow(D as u32) {
            let mut p = [0.0; D];
            let mut c = k;
            for x in p.iter_mut() {
                *x = (c % (2 * side + 1) - side) as f64;
                c /= 2 * side + 1;
            }
            if p.iter().all(|&x| x == 0.0) {
                continue;
            }
            for x in p.iter_mut() {
                *x += 2.0 * disorder * next();
            }
            points.push(p);
        }
        points
    }

    /// The gradient of phi(x) = g . x at the origin from the cloud, corrected or not.
    fn gradient<const D: usize>(points: &[Vector<f64, D>], g: &Vector<f64, D>, correct: bool) -> Vector<f64, D> {
        let kernel = Kernel::<f64>::new(KernelKind::WendlandC2, 1.3, D);
        let volume = 1.0;
        let near: Vec<_> = points.iter().filter(|p| dot(p, p) < kernel.support_sq).collect();
        let mut m = [[0.0; D]; D];
        for p in &near {
            let r: Vector<f64, D> = std::array::from_fn(|k| -p[k]);
            add_moment(&mut m, &r, kernel.gradient_factor(dot(&r, &r).sqrt()), volume);
        }
        let l = if correct { inverse(&m).unwrap() } else { identity() };
        let flat: Vec<f64> = l.iter().flatten().copied().collect();
        let mut sum = [0.0; D];
        for p in &near {
            let r: Vector<f64, D> = std::array::from_fn(|k| -p[k]);
            let f = kernel.gradient_factor(dot(&r, &r).sqrt());
            let dir = corrected(&l, &flat, &r);
            for k in 0..D {
                sum[k] += volume * dot(g, p) * f * dir[k];
            }
        }
        sum
    }

    fn error<const D: usize>(disorder: f64, correct: bool) -> f64 {
        let g: Vector<f64, D> = std::array::from_fn(|k| 1.0 + k as f64 * 0.7);
        let got = gradient::<D>(&cloud::<D>(disorder), &g, correct);
        (0..D).map(|k| (got[k] - g[k]).abs()).fold(0.0, f64::max) / g.iter().fold(0.0, |a, &b| a.max(b.abs()))
    }

    #[test]
    fn the_corrected_gradient_of_a_linear_field_is_exact_on_a_disordered_cloud() {
        // Uncorrected, the lattice sums miss by 2.6 % (2-D, h/dx = 1.3) and disorder adds to it; the
        // corrected gradient is exact to round-off, in 2-D and 3-D.
        for disorder in [0.0, 0.2, 0.4] {
            let (plain, fixed) = (error::<2>(disorder, false), error::<2>(disorder, true));
            assert!(plain > 0.01, "2-D, disorder {disorder}: uncorrected error {plain}");
            assert!(fixed < 1e-12, "2-D, disorder {disorder}: corrected error {fixed}");
            let (plain, fixed) = (error::<3>(disorder, false), error::<3>(disorder, true));
            assert!(plain > 0.005, "3-D, disorder {disorder}: uncorrected error {plain}");
            assert!(fixed < 1e-12, "3-D, disorder {disorder}: corrected error {fixed}");
        }
    }

    /// Morris's operator per unit diffusivity (rho_i = rho_j = 1, V = 1) applied to phi at the origin,
    /// normalised as the stage does or not.
    fn laplacian<const D: usize>(
        points: &[Vector<f64, D>],
        phi: impl Fn(&Vector<f64, D>) -> f64,
        normalise: bool,
    ) -> f64 {
        let kernel = Kernel::<f64>::new(KernelKind::WendlandC2, 1.3, D);
        let eps_h2 = REGULARISATION * kernel.h * kernel.h;
        let near: Vec<_> = points.iter().filter(|p| dot(p, p) < kernel.support_sq).collect();
        let (mut sum, mut quartic) = (0.0, 0.0);
        for p in &near {
            let r2 = dot(p, p);
            let f = kernel.gradient_factor(r2.sqrt());
            sum += 2.0 * f * r2 / (r2 + eps_h2) * (phi(&[0.0; D]) - phi(p));
            quartic -= f * r2 * r2 / (r2 + eps_h2);
        }
        if normalise { sum * D as f64 / quartic } else { sum }
    }

    #[test]
    fn the_normalised_diffusion_operator_is_exact_for_the_squared_distance() {
        // Its deficit without: 3.7 % on the 2-D lattice at h/dx = 1.3 (the lattice sums and the
        // 0.01 h^2 regularisation), more on a disordered cloud; normalised, phi = |x|^2 has its
        // Laplacian 2D to round-off, and on the lattice phi = x^2 its 2 (by symmetry).
        let square = |p: &Vector<f64, 2>| p[0] * p[0] + p[1] * p[1];
        for disorder in [0.0, 0.2, 0.4] {
            let cloud = cloud::<2>(disorder);
            let plain = laplacian::<2>(&cloud, square, false) / 4.0 - 1.0;
            let fixed = laplacian::<2>(&cloud, square, true) / 4.0 - 1.0;
            assert!(plain.abs() > 0.02, "disorder {disorder}: deficit {plain}");
            assert!(fixed.abs() < 1e-12, "disorder {disorder}: normalised error {fixed}");
        }
        let cube = cloud::<3>(0.3);
        let fixed = laplacian::<3>(&cube, |p| dot(p, p), true) / 6.0 - 1.0;
        assert!(fixed.abs() < 1e-12, "3-D: normalised error {fixed}");
        let x2 = laplacian::<2>(&cloud::<2>(0.0), |p| p[0] * p[0], true) / 2.0 - 1.0;
        assert!(x2.abs() < 1e-12, "x^2 on the lattice: {x2}");
    }

    #[test]
    fn the_inverse_inverts_and_a_near_singular_moment_keeps_the_identity() {
        let m = [[2.0, 0.3, 0.1], [0.3, 1.5, -0.2], [0.1, -0.2, 0.9]];
        let l = inverse::<f64, 3>(&m).unwrap();
        for a in 0..3 {
            for b in 0..3 {
                let p: f64 = (0..3).map(|k| m[a][k] * l[k][b]).sum();
                assert!((p - if a == b { 1.0 } else { 0.0 }).abs() < 1e-14, "({a},{b}): {p}");
            }
        }
        let thin = [[1.0, 0.0], [0.0, 0.005]];
        assert_eq!(inverse::<f64, 2>(&thin), None);
    }
}
