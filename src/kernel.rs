//! Smoothing kernels, both with compact support radius 2h.
//!
//! - Wendland C2 (Wendland 1995; normalisation as in Dehnen & Aly 2012, MNRAS 425, 1068, Table 1,
//!   rescaled to support 2h): W = a_d (1 - q/2)^4 (2q + 1), a_2 = 7/(4 pi h^2), a_3 = 21/(16 pi h^3).
//! - Cubic spline (Monaghan & Lattanzio 1985; Monaghan 2005, eq. 2.6):
//!   W = s_d [1 - 3/2 q^2 + 3/4 q^3] for q < 1, s_d/4 (2 - q)^3 for 1 <= q < 2,
//!   s_2 = 10/(7 pi h^2), s_3 = 1/(pi h^3).
//!
//! `gradient_factor` returns (dW/dr)/r, so grad_i W_ij = gradient_factor(r) * (x_i - x_j): no division by r.

use crate::real::Real;
use serde::Deserialize;
use std::f64::consts::PI;

/// The pair terms' regularisation of 1/r^2, eps = REGULARISATION h^2 (Monaghan 1992; Morris, Fox & Zhu
/// 1997): Morris's operator, the artificial viscosity, density diffusion and the normalisation of
/// Morris's operator (`cpu::correction`), which is exact only with the operator's own value. WGSL twin:
/// shaders/common/kernel.wgsl.
pub const REGULARISATION: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelKind {
    WendlandC2,
    CubicSpline,
}

impl KernelKind {
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::WendlandC2 => "wendland_c2",
            KernelKind::CubicSpline => "cubic_spline",
        }
    }

    /// Dimensionless normalisation sigma_d such that W = sigma_d / h^d * f(q).
    pub fn sigma(self, dimension: usize) -> f64 {
        match (self, dimension) {
            (KernelKind::WendlandC2, 2) => 7.0 / (4.0 * PI),
            (KernelKind::WendlandC2, _) => 21.0 / (16.0 * PI),
            (KernelKind::CubicSpline, 2) => 10.0 / (7.0 * PI),
            (KernelKind::CubicSpline, _) => 1.0 / PI,
        }
    }
}

/// A kernel evaluated at a fixed smoothing length, with its constants folded in.
#[derive(Clone, Copy, Debug)]
pub struct Kernel<T> {
    pub kind: KernelKind,
    pub h: T,
    inv_h: T,
    /// sigma_d / h^d
    value_norm: T,
    /// sigma_d / h^(d+2)
    gradient_norm: T,
    /// (2h)^2, the squared support radius.
    pub support_sq: T,
}

impl<T: Real> Kernel<T> {
    pub fn new(kind: KernelKind, h: f64, dimension: usize) -> Self {
        let sigma = kind.sigma(dimension);
        let hd = h.powi(dimension as i32);
        Kernel {
            kind,
            h: T::from_f64(h),
            inv_h: T::from_f64(1.0 / h),
            value_norm: T::from_f64(sigma / hd),
            gradient_norm: T::from_f64(sigma / (hd * h * h)),
            support_sq: T::from_f64(4.0 * h * h),
        }
    }

    pub fn support(&self) -> T {
        self.h + self.h
    }

    /// W(r); zero at and beyond r = 2h.
    #[inline(always)]
    pub fn value(&self, r: T) -> T {
        match self.kind {
            KernelKind::WendlandC2 => self.value_of::<WendlandC2>(r),
            KernelKind::CubicSpline => self.value_of::<CubicSpline>(r),
        }
    }

    /// (dW/dr)/r, finite at r = 0; zero at and beyond r = 2h.
    #[inline(always)]
    pub fn gradient_factor(&self, r: T) -> T {
        match self.kind {
            KernelKind::WendlandC2 => self.gradient_factor_of::<WendlandC2>(r),
            KernelKind::CubicSpline => self.gradient_factor_of::<CubicSpline>(r),
        }
    }

    /// W(r) for a kernel shape known at compile time (hot loops are specialised on it).
    #[inline(always)]
    pub fn value_of<S: Shape>(&self, r: T) -> T {
        let q = r * self.inv_h;
        if q >= T::from_f64(2.0) { T::ZERO } else { self.value_norm * S::f(q) }
    }

    /// (dW/dr)/r for a kernel shape known at compile time.
    #[inline(always)]
    pub fn gradient_factor_of<S: Shape>(&self, r: T) -> T {
        let q = r * self.inv_h;
        if q >= T::from_f64(2.0) { T::ZERO } else { self.gradient_norm * S::df_over_q(q) }
    }
}

/// A kernel's shape f(q) on 0 <= q < 2, W = sigma_d / h^d f(q), and f'(q)/q.
pub trait Shape: Send + Sync + 'static {
    const KIND: KernelKind;
    fn f<T: Real>(q: T) -> T;
    fn df_over_q<T: Real>(q: T) -> T;
}

pub struct WendlandC2;
pub struct CubicSpline;

impl Shape for WendlandC2 {
    const KIND: KernelKind = KernelKind::WendlandC2;
    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        let s = T::ONE - T::from_f64(0.5) * q;
        let s2 = s * s;
        s2 * s2 * (T::from_f64(2.0) * q + T::ONE)
    }
    /// d/dq [(1-q/2)^4 (2q+1)] = -5 q (1-q/2)^3, divided by q.
    #[inline(always)]
    fn df_over_q<T: Real>(q: T) -> T {
        let s = T::ONE - T::from_f64(0.5) * q;
        T::from_f64(-5.0) * s * s * s
    }
}

impl Shape for CubicSpline {
    const KIND: KernelKind = KernelKind::CubicSpline;
    #[inline(always)]
    fn f<T: Real>(q: T) -> T {
        if q < T::ONE {
            T::ONE - T::from_f64(1.5) * q * q + T::from_f64(0.75) * q * q * q
        } else {
            let s = T::from_f64(2.0) - q;
            T::from_f64(0.25) * s * s * s
        }
    }
    #[inline(always)]
    fn df_over_q<T: Real>(q: T) -> T {
        if q < T::ONE {
            T::from_f64(-3.0) + T::from_f64(2.25) * q
        } else {
            let s = T::from_f64(2.0) - q;
            T::from_f64(-0.75) * s * s / q
        }
    }
}
