//! With periodic sides and no forcing, total momentum is conserved to round-off (pair forces are
//! antisymmetric) and mass exactly (particles carry fixed masses). Results do not depend on the thread
//! count. Shifting is left out: its Taylor correction of velocity is not momentum-conserving.

use crate::common::*;
use plumesph::cpu::Solver;
use plumesph::init::initial_particles;
use plumesph::scene::{Case, override_key, remove_key};

fn disordered_periodic_case() -> Case {
    let path = case_path("taylor_green_2d.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text = remove_key(&text, "effects.particle_shifting").unwrap();
    text = override_key(&text, "particles.spacing", toml::Value::Float(1.0 / 32.0)).unwrap();
    text = override_key(&text, "particles.fill.perturbation", toml::Value::Float(0.2)).unwrap();
    let mut av = toml::Table::new();
    av.insert("alpha".into(), toml::Value::Float(0.1));
    av.insert("beta".into(), toml::Value::Float(1.0));
    text = override_key(&text, "effects.artificial_viscosity", toml::Value::Table(av)).unwrap();
    Case::from_text(&path, &text).unwrap()
}

fn momentum(s: &Solver<f64, 2>) -> ([f64; 2], f64) {
    let st = &s.state;
    let mut p = [0.0; 2];
    let mut scale = 0.0;
    for i in 0..st.len() {
        for k in 0..2 {
            p[k] += st.mass[i] * st.vel[i][k];
            scale += st.mass[i] * st.vel[i][k].abs();
        }
    }
    (p, scale)
}

#[test]
fn momentum_to_round_off_and_mass_exactly() {
    momentum_and_mass_of(&disordered_periodic_case());
}

/// The kernel gradient correction's pair force uses (L_i + L_j)/2, which keeps it antisymmetric: the
/// momentum stays to round-off, though each particle's L differs on the disordered lattice.
#[test]
fn momentum_to_round_off_with_the_kernel_gradient_correction() {
    let plain = disordered_periodic_case();
    let text =
        override_key(&plain.text, "effects.gradient_correction", toml::Value::Table(toml::Table::new())).unwrap();
    let corrected = Case::from_text(&plain.path, &text).unwrap();
    assert!(corrected.effects.gradient_correction.is_some_and(|g| g.continuity));
    // The correction changes the accelerations (by several per cent on this lattice), so the bound below
    // tests a pass that applies it.
    let (a, b) = (solver::<f64, 2>(&plain), solver::<f64, 2>(&corrected));
    let scale = a.rates.acc.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    let change =
        a.rates.acc.iter().flatten().zip(b.rates.acc.iter().flatten()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(change > 0.01 * scale, "the correction changed the accelerations by {change:.2e} of {scale:.2e}");
    momentum_and_mass_of(&corrected);
}

fn momentum_and_mass_of(case: &Case) {
    let case = case.clone();
    let mut s = solver::<f64, 2>(&case);
    let (p0, scale) = momentum(&s);
    let mass0: f64 = s.state.mass.iter().sum();
    let mut ids0 = s.state.id.clone();
    ids0.sort();
    for _ in 0..200 {
        s.advance(s.dt).unwrap();
    }
    let (p1, _) = momentum(&s);
    for k in 0..2 {
        // 200 steps of sums of ~20 terms per particle: round-off of order 1e-13 of the momentum scale.
        assert!((p1[k] - p0[k]).abs() < 1e-12 * scale, "momentum[{k}] changed by {}", p1[k] - p0[k]);
    }
    let mut ids1 = s.state.id.clone();
    ids1.sort();
    assert_eq!(ids0, ids1, "particles were lost or duplicated");
    let mut masses: Vec<(u64, f64)> = s.state.id.iter().cloned().zip(s.state.mass.iter().cloned()).collect();
    masses.sort_by_key(|m| m.0);
    let mass1: f64 = masses.iter().map(|m| m.1).sum();
    let mut masses0: Vec<(u64, f64)> =
        initial_particles::<f64, 2>(&case).id.into_iter().zip(initial_particles::<f64, 2>(&case).mass).collect();
    masses0.sort_by_key(|m| m.0);
    assert_eq!(masses, masses0, "particle masses changed");
    assert!((mass1 - mass0).abs() <= 1e-12 * mass0);
}

#[test]
fn bit_identical_for_any_thread_count() {
    // 6400 particles: the rates pass's chunks (at least 2048 particles each) are several, and each
    // particle's sums over them are added in chunk order whatever the thread count (src/cpu/rates.rs).
    let case = variant("taylor_green_2d.toml", &[("particles.spacing", toml::Value::Float(1.0 / 80.0))]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut s = solver::<f64, 2>(&case);
            for _ in 0..50 {
                s.advance(s.dt).unwrap();
            }
            s.snapshot()
        })
    };
    let one = run(1);
    let three = run(3);
    assert!(one == three, "results differ between 1 and 3 threads");
}
