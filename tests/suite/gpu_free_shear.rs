//! The free-shear-flow stages on the GPU against their CPU twins in f32: injection (the same ids in
//! the same steps), removal at the open top, buoyancy and scalar diffusion, the capacity guard, and an
//! effect switched on but zero changing nothing on the GPU either.

use crate::common::*;
use plumesph::cpu::Solver;
use plumesph::gpu::GpuContext;
use plumesph::gpu::compare::{Differences, compare, differences};
use plumesph::gpu::solver::GpuSolver;
use plumesph::init::initial_particles;
use plumesph::scene::Case;
use plumesph::step::FLUID;
use toml::Value;

/// The default adapter, or None after saying that the test did not run.
fn gpu() -> Option<GpuContext> {
    GpuContext::new(None).map_err(|e| eprintln!("GPU TEST DID NOT RUN: {e:#}")).ok()
}

/// The bounds of the Taylor-Green and hydrostatic comparisons (tests/suite/gpu_run.rs): f32 round-off in
/// different summation orders, grown through a few hundred steps, with 10x to spare; a wrong term or
/// a particle injected, removed or labelled differently shows up far above them (or as a count).
fn assert_close(name: &str, d: &Differences) {
    eprintln!("{name}: {d:?}");
    assert_eq!(d.particles.0, d.particles.1, "{name}: particle count");
    assert_eq!(d.unmatched, 0, "{name}: ids on one side only");
    assert_eq!(d.injected.0, d.injected.1, "{name}: injected");
    assert_eq!(d.removed.0, d.removed.1, "{name}: removed");
    assert_eq!(d.entered.0, d.entered.1, "{name}: entered through the outlet");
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
    // The shipped quick plume has the round plume's self-similar nu_T ~ (z + z_v)^(2/3): the
    // shader's pow branch of the eddy factor against the CPU's powf.
    let Some(g) = gpu() else { return };
    let case = load("plume_3d_quick.toml");
    assert_eq!(case.effects.eddy_profile.map(|p| p.exponent), Some(2.0 / 3.0));
    let d = compare::<3>(&g, &case, 40).unwrap();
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
    // Without its outlet, whose margin of slots (one buffer's worth) would last the whole test.
    let path = case_path("jet_2d_quick.toml");
    let text = plumesph::scene::remove_key(&std::fs::read_to_string(&path).unwrap(), "effects.outlet").unwrap();
    let case = Case::from_text(&path, &text).unwrap();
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
    // The buoyancy stage adds exact zeros; what is left is the GPU's f32 arithmetic against the
    // CPU's: the GPU-vs-CPU bounds hold, and the buoyancy stays exactly 0.
    assert_close("jet with zero buoyancy", &differences::<2>(&plain, &b, &a, 200));
    assert!(b.field("buoyancy").unwrap().data.iter().all(|&x| x == 0.0));
    assert!(a.field("buoyancy").is_none());
}

/// A shipped scene with the sponge of session 6's plume (thickness 0.25, rate 10) under its top
/// instead of its outlet.
fn with_sponge(name: &str) -> Case {
    let path = case_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    let text = plumesph::scene::remove_key(&text, "effects.outlet").unwrap();
    let text = plumesph::scene::override_key(&text, "effects.sponge.thickness", Value::Float(0.25)).unwrap();
    let text = plumesph::scene::override_key(&text, "effects.sponge.rate", Value::Float(10.0)).unwrap();
    Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn sponge_and_height_dependent_eddy_viscosity_match_cpu_f32() {
    let Some(g) = gpu() else { return };
    // The quick plume has a self-similar nu_T(z); here a sponge replaces its outlet. The fluid starts
    // rising at w = 0.1 with b = 0.3 everywhere, so the sponge has vertical motion and buoyancy to
    // damp from the first step, and the viscous and diffusive terms carry nu_T(z) everywhere.
    let case = with_sponge("plume_2d_quick.toml");
    assert!(case.effects.sponge.is_some() && case.effects.eddy_profile.is_some());
    let record = plumesph::step::Scalars::of(&case);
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

#[test]
fn outlet_matches_cpu_f32_with_flow_out_and_in() {
    // The quick jet with an outlet, started with a shear w = 0.2 sin kx across the box: fluid leaves
    // through the outlet on one half and ambient enters on the other within the first steps, so the
    // transfers, the replacements' ids and slots and the buffer's velocity are all compared.
    let Some(g) = gpu() else { return };
    // The seed's scheme (artificial viscosity): the re-entry this test needs happens in its flow; with
    // the shipped jet's density diffusion every crossing of these 250 steps makes its replacement.
    let case = variant("sweeps/jet_2d_quick_seed.toml", &[("effects.outlet.layers", Value::Integer(4))]);
    let k = 2.0 * std::f32::consts::PI / (case.hi[0] - case.lo[0]) as f32;
    let mut p = initial_particles::<f32, 2>(&case);
    let (ns, c) = (p.scalar_count, plumesph::step::Scalars::of(&case).tracer.unwrap());
    for i in 0..p.len() {
        if p.kind[i] == FLUID || p.kind[i] == plumesph::step::OUTLET {
            p.vel[i] = [0.0, 0.2 * (k * p.pos[i][0]).sin()];
            // Tracer 1 in the box: the outlet's upwinding (ambient tracer 0 where it passes fluid
            // down) would show as a difference of 1 if the GPU did it otherwise.
            p.scalars[i * ns + c] = 1.0;
        }
    }
    let (cpu, gpu) = run_both(&g, &case, p, 300);
    assert!(cpu.entered > 20 && cpu.removed > 20, "flow through the outlet: {} in, {} out", cpu.entered, cpu.removed);
    let d = differences::<2>(&case, &gpu.snapshot().unwrap(), &cpu.snapshot(), 300);
    eprintln!("{d:?}");
    assert_eq!((d.particles.0, d.unmatched), (d.particles.1, 0), "the same particles, by id");
    assert_eq!(
        (d.injected, d.removed, d.entered),
        ((d.injected.1, d.injected.1), (d.removed.1, d.removed.1), (d.entered.1, d.entered.1))
    );
    // Looser than the closed scenes' bounds (assert_close): a particle within f32 round-off of the
    // buffer's bottom can cross it one step apart on the two backends and take the buffer's velocity
    // and density one step early or late, a difference of about |a| dt (measured: 3.6e-4 of the
    // speed, 5.7e-4 dx, 4.7e-5 rho0, tracer 2.1e-5 after 300 steps). The bounds are 5-10 times that;
    // a buffer sampled at another point, moved sideways or not upwinded differs by 1e-2 or more.
    assert!(d.position < 3e-3 && d.velocity < 3e-3 && d.density < 3e-4, "{d:?}");
    assert!(d.scalars.iter().all(|(_, x)| *x < 3e-4), "{d:?}");
    let gpu_mass = gpu.injected_mass() + gpu.entered_mass() - gpu.removed_mass();
    let cpu_mass = cpu.injected_mass + cpu.entered_mass - cpu.removed_mass;
    // The GPU's integer tallies round each particle's mass to 2^-21 of the largest initial mass.
    let events = (gpu.injected() + gpu.entered() + gpu.removed()) as f64;
    let largest = cpu.state.mass.iter().fold(0.0f32, |m, &x| m.max(x)) as f64;
    assert!(
        (gpu_mass - cpu_mass).abs() <= events * largest * 2f64.powi(-21) + 1e-6 * largest,
        "net mass through the boundaries: GPU {gpu_mass}, CPU {cpu_mass}"
    );
}

#[test]
fn outlet_leaves_out_the_replacements_the_cpu_leaves_out() {
    // The swinging shear of tests/suite/free_shear.rs (w = 0.2 sin kx, reversed every 0.1) on the CPU to its
    // third reversal, then both backends from that state: within a few steps fluid that re-enters the
    // box finds its earlier replacement still in the buffer (in f64 at t = 0.301), so a crossing makes
    // no replacement, and the GPU must leave out the same one.
    let Some(g) = gpu() else { return };
    // The seed's scheme (artificial viscosity): the re-entry this test needs happens in its flow; with
    // the shipped jet's density diffusion every crossing of these 250 steps makes its replacement.
    let case = variant("sweeps/jet_2d_quick_seed.toml", &[("effects.outlet.layers", Value::Integer(4))]);
    let k = 2.0 * std::f32::consts::PI / (case.hi[0] - case.lo[0]) as f32;
    let mut p = initial_particles::<f32, 2>(&case);
    for i in 0..p.len() {
        if p.kind[i] == FLUID || p.kind[i] == plumesph::step::OUTLET {
            p.vel[i] = [0.0, 0.2 * (k * p.pos[i][0]).sin()];
        }
    }
    let mut cpu = Solver::<f32, 2>::new(&case, p).unwrap();
    let reverse = |s: &mut Solver<f32, 2>| {
        for i in (0..s.len()).filter(|&i| s.state.kind[i] == FLUID) {
            s.state.vel[i] = s.state.vel[i].map(|c| -c);
        }
    };
    for flip in [0.1, 0.2, 0.3] {
        while (cpu.time as f64) < flip {
            let dt = cpu.dt;
            cpu.advance(dt).unwrap();
        }
        reverse(&mut cpu);
    }
    let mut gpu = GpuSolver::<2>::from_cpu(&g, &cpu).unwrap();
    let (mut crossings, entered0) = (0, cpu.entered);
    for _ in 0..250 {
        let buffer: std::collections::HashSet<u64> =
            (0..cpu.len()).filter(|&i| cpu.state.kind[i] == plumesph::step::OUTLET).map(|i| cpu.state.id[i]).collect();
        let dt = cpu.dt;
        cpu.advance(dt).unwrap();
        gpu.advance(dt).unwrap().unwrap();
        crossings +=
            (0..cpu.len()).filter(|&i| cpu.state.kind[i] == FLUID && buffer.contains(&cpu.state.id[i])).count();
    }
    let made = (cpu.entered - entered0) as usize;
    eprintln!("{crossings} crossings, {made} replacements");
    assert!(made > 20 && crossings > made, "{crossings} crossings, {made} replacements: none left out");
    let d = differences::<2>(&case, &gpu.snapshot().unwrap(), &cpu.snapshot(), 250);
    eprintln!("{d:?}");
    assert_eq!((d.particles.0, d.unmatched), (d.particles.1, 0), "the same particles, by id");
    assert_eq!(d.entered.0, d.entered.1, "entered through the outlet");
    // The bounds of outlet_matches_cpu_f32_with_flow_out_and_in, for the same reason.
    assert!(d.position < 3e-3 && d.velocity < 3e-3 && d.density < 3e-4, "{d:?}");
}
