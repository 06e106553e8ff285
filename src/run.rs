//! The time loop: advances a solver, writes snapshots at the scene's interval, shows progress and
//! stops with a clear message (keeping the last good snapshot) if the state stops being finite.

use crate::cpu::Solver;
use crate::cpu::solver::{BlowUp, end_slack};
use crate::gpu::GpuContext;
use crate::gpu::solver::GpuSolver;
use crate::init::initial_particles;
use crate::output::Snapshot;
use crate::output::snapshot::{read_snapshot, write_snapshot};
use crate::output::xdmf::{SeriesEntry, entry_for, scan_series, write_xdmf};
use crate::real::Real;
use crate::scene::{Case, DtLimit, Num};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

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

/// What the time loop needs of a solver, CPU or GPU.
pub trait Stepper {
    fn time(&self) -> f64;
    fn step(&self) -> u64;
    /// The stable time step for the next step, and the limit that sets it.
    fn dt(&self) -> (f64, DtLimit);
    fn particles(&self) -> usize;
    /// Outer error: the device failed; inner: the step guard stopped the run.
    fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>>;
    fn snapshot(&self) -> Result<Snapshot>;
}

impl<T: Real, const D: usize> Stepper for Solver<T, D> {
    fn time(&self) -> f64 {
        self.time
    }
    fn step(&self) -> u64 {
        self.step
    }
    fn dt(&self) -> (f64, DtLimit) {
        (self.dt, self.dt_limit)
    }
    fn particles(&self) -> usize {
        self.len()
    }
    fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>> {
        Ok(Solver::advance(self, dt))
    }
    fn snapshot(&self) -> Result<Snapshot> {
        Ok(Solver::snapshot(self))
    }
}

impl<const D: usize> Stepper for GpuSolver<'_, D> {
    fn time(&self) -> f64 {
        self.time
    }
    fn step(&self) -> u64 {
        self.step
    }
    fn dt(&self) -> (f64, DtLimit) {
        (self.dt, self.dt_limit)
    }
    fn particles(&self) -> usize {
        self.len()
    }
    fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>> {
        GpuSolver::advance(self, dt)
    }
    fn snapshot(&self) -> Result<Snapshot> {
        GpuSolver::snapshot(self)
    }
}

pub fn snapshot_name(step: u64) -> String {
    format!("snap_{step:08}.h5")
}

/// Runs a scene to its end (or the options' limits) on the CPU.
pub fn run(case: &Case, opts: &RunOptions) -> Result<RunSummary> {
    if opts.write_output && !opts.overwrite {
        ensure_own_directory(case, &opts.out_dir)?;
    }
    if let Some(note) = case.source.as_ref().and_then(|s| s.resolution_note(case.dimension, case.dx)) {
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
    case.check_precision(bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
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
            Solver::from_snapshot(case, &snap).with_context(|| format!("cannot restart from {}", path.display()))
        }
        None => Solver::new(case, initial_particles::<T, D>(case))
            .map_err(|b| anyhow::anyhow!("{}: the initial state fails the guard: {b}", case.path.display())),
    }
}

/// The first of the keys that place the particles (dimension, domain, base, source) in which `now`
/// differs from `made`, the scene a restart snapshot was made with.
fn layout_change(made: &Case, now: &Case) -> Option<&'static str> {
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

struct Output {
    dir: PathBuf,
    series: Vec<SeriesEntry>,
    last: Option<PathBuf>,
    last_step: Option<u64>,
}

impl Output {
    fn write(&mut self, solver: &impl Stepper) -> Result<()> {
        if self.last_step == Some(solver.step()) {
            return Ok(());
        }
        let snap = solver.snapshot()?;
        let name = snapshot_name(solver.step());
        let path = self.dir.join(&name);
        write_snapshot(&path, &snap)?;
        self.series.retain(|e| e.step < solver.step());
        self.series.push(entry_for(&name, &snap));
        write_xdmf(&self.dir.join("series.xdmf"), &self.series)?;
        self.last = Some(path);
        self.last_step = Some(solver.step());
        Ok(())
    }
}

/// A run replaces the snapshots it finds in its directory after its first step, so it refuses a
/// directory that holds another scene's run: a mistyped `--out` would otherwise delete that run.
/// "Another scene" is another scene file (an edited scene rerun into its own directory is the same
/// scene); snapshots written before the file name was stored are judged by their domain, base and source.
fn ensure_own_directory(case: &Case, dir: &Path) -> Result<()> {
    let Ok(items) = std::fs::read_dir(dir) else { return Ok(()) };
    let mut snapshots: Vec<(u64, PathBuf)> = items
        .filter_map(|item| item.ok().map(|i| i.path()))
        .filter_map(|path| {
            let name = path.file_name()?.to_str()?;
            let step = name.strip_prefix("snap_")?.strip_suffix(".h5")?.parse::<u64>().ok()?;
            Some((step, path))
        })
        .collect();
    snapshots.sort();
    // The earliest readable snapshot speaks for the run; an unreadable one says nothing about its owner.
    let Some((path, (made_by, text))) =
        snapshots.iter().find_map(|(_, p)| crate::output::snapshot::read_snapshot_scene(p).ok().map(|s| (p, s)))
    else {
        return Ok(());
    };
    let this = case.file_name();
    let other = if made_by.is_empty() {
        let made = Case::from_text(&case.path, &text).ok();
        made.and_then(|m| layout_change(&m, case)).map(|field| format!("a scene with another {field}"))
    } else {
        (made_by != this).then(|| made_by.clone())
    };
    if let Some(other) = other {
        bail!(
            "--out {}: holds the run of {other} ({}), which a run of {} would replace; give another --out, or add --overwrite to replace it",
            dir.display(),
            path.file_name().unwrap_or_default().to_string_lossy(),
            this
        );
    }
    Ok(())
}

/// A run owns its output directory from its first step on: snapshots of an earlier run past that step
/// (a longer run, or the future a restart replaces) and an earlier stop's report would be read as this
/// run's by `analyse` and ParaView, so they go, with a note, as do temporary files a killed run left.
fn remove_later_snapshots(dir: &Path, step: u64) -> Result<()> {
    let mut removed = 0;
    for item in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let path = item?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let later = name
            .strip_prefix("snap_")
            .and_then(|n| n.strip_suffix(".h5"))
            .and_then(|n| n.parse::<u64>().ok())
            .is_some_and(|s| s > step);
        // A temporary file a killed run left (output::snapshot::write_atomic's ".name.tmp.ext").
        let leftover = name.starts_with('.') && name.contains(".tmp");
        if later || leftover || name == BLOW_UP_REPORT {
            std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
            removed += 1;
        }
    }
    if removed > 0 {
        eprintln!(
            "note: removed {removed} files of an earlier run from {} (snapshots after step {step})",
            dir.display()
        );
    }
    Ok(())
}

/// Memory the system can give now (MemAvailable), where the system says.
pub fn available_memory() -> Option<usize> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses a scene whose solver state (reals of `real_bytes`) would not fit in the memory the system
/// can give now, before anything is allocated; `fix` says what to change.
pub fn ensure_memory(case: &Case, real_bytes: usize, fix: &str) -> Result<()> {
    let what = format!(
        "{}: the run needs about {{}} ({} particles in {})",
        case.path.display(),
        case.particle_count(),
        if real_bytes == 8 { "f64" } else { "f32" }
    );
    ensure_fits(case.memory_estimate(real_bytes), &what, fix)
}

/// Refuses `need` bytes where the system cannot give them now. `what` says what needs them, with `{}`
/// where the size goes; `fix` what to change. Every memory refusal says it this one way.
pub fn ensure_fits(need: usize, what: &str, fix: &str) -> Result<()> {
    if let Some(free) = available_memory() {
        let gib = |b: usize| format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64);
        anyhow::ensure!(
            need < free,
            "{} but only {} is available; {fix}",
            what.replacen("{}", &gib(need), 1),
            gib(free)
        );
    }
    Ok(())
}

fn run_typed<T: Real, const D: usize>(case: &Case, opts: &RunOptions) -> Result<RunSummary> {
    let solver = make_solver::<T, D>(case, opts.restart.as_deref())?;
    run_loop(case, opts, solver)
}

/// Runs a scene on the GPU: the initial (or restart) state is built by the CPU in f32, then lives on
/// the device.
fn run_gpu<const D: usize>(case: &Case, opts: &RunOptions, ctx: &GpuContext) -> Result<RunSummary> {
    let cpu = make_solver::<f32, D>(case, opts.restart.as_deref())?;
    // Slots for the inflow this run can inject: to its end time, or as far as `--steps` can reach.
    let until = opts.until.unwrap_or(case.t_end);
    let until = opts.max_steps.map_or(until, |n| until.min(cpu.time + n as f64 * case.longest_dt()));
    let gpu = GpuSolver::<D>::from_cpu_until(ctx, &cpu, until)?;
    drop(cpu);
    run_loop(case, opts, gpu)
}

fn run_loop(case: &Case, opts: &RunOptions, mut solver: impl Stepper) -> Result<RunSummary> {
    let t_end = opts.until.unwrap_or(case.t_end);
    let interval = case.snapshot_interval;
    anyhow::ensure!(
        t_end >= solver.time() - end_slack(t_end),
        "{}: --until {t_end} is before the start, t = {} (the restart snapshot's time): nothing to run; give a later --until",
        case.path.display(),
        solver.time()
    );
    let mut output = None;
    if opts.write_output {
        anyhow::ensure!(
            !opts.out_dir.exists() || opts.out_dir.is_dir(),
            "--out {}: is a file; give a directory for the snapshots",
            opts.out_dir.display()
        );
        std::fs::create_dir_all(&opts.out_dir)
            .with_context(|| format!("cannot create the output directory {}", opts.out_dir.display()))?;
        remove_later_snapshots(&opts.out_dir, solver.step())?;
        let series = scan_series(&opts.out_dir, Some(solver.step()))?;
        let mut out = Output { dir: opts.out_dir.clone(), series, last: None, last_step: None };
        if opts.restart.is_none() {
            out.write(&solver)?;
        } else {
            out.last = opts.restart.clone();
            out.last_step = Some(solver.step());
        }
        output = Some(out);
    }
    // Snapshot times are whole multiples of the interval; steps are shortened to land on them.
    let mut next_snapshot = ((solver.time() / interval + 1e-9).floor() + 1.0) * interval;
    // Rounding slack for landing on a snapshot time or the end (`end_slack`), never more than a
    // millionth of a step, so that a huge --until cannot stretch a step past its stable limit.
    let tolerance = end_slack(t_end);
    let slack = |stable: f64| tolerance.min(1e-6 * stable);
    let progress = Progress::new(opts.progress, solver.time(), t_end);
    let start_step = solver.step();
    let wall = Instant::now();
    let mut dt_limits: Vec<(DtLimit, u64)> = Vec::new();
    if opts.progress {
        let (dt, limit) = solver.dt();
        eprintln!("time step {dt:.4e} at t = {:.6}, set by {}", solver.time(), limit.name());
    }
    while solver.time() < t_end - tolerance && opts.max_steps.is_none_or(|m| solver.step() - start_step < m) {
        let target = next_snapshot.min(t_end);
        let (stable, limit) = solver.dt();
        let dt = if solver.time() + stable > target - slack(stable) { target - solver.time() } else { stable };
        match dt_limits.iter_mut().find(|(l, _)| *l == limit) {
            Some((_, n)) => *n += 1,
            None => dt_limits.push((limit, 1)),
        }
        if let Err(blow_up) = solver.advance(dt)? {
            progress.finish();
            let kept = output.as_ref().and_then(|o| o.last.as_ref());
            // A CFL number well above the usual one is the likelier cause than the sound speed.
            let cfl_hint = if limit == DtLimit::Acoustic && case.cfl > 0.3 {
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
                dt,
                limit.name(),
                kept.map_or("none written".to_string(), |p| p.display().to_string())
            );
            if opts.write_output {
                write_blow_up_report(&opts.out_dir, &blow_up, solver.step(), solver.time(), kept)?;
            }
            bail!("{message}\nReport: {}", opts.out_dir.join(BLOW_UP_REPORT).display());
        }
        if solver.time() >= next_snapshot - slack(stable) {
            if let Some(out) = output.as_mut() {
                out.write(&solver)?;
            }
            next_snapshot += interval;
        }
        progress.update(solver.time(), solver.step() - start_step, &wall, solver.dt());
    }
    if let Some(out) = output.as_mut() {
        out.write(&solver)?;
    }
    progress.finish();
    Ok(RunSummary {
        particles: solver.particles(),
        steps: solver.step() - start_step,
        time: solver.time(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        last_snapshot: output.and_then(|o| o.last),
        dt_limits,
    })
}

/// The file a stopped run leaves in its output directory.
pub const BLOW_UP_REPORT: &str = "blow_up.toml";

/// A machine-readable record of why the run stopped (quantity, particle, step, time, last good
/// snapshot), written atomically like the snapshots.
fn write_blow_up_report(dir: &Path, b: &BlowUp, step: u64, time: f64, kept: Option<&PathBuf>) -> Result<()> {
    let mut table = toml::Table::new();
    table.insert("quantity".into(), toml::Value::String(b.quantity.to_string()));
    table.insert("particle".into(), toml::Value::Integer(b.particle_id as i64));
    table.insert("detail".into(), toml::Value::String(b.detail.clone()));
    table.insert("step".into(), toml::Value::Integer(step as i64));
    table.insert("time".into(), toml::Value::Float(time));
    if let Some(p) = kept {
        table.insert("last_good_snapshot".into(), toml::Value::String(p.display().to_string()));
    }
    let text = toml::to_string(&table)?;
    crate::output::snapshot::write_atomic(&dir.join(BLOW_UP_REPORT), |tmp| Ok(std::fs::write(tmp, &text)?))
}

/// Progress: a bar on a terminal, a plain line every 10 s otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    t0: f64,
    t_end: f64,
    last_line: std::cell::Cell<Instant>,
}

const TICKS: u64 = 1_000_000;

impl Progress {
    fn new(enabled: bool, t0: f64, t_end: f64) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::new(TICKS);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {msg} [{elapsed_precise}, {eta} left]")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Progress { bar, plain: enabled && !terminal, t0, t_end, last_line: std::cell::Cell::new(Instant::now()) }
    }

    /// `dt`: the next step's stable time step and the limit that sets it (shown with the progress).
    fn update(&self, t: f64, steps: u64, wall: &Instant, dt: (f64, DtLimit)) {
        let frac = ((t - self.t0) / (self.t_end - self.t0).max(1e-300)).clamp(0.0, 1.0);
        let rate = steps as f64 / wall.elapsed().as_secs_f64().max(1e-9);
        if let Some(bar) = &self.bar {
            if steps % 16 == 0 || frac >= 1.0 {
                bar.set_position((frac * TICKS as f64) as u64);
                bar.set_message(format!(
                    "t = {t:.4e} / {:.4e}, {rate:.1} steps/s, dt {:.3e} ({})",
                    self.t_end,
                    dt.0,
                    dt.1.short()
                ));
            }
        } else if self.plain && self.last_line.get().elapsed() > Duration::from_secs(10) {
            self.last_line.set(Instant::now());
            let left = wall.elapsed().as_secs_f64() * (1.0 - frac) / frac.max(1e-9);
            eprintln!(
                "t = {t:.4e} / {:.4e} ({:.1} %), {steps} steps, {rate:.1} steps/s, about {left:.0} s left; dt {:.3e} set by {}",
                self.t_end,
                100.0 * frac,
                dt.0,
                dt.1.short()
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
