//! Hydrostatic column, 2-D: periodic sides, fixed-particle base, gravity. After settling the pressure
//! must be rho0 g (depth) and the fluid must stay at rest.

use crate::common::*;
use plumesph::step::FLUID;

#[test]
fn column_stays_hydrostatic() {
    let case = load("hydrostatic_2d.toml");
    let mut s = solver::<f64, 2>(&case);
    s.advance_to(2.0).unwrap();
    let snap = s.snapshot();
    let pos = &snap.field("position").unwrap().data;
    let p = &snap.field("pressure").unwrap().data;
    let g = 9.81;
    let surface = case.fill_hi[1];
    let (mut sum, mut n) = (0.0, 0);
    for i in 0..snap.len() {
        let depth = surface - pos[2 * i + 1];
        // Below the top fifth: near the free surface rho0 g depth is small and relative errors are noise.
        if snap.kind[i] == FLUID && depth > 0.2 * surface {
            let exact = case.rho0 * g * depth;
            sum += (p[i] - exact).abs() / exact;
            n += 1;
        }
    }
    let mean_error = sum / n as f64;
    let speed = max_fluid_speed(&s);
    println!("hydrostatic: mean |p - rho g d| / (rho g d) = {mean_error:.4}, max speed {speed:.4e} (c0 {})", case.c0);
    // "Within a few percent": the continuity density near the fixed base carries a ~3 % offset that
    // the acoustic settling leaves behind (docs/verification.md).
    assert!(mean_error < 0.05, "pressure error {mean_error}");
    assert!(speed < 0.005 * case.c0, "speed {speed} is not a small fraction of c0 = {}", case.c0);
    assert!(
        (0..s.len()).all(|i| s.state.kind[i] != FLUID || s.state.pos[i][1] > case.lo[1]),
        "a particle passed below the base"
    );
}
