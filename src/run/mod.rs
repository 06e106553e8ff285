//! The time loop: advances a solver, writes snapshots at the scene's interval, shows progress and
//! stops with a clear message (keeping the last good snapshot) if the state stops being finite.

use crate::cpu::Solver;
use crate::gpu::GpuContext;
use crate::gpu::solver::GpuSolver;
use crate::init::initial_particles;
use crate::output::snapshot::read_snapshot;
use crate::output::xdmf::scan_series;
use crate::real::Real;
use crate::scene::{Case, DtLimit, Num};
use crate::step::advance::{before, reached};
use crate::step::state::State;
use crate::step::{StepDone, Stepper, end_slack};
use anyhow::{Context, Result, bail};

mod directory;
mod progress;

pub use crate::memory::{available_memory, ensure_fits, ensure_memory};
pub use directory::{BLOW_UP_REPORT, snapshot_name};
use directory::{DirectoryLock, Output, ensure_own_directory, remove_later_snapshots, write_blow_up_report};
use progress::Progress;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Precision {
    F64,
    F32,
}

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    /// End time overriding the scene's.
    pub until: Option<f64>,
    /// Stop after this many steps (of this invocation).
    pub max_steps: Option<u64>,
    pub restart: Option<PathBuf>,
    pub precision: Precision,
    /// Show progress (a bar on a terminal, periodic lines otherwise).
    pub progress: bool,
    /// Write snapshots and the XDMF file (off for benchmarks and some tests).
    pub write_output: bool,
    /// Run on this GPU device instead of the CPU.
    pub gpu: Option<std::sync::Arc<GpuContext>>,
    /// The precision was not asked for (the GPU path then runs f32 without complaint).
    pub precision_default: bool,
    /// Replace the snapshots of another scene found in `out_dir` (refused otherwise).
    pub overwrite: bool,
    /// Over several ranks: the imbalance above which the slabs are split again.
    pub rebalance_above: Option<f64>,
}

impl RunOptions {
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            out_dir: out_dir.into(),
            until: None,
            max_steps: None,
            restart: None,
            precision: Precision::F64,
            progress: false,
            write_output: true,
            gpu: None,
            precision_default: true,
            overwrite: false,
            rebalance_above: None,
        }
    }
}

#[derive(Clone, Debug)]
pub struct RunSummary {
    pub particles: usize,
    pub steps: u64,
    pub time: f64,
    pub wall_seconds: f64,
    pub last_snapshot: Option<PathBuf>,
    /// How many steps each time-step limit set, in the order the limits first bound.
    pub dt_limits: Vec<(DtLimit, u64)>,
}

impl RunSummary {
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.wall_seconds.max(1e-12)
    }
}

impl std::fmt::Display for RunSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} particles, {} steps to t = {:.6}, {:.2} s wall, {:.3e} particle-steps/s",
            self.particles,
            self.steps,
            Num(self.time),
            self.wall_seconds,
            self.particle_steps_per_second()
        )?;
        let steps: u64 = self.dt_limits.iter().map(|(_, n)| n).sum();
        if steps > 0 {
            let parts: Vec<String> = self
                .dt_limits
                .iter()
                .map(|(l, n)| format!("{} {:.1} %", l.short(), 100.0 * *n as f64 / steps as f64))
                .collect();
            write!(f, "; time step set by {}", parts.join(", "))?;
        }
        Ok(())
    }
}

/// A run over several ranks that every rank stopped together (a blow-up the reduced guard found): rank
/// 0 reports it, the others end with this, which says nothing more.
#[derive(Debug)]
pub struct StoppedTogether;

impl std::fmt::Display for StoppedTogether {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "stopped with the other ranks (rank 0 reports why)")
    }
}

impl std::error::Error for StoppedTogether {}

/// Runs a scene to its end (or the options' limits) on the CPU. Over several ranks, rank 0 alone owns
/// the output directory (its lock, its checks, the snapshots and the clean-up); the others wait for
/// its checks and hand it their particles at each snapshot.
pub fn run(case: &Case, opts: &RunOptions) -> Result<RunSummary> {
    let root = crate::ranks::world().is_root();
    // Held to the end of the run: a second run into the same directory meanwhile is refused.
    let _lock = if opts.write_output && root { Some(DirectoryLock::take(&opts.out_dir)?) } else { None };
    if opts.write_output && !opts.overwrite && root {
        ensure_own_directory(case, &opts.out_dir)?;
    }
    crate::ranks::world().barrier();
    if let Some(note) = case.source.as_ref().and_then(|s| s.resolution_note(case.dimension, case.dx)).filter(|_| root) {
        eprintln!("{}: {note}", case.path.display());
    }
    if let Some(note) = case.sound_mode_note().filter(|_| root) {
        eprintln!("{}: {note}", case.path.display());
    }
    if let Some(ctx) = &opts.gpu {
        anyhow::ensure!(
            opts.precision == Precision::F32 || opts.precision_default,
            "--backend gpu runs in f32; drop --precision f64"
        );
        return match case.dimension {
            2 => run_gpu::<2>(case, opts, ctx),
            _ => run_gpu::<3>(case, opts, ctx),
        };
    }
    match (case.dimension, opts.precision) {
        (2, Precision::F64) => run_typed::<f64, 2>(case, opts),
        (2, Precision::F32) => run_typed::<f32, 2>(case, opts),
        (3, Precision::F64) => run_typed::<f64, 3>(case, opts),
        (3, Precision::F32) => run_typed::<f32, 3>(case, opts),
        (d, _) => bail!("{}: dimension {d} is not supported", case.path.display()),
    }
}

/// Builds the solver for a scene: at t = 0, or from a restart snapshot.
pub fn make_solver<T: Real, const D: usize>(case: &Case, restart: Option<&Path>) -> Result<Solver<T, D>> {
    let bytes = std::mem::size_of::<T>();
    ensure_memory(
        case,
        bytes,
        if bytes == 8 { "increase particles.spacing or use --precision f32" } else { "increase particles.spacing" },
    )?;
    let state = make_state::<T, D>(case, restart)?;
    let solver = Solver::from_state(case, state);
    match restart {
        Some(path) => solver.with_context(|| format!("cannot restart from {}", path.display())),
        None => solver,
    }
}

/// The state a run starts from: the scene's initial particles, or the restart snapshot's state
/// (checked against the scene that made it).
pub fn make_state<T: Real, const D: usize>(case: &Case, restart: Option<&Path>) -> Result<State<T, D>> {
    case.check_precision(std::mem::size_of::<T>()).map_err(|e| anyhow::anyhow!("{e}"))?;
    match restart {
        Some(path) => {
            let snap = read_snapshot(path)?;
            // The snapshot's particles keep the mass and spacing of the scene that made them: a changed
            // spacing would pair them with a kernel and a mass budget they do not have.
            let made_with = toml::from_str::<toml::Table>(&snap.scene).ok().and_then(|t| {
                let spacing = t.get("particles")?.get("spacing")?;
                spacing.as_float().or_else(|| spacing.as_integer().map(|i| i as f64))
            });
            match made_with {
                Some(dx) => anyhow::ensure!(
                    (dx - case.dx).abs() <= 1e-9 * case.dx,
                    "{}: particles.spacing is {} but {} was made with {dx}; a restart continues the snapshot's particles, so give the spacing that made them, or start afresh without --restart to change the resolution",
                    case.path.display(),
                    case.dx,
                    path.display()
                ),
                None => eprintln!(
                    "warning: the scene stored in {} gives no readable particles.spacing; continuing with {}",
                    path.display(),
                    case.dx
                ),
            }
            if let Some(field) = Case::from_text(path, &snap.scene).ok().and_then(|made| layout_change(&made, case)) {
                anyhow::bail!(
                    "{}: {field} differs from the scene that made {}; a restart continues the snapshot's particles in the domain, base and source they were made for, so give those as they were, or start afresh without --restart",
                    case.path.display(),
                    path.display()
                );
            }
            if snap.scene != case.text {
                eprintln!(
                    "warning: {} was made by a different scene text than {}; continuing with the scene given",
                    path.display(),
                    case.path.display()
                );
            }
            State::from_snapshot(case, &snap).with_context(|| format!("cannot restart from {}", path.display()))
        }
        None => Ok(State::initial(initial_particles::<T, D>(case))),
    }
}

/// The first of the keys that place the particles (dimension, domain, base, source) in which `now`
/// differs from `made`, the scene a restart snapshot was made with.
pub(crate) fn layout_change(made: &Case, now: &Case) -> Option<&'static str> {
    let source = |c: &Case| c.source.as_ref().map(|s| (s.centre.clone(), s.width));
    [
        (made.dimension != now.dimension, "dimension"),
        (made.lo != now.lo, "domain.min"),
        (made.hi != now.hi, "domain.max"),
        (made.periodic != now.periodic, "domain.periodic"),
        (made.base_layers != now.base_layers, "base.layers"),
        (source(made) != source(now), "the source's centre or width"),
    ]
    .into_iter()
    .find_map(|(changed, key)| changed.then_some(key))
}

fn run_typed<T: Real, const D: usize>(case: &Case, opts: &RunOptions) -> Result<RunSummary> {
    let mut solver = make_solver::<T, D>(case, opts.restart.as_deref())?;
    if let Some(ratio) = opts.rebalance_above {
        solver.set_rebalance_above(ratio);
    }
    run_loop(case, opts, solver)
}

/// Runs a scene on the GPU: the initial (or restart) state is built by the CPU in f32, then lives on
/// the device.
fn run_gpu<const D: usize>(case: &Case, opts: &RunOptions, ctx: &GpuContext) -> Result<RunSummary> {
    let state = make_state::<f32, D>(case, opts.restart.as_deref())?;
    // Slots for the inflow this run can inject: to its end time, or as far as `--steps` can reach.
    let until = opts.until.unwrap_or(case.t_end);
    let until = opts.max_steps.map_or(until, |n| until.min(state.time + n as f64 * case.longest_dt()));
    let gpu = GpuSolver::<D>::from_state(ctx, case, state, until);
    let gpu = match opts.restart.as_deref() {
        Some(path) => gpu.with_context(|| format!("cannot restart from {}", path.display()))?,
        None => gpu?,
    };
    let mut gpu = gpu;
    if let Some(ratio) = opts.rebalance_above {
        gpu.set_rebalance_above(ratio);
    }
    run_loop(case, opts, gpu)
}

fn run_loop(case: &Case, opts: &RunOptions, mut solver: impl Stepper) -> Result<RunSummary> {
    let t_end = opts.until.unwrap_or(case.t_end);
    let interval = case.snapshot_interval;
    let (end, fix) = match opts.until {
        Some(_) => (format!("--until {}", Num(t_end)), "give a later --until"),
        None => (format!("time.end = {}", Num(t_end)), "give a later --until, or a later time.end"),
    };
    anyhow::ensure!(
        t_end >= solver.time() - end_slack(t_end),
        "{}: {end} is before the start, t = {} (the restart snapshot's time): nothing to run; {fix}",
        case.path.display(),
        Num(solver.time())
    );
    let root = crate::ranks::world().is_root();
    let mut output = None;
    if opts.write_output && !root {
        // Rank 0 owns the directory; this rank writes its part of each snapshot.
        output = Some(Output {
            dir: opts.out_dir.clone(),
            writes: false,
            series: Vec::new(),
            last: None,
            last_step: opts.restart.is_some().then(|| solver.step()),
        });
    } else if opts.write_output {
        anyhow::ensure!(
            !opts.out_dir.exists() || opts.out_dir.is_dir(),
            "--out {}: is a file; give a directory for the snapshots",
            opts.out_dir.display()
        );
        std::fs::create_dir_all(&opts.out_dir)
            .with_context(|| format!("cannot create the output directory {}", opts.out_dir.display()))?;
        remove_later_snapshots(&opts.out_dir, solver.step())?;
        let series = scan_series(&opts.out_dir, Some(solver.step()))?;
        let mut out = Output { dir: opts.out_dir.clone(), writes: true, series, last: None, last_step: None };
        if opts.restart.is_some() {
            out.last = opts.restart.clone();
            out.last_step = Some(solver.step());
        }
        output = Some(out);
    }
    // Rank 0 has cleared the directory before any rank writes its part of the first snapshot.
    crate::ranks::world().barrier();
    if let Some(out) = output.as_mut().filter(|_| opts.restart.is_none()) {
        out.write(&solver)?;
    }
    // Snapshot times are whole multiples of the interval, k x interval with an integer k (not a sum of
    // intervals, whose rounding a restart from a snapshot could not repeat); steps are shortened to
    // land on them.
    let mut snapshot_index = (solver.time() / interval + 1e-9).floor() + 1.0;
    let mut next_snapshot = snapshot_index * interval;
    let progress = Progress::new(opts.progress, solver.time(), t_end);
    let start_step = solver.step();
    let wall = Instant::now();
    let mut dt_limits: Vec<(DtLimit, u64)> = Vec::new();
    if opts.progress {
        let (dt, limit) = solver.dt();
        eprintln!("time step {dt:.4e} at t = {:.6}, set by {}", solver.time(), limit.name());
    }
    while before(solver.time(), t_end) && opts.max_steps.is_none_or(|m| solver.step() - start_step < m) {
        // Steps land on snapshot times and the end (`step::advance`).
        let target = next_snapshot.min(t_end);
        let left = opts.max_steps.map_or(u64::MAX, |m| m - (solver.step() - start_step));
        let mut last: Option<StepDone> = None;
        let verdict = solver.advance_towards(target, t_end, left, &mut |step: StepDone| {
            match dt_limits.iter_mut().find(|(l, _)| *l == step.limit) {
                Some((_, n)) => *n += 1,
                None => dt_limits.push((step.limit, 1)),
            }
            progress.update(step.time, step.step - start_step, &wall, step.next);
            last = Some(step);
        })?;
        let Some(last) = last else { break };
        if let Err(blow_up) = verdict {
            progress.finish();
            if !root {
                return Err(StoppedTogether.into());
            }
            let kept = output.as_ref().and_then(|o| o.last.as_ref());
            // A CFL number well above the usual one is the likelier cause than the sound speed.
            let cfl_hint = if last.limit == DtLimit::Acoustic && case.cfl > 0.3 {
                format!(" time.cfl is {}, above the usual 0.25: lower it first.", case.cfl)
            } else {
                String::new()
            };
            let message = format!(
                "{}: the run stopped at step {} (t = {:.6e}): {blow_up}. The time step was {:.3e} ({}).{cfl_hint}\n\
                 Last good snapshot: {}",
                case.path.display(),
                solver.step(),
                solver.time(),
                last.dt,
                last.limit.name(),
                kept.map_or("none written".to_string(), |p| p.display().to_string())
            );
            if opts.write_output {
                write_blow_up_report(&opts.out_dir, &blow_up, solver.step(), solver.time(), kept)?;
            }
            bail!("{message}\nReport: {}", opts.out_dir.join(BLOW_UP_REPORT).display());
        }
        if reached(solver.time(), last.stable, next_snapshot, t_end) {
            if let Some(out) = output.as_mut() {
                out.write(&solver)?;
            }
            snapshot_index += 1.0;
            next_snapshot = snapshot_index * interval;
        }
    }
    if let Some(out) = output.as_mut() {
        out.write(&solver)?;
    }
    progress.finish();
    if let Some(line) = solver.exchange_report().filter(|_| root) {
        eprintln!("{line}");
    }
    Ok(RunSummary {
        particles: solver.particles(),
        steps: solver.step() - start_step,
        time: solver.time(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        last_snapshot: output.and_then(|o| o.last),
        dt_limits,
    })
}
