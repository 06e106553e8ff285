//! The free-shear-flow stages on the GPU against their CPU twins in f32: injection (the same ids in
//! the same steps), removal at the open top, buoyancy and scalar diffusion, the capacity guard, and an
//! effect switched on but zero changing nothing on the GPU either.

mod common;
use common::*;
use plumesph::cpu::{FLUID, Solver};
use plumesph::gpu::GpuContext;
use plumesph::gpu::compare::{Differences, compare, differences};
use plumesph::gpu::solver::GpuSolver;
use plumesph::init::initial_particles;
use plumesph::scene::Case;
use toml::Value;

/// The default adapter, or None after saying that the test did not run.
fn gpu() -> Option<GpuContext> {
    GpuContext::new(None).map_err(|e| eprintln!("GPU TEST DID NOT RUN: {e:#}")).ok()
}

/// The bounds of the Taylor-Green and hydrostatic comparisons (tests/gpu_run.rs): f32 round-off in
/// different summation orders, grown through a few hundred steps, with 10x to spare; a wrong term or
/// a particle injected, removed or labelled differently shows up far above them (or as a count).
fn assert_close(name: &str, d: &Differences) {
    eprintln!("{name}: {d:?}");
    assert_eq!(d.particles.0, d.particles.1, "{name}: particle count");
    assert_eq!(d.unmatched, 0, "{name}: ids on one side only");
    assert_eq!(d.injected.0, d.injected.1, "{name}: injected");
    assert_eq!(d.removed.0, d.removed.1, "{name}: removed");
    assert!(d.position < 3e-4 && d.velocity < 3e-4 && d.density < 1e-5, "{name}: {d:?}");
    // Scalars move with the particles and diffuse slowly: the same round-off, on their own scale.
    for (scalar, diff) in &d.scalars {
        assert!(*diff < 1e-5, "{name}: {scalar} differs by {diff}");
    }
}

/// CPU and GPU solvers from the same particles, advanced `steps` steps with the CPU's time step.
fn run_both<'g>(
    g: &'g GpuContext,
    case: &Case,
    particles: plumesph::cpu::Particles<f32, 2>,
    steps: usize,
) -> (Solver<f32, 2>, GpuSolver<'g, 2>) {
    let mut cpu = Solver::<f32, 2>::new(case, particles).unwrap();
    let mut gpu = GpuSolver::<2>::from_cpu(g, &cpu).unwrap();
    for _ in 0..steps {
        let dt = cpu.dt;
        cpu.advance(dt).unwrap();
        gpu.advance(dt).unwrap().unwrap();
    }
    (cpu, gpu)
}

#[test]
fn jet_and_stratified_plume_match_cpu_f32() {
    let Some(g) = gpu() else { return };
    let jet = compare::<2>(&g, &load("jet_2d_quick.toml"), 200).unwrap();
    assert!(jet.injected.1 > 0, "the jet injected nothing in 200 steps");
    assert_close("jet_2d_quick", &jet);
    let strat = compare::<2>(&g, &load("stratified_plume_2d_quick.toml"), 200).unwrap();
    assert_eq!(strat.scalars.len(), 2, "buoyancy and tracer");
    assert_close("stratified_plume_2d_quick", &strat);
}

#[test]
fn plume_3d_matches_cpu_f32() {
    let Some(g) = gpu() else { return };
    let d = compare::<3>(&g, &load("plume_3d_quick.toml"), 40).unwrap();
    assert!(d.injected.1 > 0);
    assert_close("plume_3d_quick", &d);
}

#[test]
fn removal_at_the_open_top_matches_cpu_f32() {
    let Some(g) = gpu() else { return };
    let case = load("jet_2d_quick.toml");
    let mut particles = initial_particles::<f32, 2>(&case);
    // Lift the two top rows of fluid above the open top: both backends must remove exactly these at
    // the first step, and then go on injecting into the freed slots alike.
    let top = case.hi[1] as f32;
    let dx = case.dx as f32;
    let mut lifted = 0;
    for i in 0..particles.len() {
        if particles.kind[i] == FLUID && particles.pos[i][1] > top - 2.0 * dx {
            particles.pos[i][1] += 2.0 * dx;
            lifted += 1;
        }
    }
    let steps = 100;
    let (cpu, gpu) = run_both(&g, &case, particles, steps);
    assert_eq!(cpu.removed, lifted, "the CPU removed the lifted rows");
    assert_eq!(gpu.len(), cpu.len());
    assert_close("jet with lifted rows", &differences::<2>(&case, &gpu.snapshot().unwrap(), &cpu.snapshot(), steps));
}

#[test]
fn gpu_stops_when_the_particles_outgrow_its_slots() {
    let Some(g) = gpu() else { return };
    let case = load("jet_2d_quick.toml");
    let cpu: Solver<f32, 2> = solver(&case);
    // Slots for 0.02 s of injection (3 rows of the slot's 4 columns); by t = 0.2 it needs 16 rows.
    let mut gpu = GpuSolver::<2>::from_cpu_until(&g, &cpu, 0.02).unwrap();
    assert_eq!(gpu.slots() - gpu.len(), 4 * 3);
    let mut stopped = None;
    while gpu.time < 0.2 {
        let dt = gpu.dt;
        if let Err(b) = gpu.advance(dt).unwrap() {
            stopped = Some(b);
            break;
        }
    }
    let b = stopped.expect("the run went past its capacity without stopping");
    assert_eq!(b.quantity, "count");
    assert!(b.detail.contains("capacity") && b.detail.contains(&gpu.slots().to_string()), "{b}");
    // It stopped at the first step that lacked a slot: before it, every injection had one.
    assert!(gpu.injected() <= 12 && gpu.time < 0.06, "stopped late: t = {}, {} injected", gpu.time, gpu.injected());
}

#[test]
fn buoyancy_switched_on_but_zero_changes_nothing_on_the_gpu() {
    let Some(g) = gpu() else { return };
    let dt = 3e-4;
    let plain = variant("jet_2d_quick.toml", &[("time.dt", Value::Float(dt))]);
    let mut table = toml::Table::new();
    table.insert("stratification".into(), Value::Float(0.0));
    let with =
        variant("jet_2d_quick.toml", &[("time.dt", Value::Float(dt)), ("effects.buoyancy", Value::Table(table))]);
    let run = |case: &Case| {
        let cpu: Solver<f32, 2> = solver(case);
        let mut gpu = GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
        for _ in 0..200 {
            gpu.advance(dt).unwrap().unwrap();
        }
        gpu.snapshot().unwrap()
    };
    let (a, b) = (run(&plain), run(&with));
    // The buoyancy stage adds exact zeros; what is left is the summation order of the GPU's
    // (unstable within a cell) sort: the GPU-vs-CPU bounds hold, and the buoyancy stays exactly 0.
    assert_close("jet with zero buoyancy", &differences::<2>(&plain, &b, &a, 200));
    assert!(b.field("buoyancy").unwrap().data.iter().all(|&x| x == 0.0));
    assert!(a.field("buoyancy").is_none());
}

#[test]
fn sponge_and_height_dependent_eddy_viscosity_match_cpu_f32() {
    let Some(g) = gpu() else { return };
    // The quick plume has both (a self-similar nu_T(z) and a sponge under the top). The fluid starts
    // rising at w = 0.1 with b = 0.3 everywhere, so the sponge has vertical motion and buoyancy to
    // damp from the first step, and the viscous and diffusive terms carry nu_T(z) everywhere.
    let case = load("plume_2d_quick.toml");
    assert!(case.effects.sponge.is_some() && case.effects.eddy_profile.is_some());
    let record = plumesph::cpu::Scalars::of(&case);
    let (b, ns) = (record.buoyancy.unwrap(), record.count());
    let mut particles = initial_particles::<f32, 2>(&case);
    for i in 0..particles.len() {
        if particles.kind[i] == FLUID {
            particles.vel[i] = [0.0, 0.1];
            particles.scalars[i * ns + b] = 0.3;
        }
    }
    let steps = 100;
    let (cpu, gpu) = run_both(&g, &case, particles, steps);
    let snap = gpu.snapshot().unwrap();
    assert_close("plume with a sponge and nu_T(z)", &differences::<2>(&case, &snap, &cpu.snapshot(), steps));
    // The sponge acted on the GPU: in its top half the fluid rises slower than below the layer (without
    // it the flow stays uniform, ratio 1; with it 0.89 after these 0.06 s: the pressure of the column
    // below, pushing up, resists the damping that s = 2.5-10 /s alone would give).
    let (pos, vel, kind) = (&snap.field("position").unwrap().data, &snap.field("velocity").unwrap().data, &snap.kind);
    let (top, d) = (case.hi[1], case.effects.sponge.as_ref().unwrap().thickness);
    let mean_w = |lo: f64, hi: f64| {
        let w: Vec<f64> = (0..kind.len())
            .filter(|&i| kind[i] == FLUID && (lo..hi).contains(&(pos[2 * i + 1] as f64)))
            .map(|i| vel[2 * i + 1] as f64)
            .collect();
        w.iter().sum::<f64>() / w.len() as f64
    };
    let (below, inside) = (mean_w(0.5, top - d), mean_w(top - d / 2.0, top));
    assert!(inside < 0.95 * below, "w in the sponge's top half {inside} against {below} below it");
}
