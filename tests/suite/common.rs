//! Helpers shared by the integration tests.
#![allow(dead_code)]

use plumesph::cpu::Solver;
use plumesph::init::initial_particles;
use plumesph::real::Real;
use plumesph::scene::{Case, override_key};
use plumesph::step::FLUID;
use std::path::{Path, PathBuf};

pub fn case_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)
}

pub fn load(name: &str) -> Case {
    Case::load(&case_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// A shipped scene with some keys overridden, validated like any scene.
pub fn variant(name: &str, overrides: &[(&str, toml::Value)]) -> Case {
    let path = case_path(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (key, value) in overrides {
        text = override_key(&text, key, value.clone()).unwrap();
    }
    Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"))
}

pub fn solver<T: Real, const D: usize>(case: &Case) -> Solver<T, D> {
    Solver::new(case, initial_particles::<T, D>(case)).unwrap_or_else(|b| panic!("initial state: {b:?}"))
}

pub fn max_fluid_speed<T: Real, const D: usize>(s: &Solver<T, D>) -> f64 {
    let st = &s.state;
    (0..st.len())
        .filter(|&i| st.kind[i] == FLUID)
        .map(|i| st.vel[i].iter().map(|v| v.to_f64() * v.to_f64()).sum::<f64>().sqrt())
        .fold(0.0, f64::max)
}

pub fn temp_dir(tag: &str) -> PathBuf {
    // Tests run in parallel threads of one process, and two of them may pass the same tag (the CPU
    // and the GPU restart tests both restart the F32 jet): a count per call keeps their directories
    // apart, where the process id alone let one test delete the other's directory mid-run.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("plumesph-test-{tag}-{}-{call}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The snapshot files of a run directory, in step order (a run over ranks' parts left out: each is
/// read through its snapshot).
pub fn snapshots(dir: &Path) -> Vec<PathBuf> {
    let mut snaps: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "h5"))
        // A write under way is a hidden ".name.tmp.h5" beside the snapshots: not one of them yet.
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .filter(|p| plumesph::output::snapshot::part_of(&p.file_name().unwrap().to_string_lossy()).is_none())
        .collect();
    snaps.sort();
    snaps
}
