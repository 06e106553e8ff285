//! Whole runs on the GPU against the f32 CPU solver, through `plumesph compare`'s library function:
//! 200 steps of the Taylor-Green vortex (without shifting, which the GPU path lacks yet) and of the
//! hydrostatic column.

use plumesph::gpu::GpuContext;
use plumesph::gpu::compare::compare;
use plumesph::scene::{Case, remove_key};
use std::path::Path;

/// The default adapter, or None after saying that the test did not run.
fn gpu() -> Option<GpuContext> {
    GpuContext::new(None).map_err(|e| eprintln!("GPU TEST DID NOT RUN: {e:#}")).ok()
}

#[test]
fn taylor_green_and_hydrostatic_200_steps_match_cpu_f32() {
    let Some(g) = gpu() else { return };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml");
    let text = remove_key(&std::fs::read_to_string(&path).unwrap(), "effects.particle_shifting").unwrap();
    let tg = compare::<2>(&g, &Case::from_text(&path, &text).unwrap(), 200).unwrap();
    eprintln!("Taylor-Green: {tg:?}");
    let hs = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml")).unwrap();
    let col = compare::<2>(&g, &hs, 200).unwrap();
    eprintln!("hydrostatic: {col:?}");
    // f32 round-off in different summation orders (about 1e-7 relative per step) grows through 200
    // steps; measured on lavapipe about 2e-5 (positions in dx, velocities in U) and 1e-6 rho0. The
    // bounds leave 10x for other adapters; an error in any stage shows up at 1e-2 or more.
    assert!(tg.position < 3e-4 && tg.velocity < 3e-4 && tg.density < 1e-5, "Taylor-Green: {tg:?}");
    // The column is at rest, so its velocity difference is judged on sqrt(g H) = 3.1 m/s.
    let column_velocity = col.velocity * col.velocity_scale / 9.81f64.sqrt();
    assert!(col.position < 3e-4 && col.density < 1e-5 && column_velocity < 3e-4, "column: {col:?}");
}

#[test]
fn shipped_taylor_green_with_shifting_matches_cpu_f32() {
    let Some(g) = gpu() else { return };
    let case = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    // 50 steps: with shifting, particle paths are so sensitive to round-off that even the CPU in f32
    // and f64 part by 0.5 dx after 150 steps (docs/verification.md); up to 50 steps the GPU and the
    // CPU agree to 1e-5 dx on lavapipe, and a wrong shifting stage departs at once.
    let d = compare::<2>(&g, &case, 50).unwrap();
    eprintln!("Taylor-Green with shifting, 50 steps: {d:?}");
    assert!(d.position < 3e-4 && d.velocity < 3e-4 && d.density < 1e-5, "{d:?}");
}

#[test]
fn run_backend_gpu_and_compare_from_the_command_line() {
    if gpu().is_none() {
        return;
    }
    let exe = env!("CARGO_BIN_EXE_plumesph");
    let out = std::env::temp_dir().join(format!("plumesph-gpu-cli-{}", std::process::id()));
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
    let run = std::process::Command::new(exe)
        .args(["run", case.to_str().unwrap(), "--backend", "gpu", "--steps", "20", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "run --backend gpu failed: {stderr}");
    assert!(stderr.contains("backend: gpu on"), "the run says which backend it took: {stderr}");
    let snap = plumesph::output::snapshot::read_snapshot(&out.join("snap_00000020.h5")).expect("a GPU snapshot");
    assert_eq!(snap.step, 20);
    assert_eq!(snap.len(), hs_particles());
    let cmp =
        std::process::Command::new(exe).args(["compare", case.to_str().unwrap(), "--steps", "5"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&cmp.stdout);
    assert!(cmp.status.success() && stdout.contains("position") && stdout.contains("density"), "compare: {stdout}");
    let _ = std::fs::remove_dir_all(out);
}

fn hs_particles() -> usize {
    Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml")).unwrap().particle_count()
}

#[test]
fn taylor_green_decay_on_the_gpu() {
    let Some(g) = gpu() else { return };
    use plumesph::cpu::Solver;
    use plumesph::gpu::solver::GpuSolver;
    use plumesph::init::{initial_particles, taylor_green_amplitude};
    let case = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    let cpu = Solver::<f32, 2>::new(&case, initial_particles::<f32, 2>(&case)).unwrap();
    let mut gpu = GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let t = 0.5;
    while gpu.time < t - 1e-12 {
        let dt = gpu.dt.min(t - gpu.time);
        gpu.advance(dt).unwrap().unwrap();
    }
    let (_, vel, _) = gpu.read_state().unwrap();
    let speed = vel.iter().map(|v| ((v[0] * v[0] + v[1] * v[1]) as f64).sqrt()).fold(0.0, f64::max);
    let exact = taylor_green_amplitude(&case, t);
    let error = (speed - exact).abs() / exact;
    eprintln!("Taylor-Green 50^2 on the GPU: max|u| error at t = 0.5 {error:.4}");
    // The CPU test's bound (tests/taylor_green.rs, docs/verification.md): the same physics in f32.
    assert!(error < 0.03, "max|u| error {error}");
}

#[test]
fn buffer_bytes_counts_the_particle_and_grid_buffers() {
    let Some(g) = gpu() else { return };
    use plumesph::cpu::grid::Grid;
    use plumesph::gpu::solver::GpuSolver;
    let case = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    assert!(case.effects.particle_shifting.is_some(), "the test counts the shifting gradients");
    let cpu = plumesph::cpu::Solver::<f32, 2>::new(&case, plumesph::init::initial_particles(&case)).unwrap();
    let gpu = GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let n = gpu.len() as u64;
    let cells = Grid::<f32, 2>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h).cell_count() as u64;
    // Per particle: pos, vel, acc, pred (vec4) and kind, id (u32); sorted copies of pos, vel, pred,
    // kind, id; cell key, order, p/rho^2; 80 bytes of shifting gradients. Per cell: count, start and
    // the scatter's next slot. On top: the scan's block sums, control partials, uniforms (a few KiB).
    let floor = n * (64 + 8 + 56 + 12 + 80) + cells * 12;
    let bytes = gpu.buffer_bytes();
    eprintln!("{n} particles, {cells} cells: {bytes} bytes ({:.1} per particle)", bytes as f64 / n as f64);
    assert!(bytes >= floor && bytes < floor + n + cells + 8192, "{bytes} bytes, expected just above {floor}");
}
