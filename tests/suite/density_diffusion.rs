//! Density diffusion (delta-SPH, `[effects.density_diffusion]`; docs/physics.md, docs/stability.md):
//! what it conserves, that a hydrostatic column stays at rest with it (the hydrostatic correction), that
//! it smooths a noisy density field, and that its reference profile is the initial hydrostatic one.

use crate::common::*;
use plumesph::cpu::{Particles, Solver};
use plumesph::init::initial_particles;
use plumesph::scene::Case;
use plumesph::step::FLUID;
use toml::Value;

fn diffusion(delta: f64, hydrostatic: bool) -> (&'static str, Value) {
    let mut t = toml::Table::new();
    t.insert("delta".into(), Value::Float(delta));
    t.insert("hydrostatic".into(), Value::Boolean(hydrostatic));
    ("effects.density_diffusion", Value::Table(t))
}

/// xorshift64: reproducible noise.
fn noise(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed;
    move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// The fluid densities multiplied by 1 + amplitude * U(-1, 1).
fn noisy<const D: usize>(case: &Case, amplitude: f64, seed: u64) -> Particles<f64, D> {
    let mut p = initial_particles::<f64, D>(case);
    let mut r = noise(seed);
    for i in 0..p.len() {
        if p.kind[i] == FLUID {
            p.rho[i] *= 1.0 + amplitude * r();
        }
    }
    p
}

/// The Taylor-Green box at rest (periodic, no viscosity, no shifting): a plain acoustic medium.
fn box_at_rest(extra: &[(&str, Value)]) -> Case {
    let mut o = vec![
        ("initial.profile", Value::String("rest".into())),
        ("initial.velocity", Value::Float(0.0)),
        ("particles.spacing", Value::Float(1.0 / 32.0)),
    ];
    o.extend(extra.iter().cloned());
    let path = case_path("taylor_green_2d.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for key in ["effects.viscosity", "effects.particle_shifting"] {
        text = plumesph::scene::remove_key(&text, key).unwrap();
    }
    for (k, v) in o {
        text = plumesph::scene::override_key(&text, k, v).unwrap();
    }
    Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"))
}

/// At rest the continuity term is exactly zero (u_ij = 0), so the density rate is the diffusion alone.
/// Its pair terms times V_i = m_i/rho_i are antisymmetric, so sum_i V_i Drho_i/Dt = 0: the volume
/// integral of the density rate, the field's mass int rho dV, is unchanged by the term. Fixed particles
/// take no part in it.
fn assert_volume_weighted_rate_vanishes<const D: usize>(case: &Case, p: Particles<f64, D>) {
    let s = Solver::<f64, D>::new(case, p).unwrap();
    let st = &s.state;
    let (mut sum, mut scale, mut fixed) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..s.len() {
        let v = st.mass[i] / st.rho[i];
        if st.kind[i] == FLUID {
            sum += v * s.rates.drho[i];
            scale += v * s.rates.drho[i].abs();
        } else {
            fixed = fixed.max(s.rates.drho[i].abs());
        }
    }
    eprintln!("{}: sum V drho = {sum:.3e} against sum V |drho| = {scale:.3e}", case.path.display());
    assert!(scale > 0.0, "the term does nothing");
    // Each of ~1e3-1e4 particles sums ~20 pair terms: round-off of order 1e-15 of the scale.
    assert!(sum.abs() <= 1e-12 * scale, "sum V drho = {sum:e} of {scale:e}");
    assert_eq!(fixed, 0.0, "fixed particles got a diffusion rate");
}

#[test]
fn the_term_conserves_the_volume_integral_of_the_density() {
    let case = box_at_rest(&[diffusion(0.1, true)]);
    assert_volume_weighted_rate_vanishes::<2>(&case, noisy(&case, 0.01, 7));
    // With the base and gravity: the hydrostatic correction, and the fluid-fluid restriction.
    let case =
        variant("hydrostatic_2d.toml", &[diffusion(0.1, true), ("particles.fill.perturbation", Value::Float(0.2))]);
    assert_volume_weighted_rate_vanishes::<2>(&case, noisy(&case, 0.01, 8));
    let case = variant("hydrostatic_2d.toml", &[diffusion(1.0, false)]);
    assert_volume_weighted_rate_vanishes::<2>(&case, noisy(&case, 0.01, 9));
}

#[test]
fn the_hydrostatic_profile_is_left_alone_and_matches_the_initial_one() {
    // With the correction, the exact hydrostatic profile has rho - rho_H = 0 to round-off: no rate.
    let case = variant("hydrostatic_2d.toml", &[diffusion(0.1, true)]);
    let p = initial_particles::<f64, 2>(&case);
    let profile = case.hydrostatic_profile();
    for i in 0..p.len() {
        let exact = profile.density(p.pos[i][1]);
        assert!((p.rho[i] - exact).abs() <= 1e-12 * exact, "{} vs {exact}", p.rho[i]);
    }
    let with = Solver::<f64, 2>::new(&case, p.clone()).unwrap();
    let plain = Solver::<f64, 2>::new(&variant("hydrostatic_2d.toml", &[]), p.clone()).unwrap();
    let worst = (0..with.len()).map(|i| (with.rates.drho[i] - plain.rates.drho[i]).abs()).fold(0.0, f64::max);
    assert!(worst <= 1e-9, "the corrected term acts on the hydrostatic profile: {worst:e}");
    // Without it, the profile is diffused: at the free surface and the base the truncated support makes
    // the rate large.
    let bare = Solver::<f64, 2>::new(&variant("hydrostatic_2d.toml", &[diffusion(0.1, false)]), p).unwrap();
    let acts = (0..bare.len()).map(|i| (bare.rates.drho[i] - plain.rates.drho[i]).abs()).fold(0.0, f64::max);
    eprintln!("rate on the hydrostatic profile: corrected {worst:.3e}, uncorrected {acts:.3e} kg/m^3/s");
    assert!(acts > 1e3 * worst.max(1e-12), "uncorrected {acts:e}");
}

/// The column after `until`: its largest fluid speed, the mean |rho - rho_H| over the fluid and the mean
/// rho - rho_H of the lowest fluid layer.
fn column(extra: &[(&str, Value)], until: f64) -> (f64, f64, f64) {
    let case = variant("hydrostatic_2d.toml", extra);
    let mut s = solver::<f64, 2>(&case);
    s.advance_to(until).unwrap();
    let st = &s.state;
    assert!((0..s.len()).all(|i| st.kind[i] != FLUID || st.pos[i][1] > case.lo[1]), "a particle passed below the base");
    let profile = case.hydrostatic_profile();
    let (mut all, mut n, mut bottom, mut nb) = (0.0, 0, 0.0, 0);
    for i in (0..s.len()).filter(|&i| st.kind[i] == FLUID) {
        let d = st.rho[i] - profile.density(st.pos[i][1]);
        all += d.abs();
        n += 1;
        if st.pos[i][1] < case.lo[1] + case.dx {
            bottom += d;
            nb += 1;
        }
    }
    (max_fluid_speed(&s), all / n as f64, bottom / nb as f64)
}

#[test]
fn a_hydrostatic_column_stays_at_rest_with_the_corrected_term() {
    let t = 3.0;
    let plain = column(&[], t);
    let corrected = column(&[diffusion(0.1, true)], t);
    let uncorrected = column(&[diffusion(0.1, false)], t);
    for (name, c) in [("without the term", plain), ("corrected", corrected), ("uncorrected", uncorrected)] {
        eprintln!(
            "column at t = {t}, {name}: max speed {:.3e} m/s, mean |rho - rho_H| {:.4} kg/m^3, lowest layer rho - rho_H {:+.4}",
            c.0, c.1, c.2
        );
    }
    let case = load("hydrostatic_2d.toml");
    // The column's only motion is its acoustic settling from the discretisation error of the initial
    // state (the dynamic base's offset, docs/verification.md); tests/suite/hydrostatic.rs bounds it by 0.005 c0
    // without the term (measured 1.2e-3 c0 at t = 2). The term must keep it there.
    assert!(corrected.0 < 0.005 * case.c0, "corrected: speed {}", corrected.0);
    assert!(uncorrected.0 < 0.005 * case.c0, "uncorrected: speed {}", uncorrected.0);
    // The corrected term damps the settling's density error (measured: half of it at t = 3)...
    assert!(corrected.1 < plain.1, "corrected {} against plain {}", corrected.1, plain.1);
    // ... while the uncorrected one diffuses the hydrostatic profile itself: the lowest layer, which has
    // lighter fluid above it only, drains by several of the profile's steps per layer, rho0 g dx / c0^2 =
    // 0.2 kg/m^3 (measured -0.63 at t = 3; +0.08 corrected, +0.12 without the term).
    let step = case.rho0 * 9.81 * case.dx / (case.c0 * case.c0);
    assert!(uncorrected.2 < -step, "uncorrected: lowest layer {} (step {step})", uncorrected.2);
    assert!(corrected.2 > -0.5 * step, "corrected: lowest layer {}", corrected.2);
}

/// Density variance of the fluid about its mean.
fn variance(s: &Solver<f64, 2>) -> f64 {
    let rho: Vec<f64> = (0..s.len()).filter(|&i| s.state.kind[i] == FLUID).map(|i| s.state.rho[i]).collect();
    let mean = rho.iter().sum::<f64>() / rho.len() as f64;
    rho.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / rho.len() as f64
}

#[test]
fn a_noisy_density_field_is_smoothed_with_the_term_and_not_without() {
    let run = |extra: &[(&str, Value)]| {
        let case = box_at_rest(extra);
        let mut s = Solver::<f64, 2>::new(&case, noisy(&case, 0.01, 3)).unwrap();
        let v0 = variance(&s);
        // Sound crosses a kernel support (2h = 0.08) in 8e-3; 0.05 is six crossings, 60 steps.
        let mut late = Vec::new();
        while s.time < 0.05 {
            s.advance(s.dt).unwrap();
            if s.time > 0.04 {
                late.push(variance(&s) / v0);
            }
        }
        // The variance oscillates as density and velocity exchange energy: average the last fifth.
        late.iter().sum::<f64>() / late.len() as f64
    };
    let without = run(&[]);
    let with = run(&[diffusion(0.1, true)]);
    eprintln!("density variance after 0.05 s, relative to the start: without the term {without:.4}, with {with:.4}");
    assert!(with < 0.1, "with the term: {with}");
    assert!(without > 0.3, "without the term: {without}");
}
