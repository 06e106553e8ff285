//! The free-shear-flow model on the CPU path: the source injects at its set rate, injected minus
//! removed is the change in particle count, the tracer is conserved, a resting stratified ambient
//! stays at rest, and no fluid passes below the base.

mod common;
use common::*;
use plumesph::cpu::{FLUID, INFLOW, Solver};
use plumesph::init::initial_particles;
use plumesph::scene::{Case, remove_key};
use toml::Value;

fn case_from(name: &str, text: String) -> Case {
    Case::from_text(&case_path(name), &text).unwrap_or_else(|e| panic!("{e}"))
}

/// The quick 2-D jet with a fixed time step (so crossing times are known exactly).
fn jet(dt: f64, overrides: &[(&str, Value)]) -> Case {
    let mut all = vec![("time.dt", Value::Float(dt))];
    all.extend(overrides.iter().cloned());
    variant("jet_2d_quick.toml", &all)
}

#[test]
fn injection_rate_is_exact_and_counts_balance() {
    let dt = 2.5e-4;
    let case = jet(dt, &[]);
    let mut s: Solver<f64, 2> = solver(&case);
    let n0 = s.len();
    let columns = s.state.kind.iter().filter(|&&k| k == INFLOW).count() / case.base_layers;
    let src = case.source.as_ref().unwrap();
    assert_eq!(columns, (src.width / case.dx).round() as usize, "lattice columns in the slot");
    let buffer = s.state.kind.iter().filter(|&&k| k == INFLOW).count();
    // The top inflow row starts dx/2 below the base top, so a column injects at t = (k + 1/2) dx/w0.
    // 1001 steps end at t = 0.25025 s: 0.25025 w0/dx = 20.02 rows, off any crossing by 0.02 dx.
    let steps = 1001;
    for _ in 0..steps {
        s.advance(dt).unwrap();
        assert_eq!(s.len() as i64 - n0 as i64, s.injected as i64 - s.removed as i64);
        assert_eq!(s.state.kind.iter().filter(|&&k| k == INFLOW).count(), buffer, "the buffer keeps its size");
    }
    let t = steps as f64 * dt;
    let rows = (t * src.velocity / case.dx - 0.5).floor() as u64 + 1;
    assert_eq!(s.injected, rows * columns as u64, "injected after t = {t}");
    // Ids stay unique.
    let mut ids = s.state.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), s.len());
}

#[test]
fn tracer_is_conserved_without_diffusion() {
    let dt = 2.5e-4;
    let case = jet(dt, &[("effects.tracer.diffusivity", Value::Float(0.0))]);
    let mut s: Solver<f64, 2> = solver(&case);
    let ns = s.scalars.count();
    let c = s.scalars.tracer.unwrap();
    for _ in 0..600 {
        s.advance(dt).unwrap();
    }
    // Each injected particle carries tracer 1; the top removes only ambient fluid this early. Without
    // diffusion nothing else changes a tracer value, so the fluid holding tracer is exactly the injected.
    assert!(s.injected > 0);
    assert!(s.state.scalars.iter().all(|&x| x == 0.0 || x == 1.0), "without diffusion the tracer stays 0 or 1");
    let marked = (0..s.len()).filter(|&i| s.state.kind[i] == FLUID && s.state.scalars[i * ns + c] == 1.0).count();
    assert_eq!(marked as u64, s.injected);
}

#[test]
fn scalar_diffusion_conserves_the_scalar_among_fluid_particles() {
    // A periodic box of fluid only, with a random tracer: the pairwise diffusion terms are antisymmetric,
    // so sum_i m_i Dc_i/Dt vanishes to round-off (against the scale sum_i m_i |Dc_i/Dt|).
    let text = std::fs::read_to_string(case_path("taylor_green_2d.toml")).unwrap();
    let text = plumesph::scene::override_key(&text, "effects.tracer.diffusivity", Value::Float(0.05)).unwrap();
    let text = plumesph::scene::override_key(&text, "particles.fill.perturbation", Value::Float(0.2)).unwrap();
    let case = case_from("taylor_green_2d.toml", text);
    let mut p = initial_particles::<f64, 2>(&case);
    let mut state = 12345u64;
    for x in p.scalars.iter_mut() {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *x = (state >> 11) as f64 / (1u64 << 53) as f64;
    }
    let s = Solver::<f64, 2>::new(&case, p).unwrap();
    let (sum, scale) = (0..s.len()).fold((0.0, 0.0), |(a, b), i| {
        let r = s.state.mass[i] * s.rates.dscalar[i];
        (a + r, b + r.abs())
    });
    assert!(scale > 0.0);
    assert!(sum.abs() <= 1e-12 * scale, "sum m Dc/Dt = {sum:e}, scale {scale:e}");
}

/// The quick stratified scene without its source: a resting, stratified ambient over the base.
fn resting_stratified(n: f64) -> Case {
    let path = case_path("stratified_plume_2d_quick.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for key in ["source", "effects.viscosity"] {
        text = remove_key(&text, key).unwrap();
    }
    text = plumesph::scene::override_key(&text, "effects.viscosity.nu", Value::Float(1e-3)).unwrap();
    text = plumesph::scene::override_key(&text, "effects.buoyancy.stratification", Value::Float(n)).unwrap();
    case_from("stratified_plume_2d_quick.toml", text)
}

#[test]
fn resting_stratified_ambient_stays_at_rest() {
    // The -w N^2 term must not create motion: with b = 0 and w = 0 the ambient is in equilibrium. The
    // only motion is the column's acoustic settling on its base, which the strong stratification must not
    // amplify: compare with the same column unstratified.
    let steps = 1500;
    let speed = |n: f64| {
        let case = resting_stratified(n);
        let mut s: Solver<f64, 2> = solver(&case);
        let mut max_speed: f64 = 0.0;
        let mut max_b: f64 = 0.0;
        for _ in 0..steps {
            s.advance(s.dt).unwrap();
            max_speed = max_speed.max(max_fluid_speed(&s));
        }
        let ns = s.scalars.count();
        for i in 0..s.len() {
            max_b = max_b.max(s.state.scalars[i * ns].abs());
        }
        (max_speed, max_b, case.c0)
    };
    let (u_strat, b_strat, c0) = speed(1.5);
    let (u_plain, _, _) = speed(0.0);
    assert!(u_strat < 2e-3 * c0, "stratified ambient moved: {u_strat:e} (c0 = {c0})");
    assert!(u_strat <= 1.1 * u_plain + 1e-12, "stratification amplified the motion: {u_strat:e} vs {u_plain:e}");
    // b = -N^2 (vertical displacement): the settling displaces particles far less than dx.
    assert!(b_strat < 1.5 * 1.5 * 0.1 * 0.0125, "buoyancy of the resting ambient grew to {b_strat:e}");
}

#[test]
fn no_fluid_passes_below_the_base() {
    let case = jet(3e-4, &[]);
    let mut s: Solver<f32, 2> = solver(&case);
    let base_top = case.lo[1] as f32;
    let mut lowest = f32::MAX;
    for _ in 0..1500 {
        s.advance(3e-4).unwrap();
        for i in 0..s.len() {
            if s.state.kind[i] == FLUID {
                lowest = lowest.min(s.state.pos[i][1]);
            }
        }
    }
    // Fluid may sit a fraction of dx into the base's kernel range but never reaches its first layer.
    assert!(lowest > base_top - 0.5 * case.dx as f32, "fluid reached {lowest} (base top {base_top})");
}
