//! Whole runs on the GPU against the f32 CPU solver, through `plumesph compare`'s library function:
//! 200 steps of the Taylor-Green vortex (without shifting, which the GPU path lacks yet) and of the
//! hydrostatic column.

use crate::common::snapshots;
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
fn hydrostatic_column_with_density_diffusion_200_steps_matches_cpu_f32() {
    let Some(g) = gpu() else { return };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
    let mut t = toml::Table::new();
    t.insert("delta".into(), toml::Value::Float(0.1));
    let text = plumesph::scene::override_key(
        &std::fs::read_to_string(&path).unwrap(),
        "effects.density_diffusion",
        toml::Value::Table(t),
    )
    .unwrap();
    let col = compare::<2>(&g, &Case::from_text(&path, &text).unwrap(), 200).unwrap();
    eprintln!("hydrostatic with density diffusion: {col:?}");
    // The bounds of the plain column above: the term is in both twins or the density departs at once.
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
    // The CPU test's bound (tests/suite/taylor_green.rs, docs/verification.md): the same physics in f32.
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
    // The run plan (`check --plan`) lists the same buffers.
    let planned =
        plumesph::step::resources::bytes_per_particle(&plumesph::step::resources::gpu_arrays(&case), 4) as u64;
    assert_eq!(n * planned + cells * 12, floor, "the plan's GPU buffers");
    let bytes = gpu.buffer_bytes();
    eprintln!("{n} particles, {cells} cells: {bytes} bytes ({:.1} per particle)", bytes as f64 / n as f64);
    assert!(bytes >= floor && bytes < floor + n + cells + 8192, "{bytes} bytes, expected just above {floor}");
}

#[test]
fn gpu_restart_reproduces_the_uninterrupted_gpu_run() {
    let Some(g) = gpu() else { return };
    let g = std::sync::Arc::new(g);
    // The column, and the jet, whose restart also carries the injection counters and ids.
    check_gpu_restart(&g, "hydrostatic_2d.toml", 0.03, 0.01);
    check_gpu_restart(&g, "jet_2d_quick.toml", 0.04, 0.02);
}

fn check_gpu_restart(g: &std::sync::Arc<GpuContext>, name: &str, end: f64, interval: f64) {
    use plumesph::output::snapshot::read_snapshot;
    use plumesph::run::{RunOptions, run};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (key, value) in [("time.end", end), ("time.snapshot_interval", interval)] {
        text = plumesph::scene::override_key(&text, key, toml::Value::Float(value)).unwrap();
    }
    let case = Case::from_text(&path, &text).unwrap();
    let dir = |tag: &str| {
        let d = std::env::temp_dir().join(format!("plumesph-gpu-restart-{tag}-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    };
    let (full_dir, cont_dir) = (dir("full"), dir("cont"));
    let mut opts = RunOptions::new(&full_dir);
    opts.gpu = Some(g.clone());
    let full = run(&case, &opts).unwrap();
    let snaps = snapshots(&full_dir);
    let mut opts = RunOptions::new(&cont_dir);
    opts.gpu = Some(g.clone());
    opts.restart = Some(snaps[1].clone());
    let cont = run(&case, &opts).unwrap();
    let (a, b) = (
        read_snapshot(full.last_snapshot.as_ref().unwrap()).unwrap(),
        read_snapshot(cont.last_snapshot.as_ref().unwrap()).unwrap(),
    );
    assert_eq!(a.step, b.step);
    // Per-particle sums run in a fixed order, the max reductions are order-free, and the sort is
    // stable whatever order the device's atomics run in; a snapshot holds the f32 state exactly, so a
    // restart continues bit for bit.
    assert!(a == b, "{name}: the restarted GPU run differs from the uninterrupted one");
    let _ = std::fs::remove_dir_all(full_dir);
    let _ = std::fs::remove_dir_all(cont_dir);
}

/// The GPU chooses each step's dt on the device and the host runs several steps ahead
/// (`advance_towards`); the same steps taken one at a time, each waited for with the host's dt
/// (`advance`), must give the same bits: the device's time step, its shifting speed and the ring of
/// read-backs change when the host learns of a step, not what the step computes. Landing on a target
/// time (the last steps taken one at a time by both) must end at the same time.
fn ahead_matches_step_by_step<const D: usize>(g: &GpuContext, name: &str, steps: u64) {
    use plumesph::gpu::solver::GpuSolver;
    use plumesph::step::{Stepper, step_towards};
    let case = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name)).unwrap();
    let start = |g| GpuSolver::<D>::new(g, &case, plumesph::init::initial_particles(&case), case.t_end).unwrap();
    let (mut ahead, mut waited) = (start(g), start(g));
    let mut heard = 0;
    ahead.advance_towards(f64::MAX, f64::MAX, steps, &mut |_| heard += 1).unwrap().unwrap();
    assert_eq!((ahead.step, heard), (steps, steps), "{name}: every step is taken and heard of");
    // Far enough that the run is ahead of the host for most of the way, landing on it at the end.
    let target = ahead.time + 5.5 * ahead.dt;
    ahead.advance_towards(target, target, u64::MAX, &mut |_| {}).unwrap().unwrap();
    for _ in 0..steps {
        let dt = waited.dt;
        waited.advance(dt).unwrap().unwrap();
    }
    while plumesph::step::advance::before(waited.time, target) {
        let dt = step_towards(waited.time, waited.dt, target, target);
        waited.advance(dt).unwrap().unwrap();
    }
    assert_eq!((ahead.step, ahead.time), (waited.step, waited.time), "{name}: steps and time");
    assert_eq!(ahead.time, target, "{name}: lands on the target");
    let (a, w) = (ahead.snapshot().unwrap(), waited.snapshot().unwrap());
    assert!(!a.kind.is_empty() && a == w, "{name}: the run ahead differs from the one waited for");
    assert_eq!(
        (ahead.injected(), ahead.removed(), ahead.next_id()),
        (waited.injected(), waited.removed(), waited.next_id())
    );
}

#[test]
fn the_gpu_running_ahead_of_the_host_gives_the_bits_of_steps_waited_for() {
    let Some(g) = gpu() else { return };
    // A source, an outlet, buoyancy and a tracer; periodic shifting; a fixed-free 3-D source.
    ahead_matches_step_by_step::<2>(&g, "plume_2d_quick.toml", 30);
    ahead_matches_step_by_step::<2>(&g, "taylor_green_2d.toml", 30);
    ahead_matches_step_by_step::<3>(&g, "jet_3d_quick.toml", 6);
}

#[test]
fn a_scene_beyond_the_adapter_limits_is_refused_with_the_limit_named() {
    if gpu().is_none() {
        return;
    }
    use plumesph::gpu::solver::GpuSolver;
    let case = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml")).unwrap();
    let cpu = plumesph::cpu::Solver::<f32, 2>::new(&case, plumesph::init::initial_particles(&case)).unwrap();
    let refusal = |adjust: fn(wgpu::Limits) -> wgpu::Limits| -> String {
        let g = GpuContext::with_limits(None, adjust).unwrap();
        format!("{:#}", GpuSolver::<2>::from_cpu(&g, &cpu).err().expect("the scene must be refused"))
    };
    // The rates pass binds 7 storage buffers (positions, predictions, p/rho^2, kinds, cell starts,
    // rates, shifting gradients).
    let few_buffers = refusal(|l| wgpu::Limits { max_storage_buffers_per_shader_stage: 4, ..l });
    assert!(few_buffers.contains("max_storage_buffers_per_shader_stage"), "{few_buffers}");
    // 1,060 particles need 16,960-byte vec4 arrays.
    let small_bindings = refusal(|l| wgpu::Limits { max_storage_buffer_binding_size: 8192, ..l });
    assert!(small_bindings.contains("max_storage_buffer_binding_size"), "{small_bindings}");
    assert!(small_bindings.contains("hydrostatic_2d.toml: 1060 particle slots"), "{small_bindings}");
    // A limit no check looks at: the device's own validation error comes back as an error naming the
    // scene, where wgpu's default would panic (the stages' parameter blocks are 48 bytes or more).
    let small_uniforms = refusal(|l| wgpu::Limits { max_uniform_buffer_binding_size: 16, ..l });
    assert!(small_uniforms.contains("hydrostatic_2d.toml") && small_uniforms.contains("refused"), "{small_uniforms}");

    // Particle shifting keeps five gradient vec4s per slot in one buffer: a limit that holds the vec4
    // arrays but not that buffer is refused by the same check, before any buffer is made.
    let shifted = Case::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    assert!(shifted.effects.particle_shifting.is_some());
    let cpu = plumesph::cpu::Solver::<f32, 2>::new(&shifted, plumesph::init::initial_particles(&shifted)).unwrap();
    let limit = (cpu.len() * 16 * 3) as u64;
    let g = GpuContext::with_limits(None, |l| wgpu::Limits { max_storage_buffer_binding_size: limit, ..l }).unwrap();
    let refused =
        format!("{:#}", GpuSolver::<2>::from_cpu(&g, &cpu).err().expect("the shifting buffer must be refused"));
    assert!(refused.contains("max_storage_buffer_binding_size"), "{refused}");
}
