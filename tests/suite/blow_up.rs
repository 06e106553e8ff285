//! A scene whose sound speed is far too low stops with a message naming the quantity and keeps its
//! last good snapshot.

use crate::common::*;
use plumesph::output::snapshot::read_snapshot;
use plumesph::run::{RunOptions, run};

/// The hydrostatic column starting at uniform density (profile rest) with c0 = 1 m/s, where
/// sqrt(g H) = 3.1 m/s: the column collapses and compresses far beyond weak compressibility.
/// The column falling from uniform density with c0 = 5 m/s against sqrt(g H) = 3.2 m/s: accepted (at
/// rest it would be compressed 21 %, within the guard), but the fall overshoots past 30 % (step ~240).
fn too_low_sound_speed() -> plumesph::scene::Case {
    variant(
        "hydrostatic_2d.toml",
        &[
            ("initial.profile", toml::Value::String("rest".into())),
            ("fluid.sound_speed", toml::Value::Float(5.0)),
            ("time.snapshot_interval", toml::Value::Float(0.02)),
        ],
    )
}

/// Runs the scene (on the GPU when given) and checks the message, the report and the kept snapshot.
fn stops_with_a_report_and_keeps_the_last_snapshot(gpu: Option<plumesph::gpu::GpuContext>) {
    let case = too_low_sound_speed();
    let on_gpu = gpu.is_some();
    let dir = temp_dir(if on_gpu { "blow-up-gpu" } else { "blow-up" });
    let mut opts = RunOptions::new(&dir);
    opts.gpu = gpu.map(std::sync::Arc::new);
    let err = format!("{:#}", run(&case, &opts).expect_err("the run must stop"));
    assert!(err.contains("density") && err.contains("raise the sound speed"), "message: {err}");
    let kept = err.lines().find_map(|l| l.strip_prefix("Last good snapshot: ")).expect("names the last snapshot");
    let snap = read_snapshot(std::path::Path::new(kept)).expect("the last good snapshot reads back");
    let rho = &snap.field("density").unwrap().data;
    let worst = rho
        .iter()
        .zip(&snap.kind)
        .filter(|(_, k)| **k == 0)
        .map(|(r, _)| (r / case.rho0 - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(worst <= plumesph::step::MAX_DENSITY_DEVIATION, "the kept snapshot is itself bad: {worst}");
    assert!(rho.iter().all(|r| r.is_finite()), "the kept snapshot is not finite");
    // The report file says the same, machine-readably.
    let report: toml::Table =
        toml::from_str(&std::fs::read_to_string(dir.join(plumesph::run::BLOW_UP_REPORT)).unwrap()).unwrap();
    assert_eq!(report["quantity"].as_str(), Some("density"));
    assert_eq!(report["last_good_snapshot"].as_str(), Some(kept));
    assert!(report["step"].as_integer().unwrap() > 0);
    assert!(report["step"].as_integer().unwrap() as u64 > snap.step, "the kept snapshot precedes the stop");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn too_low_sound_speed_stops_with_a_report_and_keeps_the_last_snapshot() {
    stops_with_a_report_and_keeps_the_last_snapshot(None);
}

#[test]
fn too_low_sound_speed_stops_on_the_gpu_too() {
    let g = match plumesph::gpu::GpuContext::new(None) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("GPU TEST DID NOT RUN: {e:#}");
            return;
        }
    };
    assert!(plumesph::step::resources::gpu_unsupported(&too_low_sound_speed()).is_none());
    stops_with_a_report_and_keeps_the_last_snapshot(Some(g));
}

/// The hydrostatic column with a fixed step and one fluid particle thrown at 1000 m/s: one step carries
/// it 0.2 m, out of the guard box. Without pressure and artificial viscosity nothing stops it in one
/// step (and without pressure the column starts at rest at rho0, not hydrostatic). `down`: thrown down next to the base, through the 3-layer base (0.06 m); else thrown sideways
/// from next to the left side, which the scene makes non-periodic.
fn thrown_out(down: bool) -> (plumesph::scene::Case, plumesph::cpu::Particles<f32, 2>, u64) {
    let path = case_path("hydrostatic_2d.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for key in ["effects.pressure", "effects.artificial_viscosity", "initial.profile"] {
        text = plumesph::scene::remove_key(&text, key).unwrap();
    }
    let mut text = plumesph::scene::override_key(&text, "time.dt", toml::Value::Float(2e-4)).unwrap();
    if !down {
        let closed = toml::Value::Array(vec![toml::Value::Boolean(false), toml::Value::Boolean(false)]);
        text = plumesph::scene::override_key(&text, "domain.periodic", closed).unwrap();
    }
    let case = plumesph::scene::Case::from_text(&path, &text).unwrap();
    let mut p = plumesph::init::initial_particles::<f32, 2>(&case);
    let near = |x: &[f32; 2]| if down { x[1] < 0.02 } else { x[0] < case.lo[0] as f32 + 0.02 && x[1] > 0.1 };
    let i = (0..p.len()).find(|&i| p.kind[i] == plumesph::step::FLUID && near(&p.pos[i])).unwrap();
    let axis = if down { 1 } else { 0 };
    p.vel[i][axis] = -1000.0;
    let id = p.id[i];
    (case, p, id)
}

/// The guard stops the run on both backends and names the particle, the way it left and the fix.
fn thrown_out_stops_the_run_on_both_backends(down: bool, cause: &str) {
    let (case, p, id) = thrown_out(down);
    let mut cpu = plumesph::cpu::Solver::<f32, 2>::new(&case, p.clone()).unwrap();
    let b = cpu.advance(2e-4).expect_err("the CPU guard must stop it");
    assert_eq!((b.quantity, b.particle_id), ("position", id), "{b}");
    assert!(b.detail.contains("outside the domain") && b.detail.contains(cause), "{b}");
    let Ok(g) = plumesph::gpu::GpuContext::new(None) else {
        eprintln!("GPU TEST DID NOT RUN: no adapter");
        return;
    };
    let cpu = plumesph::cpu::Solver::<f32, 2>::new(&case, p).unwrap();
    let mut gpu = plumesph::gpu::solver::GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let b = gpu.advance(2e-4).unwrap().expect_err("the GPU guard must stop it");
    assert_eq!((b.quantity, b.particle_id), ("position", id), "{b}");
    assert!(b.detail.contains("outside the domain") && b.detail.contains(cause), "{b}");
}

#[test]
fn fluid_through_the_base_stops_the_run_on_both_backends() {
    thrown_out_stops_the_run_on_both_backends(true, "it went through the base; lower the time step");
}

#[test]
fn fluid_out_of_a_side_that_is_not_periodic_names_that_side_on_both_backends() {
    thrown_out_stops_the_run_on_both_backends(false, "set domain.periodic[0] = true");
}

#[test]
fn the_gpu_density_guard_names_the_most_compressed_particle() {
    // The reduction finds only the largest deviation; the id comes from one read-back at the stop. The
    // state the GPU stopped in must hold that particle as its most compressed (or expanded) fluid one.
    let Ok(g) = plumesph::gpu::GpuContext::new(None) else {
        eprintln!("GPU TEST DID NOT RUN: no adapter");
        return;
    };
    let case = too_low_sound_speed();
    let cpu = plumesph::cpu::Solver::<f32, 2>::new(&case, plumesph::init::initial_particles(&case)).unwrap();
    let mut gpu = plumesph::gpu::solver::GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let mut steps = 0;
    let b = loop {
        let dt = gpu.dt;
        if let Err(b) = gpu.advance(dt).unwrap() {
            break b;
        }
        steps += 1;
        assert!(steps < 100_000, "the guard never stopped the collapse");
    };
    assert_eq!(b.quantity, "density", "{b}");
    let snap = gpu.snapshot().unwrap();
    let rho = &snap.field("density").unwrap().data;
    let worst = (0..snap.len())
        .filter(|&i| snap.kind[i] == plumesph::step::FLUID)
        .max_by(|&i, &j| (rho[i] / case.rho0 - 1.0).abs().total_cmp(&(rho[j] / case.rho0 - 1.0).abs()))
        .unwrap();
    assert_eq!(b.particle_id, snap.id[worst], "{b}");
    // The run's way, with the device ahead of the host: the guard's read-back of the failing step
    // arrives after later steps have run, and the stop must still be the failing step's, naming the
    // same particle with the same values.
    use plumesph::step::Stepper;
    let mut ahead = plumesph::gpu::solver::GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let mut heard = 0;
    let late = ahead
        .advance_towards(case.t_end, case.t_end, u64::MAX, &mut |_| heard += 1)
        .unwrap()
        .expect_err("the guard must stop the run ahead too");
    assert_eq!((ahead.step, heard), (gpu.step, gpu.step), "the stop is the failing step's");
    assert_eq!(ahead.time, gpu.time);
    assert_eq!((late.quantity, late.particle_id, &late.detail), (b.quantity, b.particle_id, &b.detail));
}
