//! `plumesph bench`: particle-steps per second of the CPU path (f64, f32) and the GPU path on the same
//! periodic scenes at chosen sizes, with the memory each holds per particle. The scenes are those of
//! benches/throughput.rs (which builds them from here): the 2-D Taylor-Green flow and a 3-D perturbed
//! fluid at rest, pressure, artificial viscosity and viscosity, Wendland C2, h/dx = 1.3.

use crate::cpu::Solver;
use crate::gpu::GpuContext;
use crate::gpu::solver::GpuSolver;
use crate::init::initial_particles;
use crate::real::Real;
use crate::run::Precision;
use crate::scene::Case;
use crate::step::StageClock;
use crate::step::Stepper;
use anyhow::{Context, Result, ensure};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// Untimed steps before timing: the first GPU dispatches compile the shaders, and the first CPU steps
/// fault in the scratch buffers.
const WARMUP_STEPS: usize = 2;

/// Fewer particles per side than this leave a periodic box too small to be a throughput scene.
const MIN_PER_SIDE: usize = 8;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchBackend {
    Cpu,
    Gpu,
    Both,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchPrecision {
    F64,
    F32,
    Both,
}

#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Particle counts asked for; each is rounded to n^d.
    pub sizes: Vec<usize>,
    pub dims: Vec<usize>,
    /// CPU precisions to measure (empty: no CPU rows).
    pub cpu: Vec<Precision>,
    pub gpu: bool,
    pub adapter: Option<String>,
    /// Timed steps: at least this many, and as many more as `min_seconds` takes.
    pub steps: usize,
    pub min_seconds: f64,
    /// Also time each stage over `steps` further steps (`--stages`), after the timed ones.
    pub stages: bool,
}

impl BenchOptions {
    pub fn new(backend: BenchBackend, precision: BenchPrecision) -> Self {
        let cpu = match (backend, precision) {
            (BenchBackend::Gpu, _) => vec![],
            (_, BenchPrecision::F64) => vec![Precision::F64],
            (_, BenchPrecision::F32) => vec![Precision::F32],
            (_, BenchPrecision::Both) => vec![Precision::F64, Precision::F32],
        };
        BenchOptions {
            sizes: vec![10_000, 100_000, 1_000_000],
            dims: vec![2, 3],
            cpu,
            gpu: backend != BenchBackend::Cpu,
            adapter: None,
            steps: 5,
            min_seconds: 1.0,
            stages: false,
        }
    }
}

/// One measured (scene, backend) pair.
#[derive(Clone, Debug)]
pub struct Row {
    pub dimension: usize,
    pub particles: usize,
    /// "cpu f64", "cpu f32" or "gpu f32 <adapter name>".
    pub backend: String,
    /// Median wall time of the timed steps.
    pub median_seconds: f64,
    pub timed_steps: usize,
    pub bytes_per_particle: f64,
    /// Throughput of this GPU row over the CPU f32 row of the same scene (above 1: the GPU is faster).
    pub gpu_over_cpu_f32: Option<f64>,
    /// Mean seconds per step of each stage, over the profiled steps (`--stages`; empty without).
    pub stages: Vec<(&'static str, f64)>,
    /// How the stages were timed (`StageClock::method`).
    pub stage_timing: &'static str,
}

impl Row {
    pub fn m_particle_steps_per_second(&self) -> f64 {
        self.particles as f64 / self.median_seconds / 1e6
    }

    fn cells(&self) -> [String; 8] {
        [
            format!("{}-D", self.dimension),
            self.particles.to_string(),
            self.backend.clone(),
            format!("{:.3}", 1e3 * self.median_seconds),
            format!("{:.3}", self.m_particle_steps_per_second()),
            format!("{:.1}", self.bytes_per_particle),
            self.gpu_over_cpu_f32.map_or(String::new(), |r| crate::output::significant(r, 3)),
            self.timed_steps.to_string(),
        ]
    }
}

const COLUMNS: [&str; 8] = [
    "dimension",
    "particles",
    "backend",
    "median ms/step",
    "M particle-steps/s",
    "bytes/particle",
    "GPU/CPU f32",
    "timed steps",
];

/// "10k", "100k", "1m", "1.5M" or a plain count.
pub fn parse_size(text: &str) -> Result<usize, String> {
    let t = text.trim().to_lowercase();
    let (number, scale) = match t.strip_suffix('k') {
        Some(n) => (n, 1e3),
        None => t.strip_suffix('m').map_or((t.as_str(), 1.0), |n| (n, 1e6)),
    };
    match number.parse::<f64>() {
        Ok(v) if v.is_finite() && v * scale >= 1.0 => Ok((v * scale).round() as usize),
        _ => Err(format!("`{text}` is not a particle count (e.g. 10k, 100k, 1m or 5000)")),
    }
}

pub fn parse_dimension(text: &str) -> Result<usize, String> {
    match text.trim() {
        "2" => Ok(2),
        "3" => Ok(3),
        _ => Err(format!("`{text}`: give 2 or 3")),
    }
}

/// Particles per side for about `size` particles in `dimension` dimensions.
pub fn per_side(size: usize, dimension: usize) -> usize {
    (size as f64).powf(1.0 / dimension as f64).round() as usize
}

/// A periodic unit box of n^d particles: the Taylor-Green flow in 2-D, a perturbed fluid at rest in 3-D
/// (the same neighbour counts and arithmetic per pair as a moving one).
/// Err where the scene refuses the size (more particles than the solver indexes).
pub fn scene(dimension: usize, n: usize) -> Result<Case> {
    let d = dimension;
    let ones = vec!["1.0"; d].join(", ");
    let zeros = vec!["0.0"; d].join(", ");
    let periodic = vec!["true"; d].join(", ");
    let initial = if d == 2 { "[initial]\nprofile = \"taylor_green\"\nvelocity = 1.0\n" } else { "" };
    let fill = if d == 3 { "[particles.fill]\nperturbation = 0.2\n" } else { "" };
    let text = format!(
        "dimension = {d}\n[domain]\nmin = [{zeros}]\nmax = [{ones}]\nperiodic = [{periodic}]\n\
         [particles]\nspacing = {}\nh_over_dx = 1.3\n{fill}[fluid]\ndensity = 1.0\nsound_speed = 10.0\n{initial}\
         [time]\nend = 1.0\nsnapshot_interval = 1.0\n[effects.pressure]\n[effects.viscosity]\nnu = 0.01\n\
         [effects.artificial_viscosity]\nbeta = 1.0\n",
        1.0 / n as f64
    );
    Ok(Case::from_text(Path::new(&format!("bench_{d}d_{n}.toml")), &text)?)
}

/// Runs every (dimension, size, backend) of the options, writing the header and the table to `out`
/// row by row (a long run shows its progress) and skipped cases to stderr; returns the rows.
pub fn run(opts: &BenchOptions, out: &mut dyn Write) -> Result<Vec<Row>> {
    ensure!(opts.steps >= 1, "--steps {}: give at least 1", opts.steps);
    ensure!(opts.min_seconds.is_finite() && opts.min_seconds >= 0.0, "--min-seconds: give a time >= 0");
    ensure!(opts.dims.iter().all(|d| (2..=3).contains(d)), "dimensions: give 2 or 3");
    let (gpu, adapter) = if opts.gpu {
        match GpuContext::new(opts.adapter.as_deref()) {
            Ok(ctx) => {
                let name = ctx.describe();
                (Some(ctx), name)
            }
            // Without an adapter the CPU rows are still worth having; a GPU-only bench has nothing left.
            Err(e) if !opts.cpu.is_empty() => (None, format!("not measured ({e:#})")),
            Err(e) => return Err(e.context("GPU not measured")),
        }
    } else {
        (None, "none (--backend cpu)".to_string())
    };
    // As a user would type it, whatever path the binary was started by.
    let command: Vec<String> = std::iter::once("plumesph".to_string()).chain(std::env::args().skip(1)).collect();
    writeln!(
        out,
        "plumesph bench: {} CPU threads; GPU adapter: {adapter}; command: {}\n",
        rayon::current_num_threads(),
        command.join(" ")
    )?;
    writeln!(out, "| {} |", COLUMNS.join(" | "))?;
    writeln!(out, "|{}", "---|".repeat(COLUMNS.len()))?;
    let mut rows = Vec::new();
    for &d in &opts.dims {
        for &size in &opts.sizes {
            let n = per_side(size, d);
            if n < MIN_PER_SIDE {
                eprintln!("skipped {d}-D {size}: fewer than {MIN_PER_SIDE} particles per side");
                continue;
            }
            let case = match scene(d, n) {
                Ok(case) => case,
                Err(e) => {
                    eprintln!("skipped {d}-D {size}: {e:#}");
                    continue;
                }
            };
            let mut cpu_f32 = None;
            for &p in &opts.cpu {
                let measured = match (d, p) {
                    (2, Precision::F64) => measure_cpu::<f64, 2>(&case, opts),
                    (2, Precision::F32) => measure_cpu::<f32, 2>(&case, opts),
                    (_, Precision::F64) => measure_cpu::<f64, 3>(&case, opts),
                    (_, Precision::F32) => measure_cpu::<f32, 3>(&case, opts),
                };
                match measured {
                    Ok(row) => {
                        if p == Precision::F32 {
                            cpu_f32 = Some(row.median_seconds);
                        }
                        emit(out, &mut rows, row)?;
                    }
                    Err(e) => eprintln!("skipped {d}-D {} particles, cpu {}: {e:#}", case.particle_count(), name(p)),
                }
            }
            if let Some(ctx) = &gpu {
                let measured = match d {
                    2 => measure_gpu::<2>(ctx, &case, opts),
                    _ => measure_gpu::<3>(ctx, &case, opts),
                };
                match measured {
                    Ok(mut row) => {
                        row.gpu_over_cpu_f32 = cpu_f32.map(|cpu| cpu / row.median_seconds);
                        emit(out, &mut rows, row)?;
                    }
                    Err(e) => eprintln!("skipped {d}-D {} particles on the GPU: {e:#}", case.particle_count()),
                }
            }
        }
    }
    Ok(rows)
}

fn name(p: Precision) -> &'static str {
    match p {
        Precision::F64 => f64::NAME,
        Precision::F32 => f32::NAME,
    }
}

fn emit(out: &mut dyn Write, rows: &mut Vec<Row>, row: Row) -> Result<()> {
    writeln!(out, "| {} |", row.cells().join(" | "))?;
    out.flush()?;
    rows.push(row);
    Ok(())
}

/// Refuses a case whose estimated memory exceeds what the system can give now, before allocating. A
/// generated box (`scene`) is sized by --sizes; a scene file (`--savings`) by its particles.spacing.
fn check_memory(case: &Case, need: usize) -> Result<()> {
    let generated = case.path.to_string_lossy().starts_with("bench_");
    let fix = if generated {
        "choose a smaller --sizes".to_string()
    } else {
        format!("increase particles.spacing in {}", case.path.display())
    };
    crate::run::ensure_fits(need, "needs about {}", &fix)
}

fn cpu_solver<T: Real, const D: usize>(case: &Case) -> Result<Solver<T, D>> {
    Solver::new(case, initial_particles::<T, D>(case)).map_err(|b| anyhow::anyhow!("the initial state fails: {b}"))
}

pub(crate) fn measure_cpu<T: Real, const D: usize>(case: &Case, opts: &BenchOptions) -> Result<Row> {
    let need = crate::step::resources::cpu_memory(case, std::mem::size_of::<T>());
    check_memory(case, need)?;
    let mut solver = cpu_solver::<T, D>(case)?;
    let (median_seconds, timed_steps) = time_steps(&mut solver, opts)?;
    let (stages, stage_timing) = profile(&mut solver, |s| &mut s.clock, opts)?;
    Ok(Row {
        dimension: D,
        particles: solver.len(),
        backend: format!("cpu {}", T::NAME),
        median_seconds,
        timed_steps,
        // The estimate counts the grid's cells too, as the GPU figure does.
        bytes_per_particle: need as f64 / solver.len() as f64,
        gpu_over_cpu_f32: None,
        stages,
        stage_timing,
    })
}

pub(crate) fn measure_gpu<const D: usize>(ctx: &GpuContext, case: &Case, opts: &BenchOptions) -> Result<Row> {
    // The initial particles, their upload copies and, on a software adapter (device buffers in host
    // memory), the GPU buffers. The peak resident size was 3.0 times the CPU f32 estimate on lavapipe
    // (2-D, 1 M particles) when an f32 CPU solver built the GPU's state; without it the bound is loose.
    check_memory(case, crate::step::resources::cpu_memory(case, 4) * 3)?;
    let mut solver = GpuSolver::<D>::new(ctx, case, crate::init::initial_particles::<f32, D>(case), case.t_end)?;
    let (median_seconds, timed_steps) = time_steps(&mut solver, opts)?;
    let (stages, stage_timing) = profile(&mut solver, |s| &mut s.clock, opts)?;
    Ok(Row {
        dimension: D,
        particles: solver.len(),
        backend: format!("gpu f32 {}", ctx.info.name),
        median_seconds,
        timed_steps,
        bytes_per_particle: solver.buffer_bytes() as f64 / solver.len() as f64,
        gpu_over_cpu_f32: None,
        stages,
        stage_timing,
    })
}

/// Steps timed together: the GPU runs steps ahead of the host (`Stepper::advance_towards`), so a
/// step's own wall time is not observable, a batch's is.
const BATCH: usize = 8;

/// Warm-up steps, then timed batches of steps until both `opts.steps` steps and `opts.min_seconds`
/// have passed; returns the median time per step over the batches and the number of timed steps.
fn time_steps(solver: &mut impl Stepper, opts: &BenchOptions) -> Result<(f64, usize)> {
    advance_steps(solver, WARMUP_STEPS as u64)?;
    let per = BATCH.min(opts.steps.max(1));
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() * per < opts.steps || start.elapsed().as_secs_f64() < opts.min_seconds {
        let t = Instant::now();
        advance_steps(solver, per as u64)?;
        times.push(t.elapsed().as_secs_f64() / per as f64);
    }
    times.sort_by(f64::total_cmp);
    let mid = times.len() / 2;
    let median = if times.len() % 2 == 1 { times[mid] } else { 0.5 * (times[mid - 1] + times[mid]) };
    Ok((median, times.len() * per))
}

/// `steps` steps of the solver's own stable dt, as a run takes them (the GPU's ahead of the host),
/// all waited for.
pub fn advance_steps(solver: &mut impl Stepper, steps: u64) -> Result<()> {
    solver
        .advance_towards(f64::MAX, f64::MAX, steps, &mut |_| {})?
        .map_err(|b| anyhow::anyhow!("the run stopped at step {}: {b}", solver.step()))
}

/// With `--stages`: `opts.steps` more steps with the solver's stage clock on; their mean time per stage.
fn profile<S: Stepper>(
    solver: &mut S,
    clock: impl Fn(&mut S) -> &mut StageClock,
    opts: &BenchOptions,
) -> Result<(Vec<(&'static str, f64)>, &'static str)> {
    if !opts.stages {
        return Ok((Vec::new(), ""));
    }
    clock(solver).start();
    for _ in 0..opts.steps {
        advance(solver)?;
    }
    let c = clock(solver);
    let times = (c.per_step(), c.method());
    *c = StageClock::default();
    Ok(times)
}

/// Where each measured row's step time goes (`--stages`): one markdown table per row.
pub fn write_stages(out: &mut dyn Write, rows: &[Row], steps: usize) -> Result<()> {
    for row in rows.iter().filter(|r| !r.stages.is_empty()) {
        let total: f64 = row.stages.iter().map(|s| s.1).sum();
        writeln!(
            out,
            "\n{}-D, {} particles, {}: {:.3} ms per profiled step ({steps} steps; {})\n",
            row.dimension,
            row.particles,
            row.backend,
            1e3 * total,
            row.stage_timing
        )?;
        writeln!(out, "| stage | ms/step | share |\n|---|---|---|")?;
        for (stage, seconds) in &row.stages {
            writeln!(out, "| {stage} | {:.3} | {:.1} % |", 1e3 * seconds, 100.0 * seconds / total)?;
        }
    }
    Ok(())
}

/// One step of the solver's own stable dt.
fn advance(solver: &mut impl Stepper) -> Result<()> {
    let (dt, _) = solver.dt();
    solver.advance(dt)?.map_err(|b| anyhow::anyhow!("the run stopped at step {}: {b}", solver.step()))
}

/// Writes the rows as CSV (the table's columns; text fields quoted, as adapter names hold commas).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut text = COLUMNS.join(",") + "\n";
    for row in rows {
        let cells = row.cells();
        let quoted: Vec<String> = cells
            .iter()
            .map(|c| if c.contains([',', '"']) { format!("\"{}\"", c.replace('"', "\"\"")) } else { c.clone() })
            .collect();
        text += &(quoted.join(",") + "\n");
    }
    crate::output::snapshot::write_atomic(path, |tmp| Ok(std::fs::write(tmp, &text)?))
        .with_context(|| format!("cannot write {}", path.display()))
}
