//! Taylor-Green vortex, 2-D, periodic, Re = 100: the velocity amplitude must decay as
//! U exp(-8 pi^2 nu t) (REFERENCE.md), converging with resolution, and the field must stay as close to
//! the analytic one as PySPH's EDAC scheme keeps it over a long run.

use crate::common::*;
use plumesph::commands::verify::{TaylorGreenRow, taylor_green_errors};

/// The errors at time t for n x n particles, run straight to t.
fn errors_at(n: usize, t: f64) -> TaylorGreenRow {
    let case = variant("taylor_green_2d.toml", &[("particles.spacing", toml::Value::Float(1.0 / n as f64))]);
    taylor_green_errors(&case, &[t]).unwrap()[0]
}

#[test]
fn taylor_green_decay_converges() {
    let (e25, e50) = (errors_at(25, 0.5), errors_at(50, 0.5));
    println!("Taylor-Green at t = 0.5: 25^2 {e25:?}, 50^2 {e50:?}");
    // max|u| for 50^2: the viscous decay itself is 33 % by t = 0.5, so 3 % resolves it to a tenth
    // (docs/verification.md; measured 1.1 %).
    assert!(e50.amplitude_error < 0.03, "50^2 max|u| error {}", e50.amplitude_error);
    // The L1 error of the field, not max|u| (one particle's statistic, which at this resolution can be
    // below the coarser run's by chance): measured 2.6x smaller at 50^2; a first-order scheme would
    // halve it, so 1.5x leaves room for platform differences and still fails a scheme that does not
    // converge.
    assert!(e50.l1_error < e25.l1_error / 1.5, "L1 error must fall with resolution: 25^2 {e25:?}, 50^2 {e50:?}");
}

#[test]
fn taylor_green_stays_as_accurate_as_pysph_edac_to_t_1() {
    // PySPH 1.0b2's EDAC scheme on the same problem at 50^2 (`pysph run taylor_green --scheme edac
    // --nx 50 --tf 2`, issue 27): linf 0.049 and l1 0.036 at t = 1, in its definitions (max|u|, and the
    // L1 error of the speed). The shipped scene measured 0.017 and 0.010 (docs/verification.md); the
    // scheme the scene had before (h/dx = 1.3, shifting 3) gave 0.068 and 0.17 and fails.
    let e = errors_at(50, 1.0);
    println!("Taylor-Green 50^2 at t = 1: {e:?}");
    assert!(e.amplitude_error < 0.049, "max|u| error {} above EDAC's 0.049", e.amplitude_error);
    assert!(e.speed_l1_error < 0.036, "l1 error of the speed {} above EDAC's 0.036", e.speed_l1_error);
}

#[test]
fn the_corrected_scheme_converges_faster_over_the_long_run() {
    // With the kernel gradient correction and the normalised diffusion operator (docs/verification.md,
    // session 35) the shipped scheme's viscous deficit is gone, and the field error at t = 1 falls by
    // 3.3x from 25^2 to 50^2 (an order of 1.7) where the shipped scheme's falls by 2.0x (`plumesph
    // verify-taylor-green SCENE --particles 25|50 --until 1`, and printed here). 2.5x fails the shipped
    // scheme and leaves room for platform round-off.
    let corrected = |n: usize| {
        let mut on = toml::Table::new();
        on.insert("laplacian".into(), toml::Value::Boolean(true));
        let case = variant(
            "taylor_green_2d.toml",
            &[
                ("particles.spacing", toml::Value::Float(1.0 / n as f64)),
                ("effects.gradient_correction", toml::Value::Table(on)),
            ],
        );
        taylor_green_errors(&case, &[1.0]).unwrap()[0]
    };
    let (e25, e50) = (corrected(25), corrected(50));
    let (s25, s50) = (errors_at(25, 1.0), errors_at(50, 1.0));
    println!("Taylor-Green at t = 1, corrected: 25^2 {e25:?}, 50^2 {e50:?}; shipped: 25^2 {s25:?}, 50^2 {s50:?}");
    assert!(e50.l1_error < e25.l1_error / 2.5, "corrected: 25^2 {e25:?}, 50^2 {e50:?}");
    assert!(e50.l1_error < s50.l1_error, "corrected {e50:?} against shipped {s50:?}");
}
