//! Taylor-Green vortex, 2-D, periodic, Re = 100: the velocity amplitude must decay as
//! U exp(-8 pi^2 nu t) (REFERENCE.md), converging with resolution.

use crate::common::*;
use plumesph::init::taylor_green_amplitude;

/// Relative error of max|u| against the analytic amplitude at t = 0.5, for n x n particles.
fn amplitude_error(n: usize) -> f64 {
    let case = variant("taylor_green_2d.toml", &[("particles.spacing", toml::Value::Float(1.0 / n as f64))]);
    let mut s = solver::<f64, 2>(&case);
    s.advance_to(0.5).unwrap();
    let exact = taylor_green_amplitude(&case, 0.5);
    (max_fluid_speed(&s) - exact).abs() / exact
}

#[test]
fn taylor_green_decay_converges() {
    let e25 = amplitude_error(25);
    let e50 = amplitude_error(50);
    println!("Taylor-Green max|u| error at t = 0.5: 25^2 {e25:.4}, 50^2 {e50:.4}");
    // Bound for 50^2: see docs/verification.md (the measured error with a margin for platform
    // differences; the viscous decay itself is 33 % by t = 0.5, so 5 % resolves it well).
    assert!(e50 < 0.03, "50^2 error {e50}");
    assert!(e50 < e25, "error must fall with resolution: 25^2 {e25}, 50^2 {e50}");
}
