//! The quick stress cases (src/commands/stress.rs, docs/stability.md): each on the CPU, and on the GPU where the
//! GPU path supports the scene (`plan::gpu_unsupported`) and an adapter is found. The deliberately
//! unstable scene is tested in tests/suite/blow_up.rs (it goes through `plumesph run`).

use plumesph::commands::stress::{StressBackend, backend_for, case, markdown, run_case};
use plumesph::gpu::GpuContext;
use std::path::Path;
use std::sync::{Arc, OnceLock};

/// One device for all tests, or None after saying that the GPU runs did not happen.
fn gpu() -> Option<&'static Arc<GpuContext>> {
    static GPU: OnceLock<Option<Arc<GpuContext>>> = OnceLock::new();
    GPU.get_or_init(|| match GpuContext::new(None) {
        Ok(g) => Some(Arc::new(g)),
        Err(e) => {
            eprintln!("GPU STRESS RUNS DID NOT RUN: {e:#}");
            None
        }
    })
    .as_ref()
}

fn check(name: &str) {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let out = std::env::temp_dir().join(format!("plumesph-stress-{name}-{}", std::process::id()));
    let sc = case(&cases, name, false).unwrap();
    let mut results = vec![run_case(&sc, StressBackend::Cpu, None, &out).unwrap()];
    match (backend_for(&sc.case, StressBackend::Gpu), gpu()) {
        ((StressBackend::Gpu, _), Some(g)) => results.push(run_case(&sc, StressBackend::Gpu, Some(g), &out).unwrap()),
        ((StressBackend::Gpu, _), None) => eprintln!("{name}: GPU TEST DID NOT RUN (no adapter)"),
        ((_, why), _) => eprintln!("{name}: CPU only ({})", why.unwrap_or("")),
    }
    let table = markdown(&results);
    eprintln!("{table}");
    let _ = std::fs::remove_dir_all(&out);
    for r in &results {
        assert!(r.passed(), "{name} on {}: {}\n{table}", r.backend.name(), r.failures.join("; "));
        assert_eq!(r.steps, sc.steps, "{name}: every step ran");
    }
}

#[test]
fn strong_stratification() {
    check("strong_stratification");
}

#[test]
fn fast_jet() {
    check("fast_jet");
}

#[test]
fn strong_buoyancy() {
    check("strong_buoyancy");
}

#[test]
fn disordered() {
    check("disordered");
}

#[test]
fn long_run() {
    check("long_run");
}

#[test]
fn intrusion() {
    check("intrusion");
}

#[test]
fn near_inviscid() {
    check("near_inviscid");
}

#[test]
fn plume_3d() {
    check("plume_3d");
}

#[test]
fn the_suite_picks_the_gpu_only_where_the_gpu_path_supports_the_scene() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    for name in plumesph::commands::stress::CASES {
        let sc = case(&cases, name, false).unwrap();
        let (backend, why) = backend_for(&sc.case, StressBackend::Gpu);
        let supported = plumesph::step::resources::gpu_unsupported(&sc.case).is_none();
        assert_eq!(backend == StressBackend::Gpu, supported, "{name}");
        assert_eq!(why.is_some(), !supported, "{name}");
        assert_eq!(backend_for(&sc.case, StressBackend::Cpu).0, StressBackend::Cpu);
    }
}

#[test]
fn the_filling_box_weight_and_the_density_bound_follow_from_the_scene() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let sc = case(&cases, "strong_stratification", false).unwrap();
    // rho0 N^2 (Q0 / L) H: 4 inflow columns of dx = 0.0125 at w0 = 0.1 give Q0 = 0.005 over L = 4;
    // N = 10, H = 0.8.
    assert!((sc.filling_pressure_rate - 1.0 * 100.0 * 0.00125 * 0.8).abs() < 1e-12, "{}", sc.filling_pressure_rate);
    assert!(sc.density_bound_at(10.0) > sc.density_bound_at(0.0));
    // No stratification, no filling weight; never a bound above the guard's.
    for name in plumesph::commands::stress::CASES {
        let sc = case(&cases, name, false).unwrap();
        if sc.case.effects.buoyancy.as_ref().is_none_or(|b| b.stratification == 0.0) {
            assert_eq!(sc.filling_pressure_rate, 0.0, "{name}");
        }
        assert!(sc.density_bound_at(1e6) <= 0.9 * plumesph::step::MAX_DENSITY_DEVIATION, "{name}");
    }
}
