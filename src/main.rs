//! The plumesph command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use plumesph::analyse::AnalyseOptions;
use plumesph::commands::bench::{BenchBackend, BenchOptions, BenchPrecision};
use plumesph::run::{Precision, RunOptions, run};
use plumesph::scene::Case;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// plumesph: weakly compressible SPH for jets, plumes and stratified plumes.
///
/// A scene (a TOML case file, see cases/) names the domain, the particles and the effects to simulate.
/// Start with `plumesph check cases/taylor_green_2d.toml`, then `plumesph run` it; snapshots go to
/// runs/<scene name>/ as HDF5 files with a series.xdmf that ParaView opens.
#[derive(Parser)]
#[command(version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write snapshots.
    Run(RunArgs),
    /// Verification: run a Taylor-Green scene at a resolution and print its errors against the analytic
    /// decay at t = 0.1, 0.2, ..., end.
    VerifyTaylorGreen(VerifyTaylorGreenArgs),
    /// Run a scene on the GPU and on the CPU (f32) for the same steps and print the largest
    /// differences per field: the check to reach for when a GPU result is in doubt.
    Compare(CompareArgs),
    /// Throughput: particle-steps per second of the CPU path (f64, f32) and the GPU path on periodic
    /// boxes (2-D Taylor-Green flow, 3-D perturbed fluid at rest) at the sizes given, with the bytes
    /// each holds per particle; prints a markdown table (docs/performance.md says how to read it).
    Bench(BenchArgs),
    /// Accuracy against cost: run the variants of a sweep file (cases/sweeps/) and write
    /// OUT/results.csv, results.md, convergence.txt and a PNG of error against wall time
    /// (docs/accuracy-cost.md). An interrupted sweep resumes: finished variants are kept in OUT/variants/.
    Sweep(SweepArgs),
    /// List the GPU adapters wgpu finds (name, backend, device type, key limits).
    Adapters,
    /// Validate a scene and print what follows from it, without running it.
    Check(CheckArgs),
    /// Analyse a jet or plume run: time-averaged fluxes Q, M, F, centreline velocity and widths against
    /// height, alpha and spreading rates fitted over the self-similar range, rise and spreading heights
    /// of a stratified plume; CSV, HDF5 and PNG plots in RUN_DIR/analysis (docs/validation.md).
    Analyse(AnalyseArgs),
    /// The stress suite (issue 6, docs/stability.md): hard cases built from the shipped scenes, each
    /// checked for finite fields, bounded density deviation, no energy growth without forcing, no fluid
    /// below the base and an exact mass balance; the deliberately unstable scene must stop with its
    /// report. Prints a table; exits non-zero if a case fails.
    Stress(StressArgs),
    /// Run the quick 2-D jet, plume and stratified plume scenes (or with --3d the round ones), analyse
    /// them and check them against theory and the literature; prints the table, writes
    /// OUT/validation.md, exits non-zero if a check fails.
    Validate(ValidateArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// The scene file, e.g. cases/taylor_green_2d.toml.
    case: PathBuf,
    /// cpu; gpu (any adapter, the software one included); auto: a hardware GPU when wgpu finds
    /// one, else the CPU (the software adapter is slower than the CPU path).
    #[arg(long, value_enum, default_value = "auto")]
    backend: Backend,
    /// Pick the GPU adapter whose name contains this text (see `plumesph adapters`).
    #[arg(long)]
    adapter: Option<String>,
    /// Output directory [default: runs/<scene name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// End time, overriding the scene's time.end.
    #[arg(long)]
    until: Option<f64>,
    /// Stop after this many steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Continue from this snapshot (reproduces the uninterrupted run exactly).
    #[arg(long)]
    restart: Option<PathBuf>,
    /// Floating-point precision of the CPU solver [default: f64; the GPU runs f32].
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Replace the run of another scene file found in the output directory (refused without it).
    #[arg(long)]
    overwrite: bool,
    /// Under mpirun: split the slabs again when the busiest rank holds more than this times the mean
    /// particle count (checked every 100 steps) [default: 1.10].
    #[arg(long)]
    rebalance_above: Option<f64>,
}

#[derive(clap::Args)]
struct VerifyTaylorGreenArgs {
    /// The Taylor-Green scene [default: cases/taylor_green_2d.toml].
    #[arg(default_value = "cases/taylor_green_2d.toml")]
    case: PathBuf,
    /// Particles per side (sets dx = L / N).
    #[arg(long, default_value_t = 50)]
    particles: usize,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Run to this time instead of the scene's time.end (errors every 0.1).
    #[arg(long)]
    until: Option<f64>,
}

#[derive(clap::Args)]
struct CompareArgs {
    case: PathBuf,
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Pick the GPU adapter whose name contains this text.
    #[arg(long)]
    adapter: Option<String>,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Particle counts, rounded to n^d (e.g. 10k,100k,1m or 5000).
    #[arg(long, value_delimiter = ',', value_parser = plumesph::commands::bench::parse_size, default_value = "10k,100k,1m")]
    sizes: Vec<usize>,
    /// Dimensions to measure.
    #[arg(long, value_delimiter = ',', value_parser = plumesph::commands::bench::parse_dimension, default_value = "2,3")]
    dims: Vec<usize>,
    #[arg(long, value_enum, default_value = "both")]
    backend: BenchBackend,
    /// Pick the GPU adapter whose name contains this text (see `plumesph adapters`).
    #[arg(long)]
    adapter: Option<String>,
    /// Precision of the CPU rows (the GPU runs f32).
    #[arg(long, value_enum, default_value = "both")]
    precision: BenchPrecision,
    /// Timed steps per case, at least (after 2 untimed warm-up steps).
    #[arg(long, default_value_t = 5)]
    steps: usize,
    /// Keep timing each case until this much wall time has passed, too.
    #[arg(long, default_value_t = 1.0)]
    min_seconds: f64,
    /// Also write the rows to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Worker threads of the CPU path [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Also time each stage of the step (further steps after the timed ones; on the GPU each stage
    /// is submitted and waited for on its own) and print where the step's time goes.
    #[arg(long)]
    stages: bool,
    /// Instead of the throughput table: time this scene with only its effects and with every
    /// other effect switched on but zero (what the run plan saves), on the backends asked for.
    #[arg(long)]
    savings: Option<PathBuf>,
    /// Instead of the throughput table: the one-shot device report into this directory (report.md
    /// and CSVs: adapter, throughput of both paths, stages, compare on the 3-D jet and plume, a timed
    /// stretch of cases/plume_3d.toml; under 8 minutes on a GPU machine). Run from the repository root.
    #[arg(long)]
    report: Option<PathBuf>,
    /// With --report: the same at small sizes (seconds on lavapipe).
    #[arg(long, requires = "report")]
    quick: bool,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// The sweep file, e.g. cases/sweeps/taylor_green.toml.
    sweep: PathBuf,
    /// Output directory [default: runs/sweep/<sweep name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Variants run at once [default: 1: each CPU variant already uses every core through rayon].
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Worker threads of the CPU variants [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Pick the GPU adapter whose name contains this text (gpu variants).
    #[arg(long)]
    adapter: Option<String>,
}

#[derive(clap::Args)]
struct CheckArgs {
    /// The scene file.
    case: PathBuf,
    /// Also print the run plan: stages, specialised variants, per-particle arrays and memory.
    #[arg(long)]
    plan: bool,
}

#[derive(clap::Args)]
struct AnalyseArgs {
    /// The run's output directory (`plumesph run CASE --out RUN_DIR`).
    run_dir: PathBuf,
    /// Start of the averaging window [default: half the last snapshot's time].
    #[arg(long)]
    from: Option<f64>,
    /// End of the averaging window [default: the last snapshot].
    #[arg(long)]
    to: Option<f64>,
    /// Output directory [default: RUN_DIR/analysis].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Times of the particle pictures, e.g. 4,8,16 (the nearest snapshots) [default: the middle and
    /// the last snapshot].
    #[arg(long, value_delimiter = ',')]
    pictures: Option<Vec<f64>>,
    /// Heights above the source of the fit range, z0,z1 [default: 5 source widths to 80 % of the
    /// domain height, or of z_max in a stratified scene].
    #[arg(long, value_delimiter = ',')]
    fit_range: Option<Vec<f64>>,
    /// The alpha of a stratified scene's MTT heights [default: the fitted alpha where positive, else
    /// the scene's], e.g. the alpha_gauss of the same plume in a uniform ambient.
    #[arg(long)]
    mtt_alpha: Option<f64>,
    /// Write the CSV and HDF5 files only, no PNGs.
    #[arg(long)]
    no_plots: bool,
    /// Also evaluate the solver's own forces on the jet region, term by term (the CPU rates of each
    /// snapshot in the window, two or three times over: minutes for a large 3-D run).
    #[arg(long)]
    forces: bool,
}

#[derive(clap::Args)]
struct StressArgs {
    /// The long variants (1e5 steps for the long run; minutes to an hour on 2 cores) instead of the
    /// quick ones (the tests in tests/suite/stress.rs).
    #[arg(long)]
    long: bool,
    /// gpu: each case the GPU path supports runs there, the others on the CPU (the table says which).
    #[arg(long, value_enum, default_value = "cpu")]
    backend: plumesph::commands::stress::StressBackend,
    /// Pick the GPU adapter whose name contains this text.
    #[arg(long)]
    adapter: Option<String>,
    /// Only these cases (comma-separated), e.g. fast_jet,unstable.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Set a scene key in every case, e.g. `--set effects.density_diffusion={delta=0.1}` (repeatable).
    #[arg(long, value_parser = plumesph::commands::stress::parse_set)]
    set: Vec<(String, toml::Value)>,
    /// Remove a scene key or table in every case, e.g. `--unset effects.particle_shifting`.
    #[arg(long)]
    unset: Vec<String>,
    /// Directory holding the shipped scenes.
    #[arg(long, default_value = "cases")]
    cases: PathBuf,
    /// Output directory (the unstable scene's snapshots and report, OUT/stress.md).
    #[arg(long, default_value = "runs/stress")]
    out: PathBuf,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(clap::Args)]
struct ValidateArgs {
    /// Directory holding the scenes.
    #[arg(long, default_value = "cases")]
    cases: PathBuf,
    /// Output directory: OUT/<scene> per run.
    #[arg(long, default_value = "runs/validate")]
    out: PathBuf,
    /// End time overriding the scenes' (quicker, less converged).
    #[arg(long)]
    until: Option<f64>,
    /// Analyse finished runs already in OUT instead of running them again.
    #[arg(long)]
    reuse: bool,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// The round 3-D set instead (jet_3d, plume_3d, stratified_plume_3d: sized for a GPU).
    #[arg(long = "3d")]
    round: bool,
    /// cpu, or gpu (the runs in f32 on the GPU; any adapter).
    #[arg(long, value_enum, default_value = "cpu")]
    backend: Backend,
    /// Pick the GPU adapter whose name contains this text.
    #[arg(long)]
    adapter: Option<String>,
    /// Precision of the CPU runs [default: f64].
    #[arg(long, value_enum)]
    precision: Option<Precision>,
}

fn main() -> ExitCode {
    quiet_headless_vulkan();
    let session = match plumesph::ranks::start() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    let ranks = plumesph::ranks::world();
    let result = main_inner();
    let code = match result {
        Ok(()) => ExitCode::SUCCESS,
        // A stop every rank found together: rank 0 has said why.
        Err(e) if e.downcast_ref::<plumesph::run::StoppedTogether>().is_some() => ExitCode::FAILURE,
        Err(e) if ranks.is_parallel() => {
            // This rank alone may have failed: the others would wait for it in the next collective.
            eprintln!("error on rank {} of {}: {e:#}", ranks.rank(), ranks.size());
            ranks.abort(1)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    };
    drop(session);
    code
}

/// On a machine without a desktop session, the Vulkan loader's Wayland probe prints "error:
/// XDG_RUNTIME_DIR is invalid or not set" (twice) before plumesph has picked a backend; a new user
/// reads that as plumesph failing. The probe only needs an absolute path to find no display server
/// quietly, so a headless process gets the temporary directory (nothing is created in it).
fn quiet_headless_vulkan() {
    let set = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| Path::new(&d).is_absolute());
    if !set {
        // SAFETY: the first thing main does, before any thread exists that could read the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
}

fn main_inner() -> Result<()> {
    let command = Cli::parse().command;
    let ranks = plumesph::ranks::world();
    if ranks.is_parallel() && !matches!(command, Command::Run(_)) {
        anyhow::bail!(
            "this command runs on one rank; of the commands, only `plumesph run` runs over several (mpirun -np {} plumesph run CASE): run it without mpirun",
            ranks.size()
        );
    }
    match command {
        Command::Run(args) => run_command(args),
        Command::VerifyTaylorGreen(args) => verify_taylor_green_command(args),
        Command::Compare(args) => compare_command(args),
        Command::Bench(args) => bench_command(args),
        Command::Sweep(args) => sweep_command(args),
        Command::Adapters => adapters_command(),
        Command::Check(args) => check_command(args),
        Command::Analyse(args) => analyse_command(args),
        Command::Stress(args) => stress_command(args),
        Command::Validate(args) => validate_command(args),
    }
}

fn run_command(args: RunArgs) -> Result<()> {
    let RunArgs { case, backend, adapter, out, until, steps, threads, restart, precision, overwrite, rebalance_above } =
        args;
    if let Some(r) = rebalance_above {
        anyhow::ensure!(
            r.is_finite() && r >= 1.0,
            "--rebalance-above {r}: give a ratio of at least 1 (1.10 by default)"
        );
    }
    if let Some(u) = until {
        anyhow::ensure!(u.is_finite() && u > 0.0, "--until {}: give a finite time > 0", plumesph::scene::Num(u));
    }
    anyhow::ensure!(steps != Some(0), "--steps 0: give at least 1 step (or leave --steps out to run to the end)");
    let scene = Case::load(&case)?;
    if let Some(u) = until {
        scene.check_end_time(u, "--until").map_err(anyhow::Error::msg)?;
    }
    if let Some(r) = &restart {
        // Before the adapters are probed: a mistyped path is the likeliest restart error.
        anyhow::ensure!(
            r.is_file(),
            "--restart {}: {}; give a snapshot of the run (its --out directory's snap_*.h5)",
            r.display(),
            if r.is_dir() {
                "is a directory"
            } else if r.exists() {
                "is not a regular file (a device, FIFO or socket)"
            } else {
                "no such file"
            }
        );
    }
    set_threads(threads)?;
    let out = out.unwrap_or_else(|| {
        PathBuf::from("runs").join(case.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "run".into()))
    });
    let mut opts = RunOptions::new(out);
    opts.until = until;
    opts.max_steps = steps;
    opts.restart = restart;
    opts.precision = precision.unwrap_or(Precision::F64);
    opts.precision_default = precision.is_none();
    opts.overwrite = overwrite;
    opts.rebalance_above = rebalance_above;
    let ranks = plumesph::ranks::world();
    let gpu_over_ranks = ranks.is_parallel() && matches!(backend, Backend::Gpu);
    opts.progress = ranks.is_root();
    opts.gpu = match (gpu_over_ranks, adapter.as_deref()) {
        // Each rank takes the GPU of its place on its node (Open MPI's local rank), unless told.
        (true, None) => {
            let local = plumesph::ranks::local_rank();
            let ctx = plumesph::gpu::GpuContext::for_local_rank(local)?;
            eprintln!("backend: gpu on {} (rank {}, local rank {local})", ctx.describe(), ranks.rank());
            Some(std::sync::Arc::new(ctx))
        }
        _ => choose_backend(backend, adapter.as_deref())?.map(std::sync::Arc::new),
    };
    let out = opts.out_dir.clone();
    let summary = run(&scene, &opts)?;
    if !plumesph::ranks::world().is_root() {
        return Ok(());
    }
    println!("{summary}");
    if let Some(last) = summary.last_snapshot {
        println!("last snapshot: {}", last.display());
    }
    if scene.source.is_some() {
        // The run succeeded whatever the analysis says: a failure is a warning.
        match plumesph::analyse::analyse(&out, &AnalyseOptions::default()) {
            Ok(a) => print!("analysis in {}:\n{a}", out.join("analysis").display()),
            Err(e) => eprintln!("warning: the analysis failed: {e:#}"),
        }
    }
    Ok(())
}

fn verify_taylor_green_command(args: VerifyTaylorGreenArgs) -> Result<()> {
    let VerifyTaylorGreenArgs { case, particles, threads, until } = args;
    anyhow::ensure!(particles >= 8, "--particles {particles}: give at least 8");
    if let Some(t) = until {
        anyhow::ensure!(t.is_finite() && t > 0.0, "--until {t}: give a positive time");
    }
    set_threads(threads)?;
    let text = plumesph::scene::read_case_file(&case).map_err(|e| anyhow::anyhow!("{}: {e}", case.display()))?;
    let base = Case::from_text(&case, &text)?;
    anyhow::ensure!(
        base.profile == plumesph::scene::ProfileKind::TaylorGreen,
        "{}: verify-taylor-green needs a Taylor-Green scene (initial.profile = \"taylor_green\"), such as cases/taylor_green_2d.toml",
        case.display()
    );
    let dx = (base.hi[0] - base.lo[0]) / particles as f64;
    let text = plumesph::scene::override_key(&text, "particles.spacing", toml::Value::Float(dx))
        .map_err(|e| anyhow::anyhow!("{}: {e}", case.display()))?;
    // The overridden text is rewritten: its line numbers are not the file's.
    let scene = Case::from_text(&case, &text).map_err(|mut e| {
        e.line = None;
        anyhow::anyhow!("--particles {particles} (dx = {dx:.4e}) makes an invalid scene: {e}")
    })?;
    plumesph::run::ensure_memory(&scene, 8, "lower --particles")?;
    let end = until.unwrap_or(scene.t_end);
    let steps = (end / 0.1).round().max(1.0) as usize;
    let times: Vec<f64> = (1..=steps).map(|k| end * k as f64 / steps as f64).collect();
    let rows = plumesph::commands::verify::taylor_green_errors(&scene, &times)
        .map_err(|b| anyhow::anyhow!("the run blew up: {b}"))?;
    println!(
        "| t | max-u error | L1 error of u | L1 error of |u| (PySPH's l1) | kinetic energy error (signed) |  ({particles}^2 particles, {})",
        case.display()
    );
    println!("|---|---|---|---|---|");
    for r in rows {
        println!(
            "| {:.1} | {:.4} | {:.4} | {:.4} | {:+.4} |",
            r.time, r.amplitude_error, r.l1_error, r.speed_l1_error, r.energy_error
        );
    }
    Ok(())
}

fn compare_command(args: CompareArgs) -> Result<()> {
    let CompareArgs { case, steps, adapter } = args;
    anyhow::ensure!(steps >= 1, "--steps {steps}: give at least 1 step to compare");
    anyhow::ensure!(
        steps as f64 <= plumesph::scene::MAX_STEPS,
        "--steps {steps}: more than {:.0e} steps cannot finish; give fewer (a few hundred show a difference)",
        plumesph::scene::MAX_STEPS
    );
    let scene = Case::load(&case)?;
    plumesph::run::ensure_memory(&scene, 4, "increase particles.spacing")?;
    let ctx = plumesph::gpu::GpuContext::new(adapter.as_deref())?;
    let d = match scene.dimension {
        2 => plumesph::gpu::compare::compare::<2>(&ctx, &scene, steps)?,
        _ => plumesph::gpu::compare::compare::<3>(&ctx, &scene, steps)?,
    };
    println!(
        "{} on {} against the CPU in f32, {} steps, largest differences:",
        case.display(),
        ctx.describe(),
        d.steps
    );
    println!("  position  {:.3e} dx", d.position);
    println!("  velocity  {:.3e} of the largest speed ({:.3e})", d.velocity, d.velocity_scale);
    println!("  density   {:.3e} rho0", d.density);
    for (name, diff) in &d.scalars {
        println!("  {name:<9} {diff:.3e} of its largest value");
    }
    println!(
        "  particles {} on the GPU, {} on the CPU, {} ids on one side only; injected {} / {}, removed {} / {}, entered {} / {}",
        d.particles.0,
        d.particles.1,
        d.unmatched,
        d.injected.0,
        d.injected.1,
        d.removed.0,
        d.removed.1,
        d.entered.0,
        d.entered.1
    );
    Ok(())
}

fn bench_command(args: BenchArgs) -> Result<()> {
    let BenchArgs {
        sizes,
        dims,
        backend,
        adapter,
        precision,
        steps,
        min_seconds,
        csv,
        threads,
        stages,
        savings,
        report,
        quick,
    } = args;
    set_threads(threads)?;
    if let Some(dir) = report {
        let opts = plumesph::commands::report::ReportOptions { dir, quick, adapter };
        let path = plumesph::commands::report::run(&opts)?;
        println!("device report: {}", path.display());
        return Ok(());
    }
    refuse_adapter_on_cpu(adapter.as_deref(), backend == plumesph::commands::bench::BenchBackend::Cpu)?;
    let mut opts = BenchOptions::new(backend, precision);
    opts.sizes = sizes;
    opts.dims = dims;
    opts.adapter = adapter;
    opts.steps = steps;
    opts.min_seconds = min_seconds;
    opts.stages = stages;
    // A CSV that cannot be written should fail now, not after the benchmark.
    if let Some(path) = &csv {
        anyhow::ensure!(
            !path.is_dir(),
            "--csv {}: is a directory; give a file name, e.g. {}",
            path.display(),
            path.join("bench.csv").display()
        );
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            anyhow::ensure!(
                parent.is_dir(),
                "--csv {}: the directory {} does not exist",
                path.display(),
                parent.display()
            );
        }
    }
    if let Some(scene) = savings {
        return plumesph::commands::savings::run(&Case::load(&scene)?, &opts, &mut std::io::stdout());
    }
    let rows = plumesph::commands::bench::run(&opts, &mut std::io::stdout())?;
    plumesph::commands::bench::write_stages(&mut std::io::stdout(), &rows, opts.steps)?;
    if let Some(path) = csv {
        plumesph::commands::bench::write_csv(&path, &rows)?;
    }
    anyhow::ensure!(!rows.is_empty(), "no case was measured (see the messages above)");
    Ok(())
}

fn sweep_command(args: SweepArgs) -> Result<()> {
    let SweepArgs { sweep, out, jobs, threads, adapter } = args;
    set_threads(threads)?;
    let sw = plumesph::commands::sweep::Sweep::load(&sweep)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs/sweep").join(&sw.name));
    let opts = plumesph::commands::sweep::SweepOptions { out: out.clone(), jobs, progress: true, adapter };
    let report = plumesph::commands::sweep::run(&sw, &opts)?;
    println!("{} variants: {} ran, {} already done", report.outcomes.len(), report.ran, report.skipped);
    for (label, order, n) in &report.orders {
        println!("observed order with resolution ({label}, {n} runs): {order:.2}");
    }
    for f in &report.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn adapters_command() -> Result<()> {
    let all = plumesph::gpu::context::adapters();
    if all.is_empty() {
        println!("no GPU adapter found (for the software adapter: apt-get install mesa-vulkan-drivers)");
    }
    for (a, limits) in all {
        let binding = limits.max_storage_buffer_binding_size;
        println!(
            "{} | {:?} | {:?} | driver {} {} | {:.0} MiB per storage binding: up to {} particle slots ({} with particle shifting)",
            a.name,
            a.backend,
            a.device_type,
            a.driver,
            a.driver_info,
            binding as f64 / 1048576.0,
            binding / plumesph::step::resources::GPU_VEC4_BYTES,
            binding / (5 * plumesph::step::resources::GPU_VEC4_BYTES)
        );
    }
    Ok(())
}

fn check_command(args: CheckArgs) -> Result<()> {
    let CheckArgs { case, plan } = args;
    let scene = Case::load(&case)?;
    print!("{}", plumesph::commands::check::report(&scene));
    if plan {
        print!("{}", plumesph::step::resources::report(&scene));
    }
    Ok(())
}

fn analyse_command(args: AnalyseArgs) -> Result<()> {
    let AnalyseArgs { run_dir, from, to, out, pictures, fit_range, mtt_alpha, no_plots, forces } = args;
    let fit_range = match fit_range.as_deref() {
        None => None,
        Some([z0, z1]) => Some((*z0, *z1)),
        Some(v) => anyhow::bail!("--fit-range takes two heights z0,z1, not {}", v.len()),
    };
    let opts = AnalyseOptions {
        from,
        to,
        out_dir: out,
        pictures,
        fit_range,
        mtt_alpha,
        plots: !no_plots,
        forces,
        ..Default::default()
    };
    let summary = plumesph::analyse::analyse(&run_dir, &opts)?;
    print!("{summary}");
    println!(
        "wrote {} files to {}",
        summary.files.len(),
        opts.out_dir.unwrap_or_else(|| run_dir.join("analysis")).display()
    );
    Ok(())
}

fn stress_command(args: StressArgs) -> Result<()> {
    let StressArgs { long, backend, adapter, only, set, unset, cases, out, threads } = args;
    set_threads(threads)?;
    refuse_adapter_on_cpu(adapter.as_deref(), backend == plumesph::commands::stress::StressBackend::Cpu)?;
    let mut overrides: Vec<(String, Option<toml::Value>)> = unset.into_iter().map(|k| (k, None)).collect();
    overrides.extend(set.into_iter().map(|(k, v)| (k, Some(v))));
    let opts =
        plumesph::commands::stress::StressOptions { cases, out: out.clone(), long, backend, adapter, only, overrides };
    let results = plumesph::commands::stress::run(&opts, &mut std::io::stderr())?;
    let table = plumesph::commands::stress::markdown(&results);
    print!("{table}");
    std::fs::write(out.join("stress.md"), &table)
        .with_context(|| format!("cannot write {}", out.join("stress.md").display()))?;
    let failed: Vec<&str> = results.iter().filter(|r| !r.passed()).map(|r| r.name).collect();
    anyhow::ensure!(failed.is_empty(), "{} stress case(s) failed: {}", failed.len(), failed.join(", "));
    Ok(())
}

fn validate_command(args: ValidateArgs) -> Result<()> {
    let ValidateArgs { cases, out, until, reuse, threads, round, backend, adapter, precision } = args;
    if let Some(u) = until {
        anyhow::ensure!(u.is_finite() && u > 0.0, "--until {}: give a finite time > 0", plumesph::scene::Num(u));
    }
    anyhow::ensure!(
        !(backend == Backend::Gpu && precision == Some(Precision::F64)),
        "--precision f64 with --backend gpu: the GPU runs f32; drop --precision or give --backend cpu"
    );
    set_threads(threads)?;
    let gpu = choose_backend(backend, adapter.as_deref())?.map(std::sync::Arc::new);
    let opts = plumesph::commands::validate::ValidateOptions {
        cases,
        out: out.clone(),
        until,
        reuse,
        progress: true,
        round,
        gpu,
        precision: precision.unwrap_or(Precision::F64),
    };
    let report = plumesph::commands::validate::validate(&opts)?;
    print!("{}", report.markdown());
    println!("table written to {}", out.join("validation.md").display());
    let failed = report.failed();
    if failed.is_empty() {
        return Ok(());
    }
    let mut scenes: Vec<&str> = failed.iter().map(|c| c.scene).collect();
    scenes.dedup();
    for s in &scenes {
        eprintln!("{s}: reproduce with: {}", report.command(s).unwrap_or("?"));
    }
    anyhow::bail!("{} check(s) failed ({})", failed.len(), scenes.join(", "))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Backend {
    Cpu,
    Gpu,
    Auto,
}

/// The GPU device to run on, or None for the CPU; says which it took and why.
/// `--adapter` with the CPU backend would be ignored: say so instead.
fn refuse_adapter_on_cpu(adapter: Option<&str>, cpu_only: bool) -> Result<()> {
    anyhow::ensure!(
        adapter.is_none() || !cpu_only,
        "--adapter {:?} picks a GPU adapter, but --backend cpu runs no GPU; drop --adapter or give --backend gpu",
        adapter.unwrap_or_default()
    );
    Ok(())
}

fn choose_backend(backend: Backend, adapter: Option<&str>) -> Result<Option<plumesph::gpu::GpuContext>> {
    use plumesph::gpu::GpuContext;
    match backend {
        Backend::Cpu => {
            refuse_adapter_on_cpu(adapter, true)?;
            eprintln!("backend: cpu (asked for)");
            Ok(None)
        }
        Backend::Gpu => {
            let ctx = GpuContext::new(adapter)?;
            eprintln!("backend: gpu on {} (asked for)", ctx.describe());
            Ok(Some(ctx))
        }
        Backend::Auto if plumesph::ranks::world().is_parallel() => {
            refuse_adapter_on_cpu(adapter, false)?;
            Ok(None)
        }
        Backend::Auto => {
            let hardware =
                |t: wgpu::DeviceType| matches!(t, wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu);
            let pick = match adapter {
                Some(name) => Some(name.to_string()),
                None => plumesph::gpu::context::adapters()
                    .into_iter()
                    .find(|(a, _)| hardware(a.device_type))
                    .map(|(a, _)| a.name),
            };
            match pick {
                Some(name) => {
                    let ctx = GpuContext::new(Some(&name))?;
                    eprintln!("backend: gpu on {} (a GPU adapter was found)", ctx.describe());
                    Ok(Some(ctx))
                }
                None => {
                    eprintln!(
                        "backend: cpu (no hardware GPU found; the software adapter is slower than the CPU path: --backend gpu runs on it anyway)"
                    );
                    Ok(None)
                }
            }
        }
    }
}

/// More threads than this many per core only add switching (and thousands of them hang the start).
const THREADS_PER_CORE: usize = 4;

fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        anyhow::ensure!(n > 0, "--threads 0: give at least 1");
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        let most = THREADS_PER_CORE * cores;
        anyhow::ensure!(
            n <= most,
            "--threads {n}: this machine has {cores} cores; give at most {most} ({THREADS_PER_CORE} per core), or leave it out for one per core"
        );
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("cannot start the thread pool")?;
    }
    Ok(())
}
