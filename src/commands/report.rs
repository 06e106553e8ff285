//! `plumesph bench --report DIR`: the one-shot device report, for the day a GPU is lent. One command
//! writes DIR/report.md and its CSVs: the adapter and driver; throughput and bytes per particle of both
//! paths in 2-D and 3-D with the GPU/CPU ratio, and of the GPU alone at the largest sizes that fit;
//! where a step's time goes (`--stages`); `compare` on the 3-D jet and plume; and a timed stretch of
//! the 3-D plume scene. `--quick` is the same at sizes lavapipe runs in seconds (the test suite runs
//! it, so the report keeps working where no GPU is).

use super::bench::{self, BenchOptions, Row};
use crate::gpu::GpuContext;
use crate::gpu::compare::compare;
use crate::gpu::solver::GpuSolver;
use crate::run::Precision;
use crate::scene::Case;
use crate::step::Stepper;
use anyhow::{Context, Result, ensure};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub struct ReportOptions {
    pub dir: PathBuf,
    pub quick: bool,
    pub adapter: Option<String>,
}

/// The sizes of each part: the full report is meant to finish in under 8 minutes on a workstation
/// GPU beside a 16-core CPU (an estimate: it has not run on one yet); the quick one in seconds on
/// lavapipe and 2 cores.
struct Sizes {
    both: Vec<usize>,
    gpu_only: Vec<usize>,
    stages: usize,
    compare_steps: usize,
    plume_scene: &'static str,
    plume_steps: u64,
    plume_seconds: f64,
    min_seconds: f64,
}

impl Sizes {
    fn of(quick: bool) -> Sizes {
        if quick {
            Sizes {
                both: vec![10_000],
                gpu_only: vec![],
                stages: 10_000,
                compare_steps: 3,
                plume_scene: "cases/plume_3d_quick.toml",
                plume_steps: 3,
                plume_seconds: 5.0,
                min_seconds: 0.0,
            }
        } else {
            Sizes {
                both: vec![100_000, 1_000_000],
                // The bench skips, with a message, a size whose buffers exceed the adapter's limits.
                gpu_only: vec![10_000_000, 30_000_000, 100_000_000],
                stages: 1_000_000,
                compare_steps: 300,
                plume_scene: "cases/plume_3d.toml",
                plume_steps: 2_000,
                plume_seconds: 60.0,
                min_seconds: 1.0,
            }
        }
    }
}

/// Writes the report and returns the path of report.md.
pub fn run(opts: &ReportOptions) -> Result<PathBuf> {
    std::fs::create_dir_all(&opts.dir).with_context(|| format!("--report {}: cannot create it", opts.dir.display()))?;
    let ctx = GpuContext::new(opts.adapter.as_deref()).context("the device report needs a GPU adapter")?;
    let sizes = Sizes::of(opts.quick);
    let started = Instant::now();
    let mut md = Vec::new();
    let i = &ctx.info;
    writeln!(md, "# plumesph device report{}\n", if opts.quick { " (--quick)" } else { "" })?;
    writeln!(md, "- plumesph {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(
        md,
        "- adapter: {} ({:?}, {:?}), vendor {:#x}, device {:#x}",
        i.name, i.backend, i.device_type, i.vendor, i.device
    )?;
    writeln!(md, "- driver: {} {}", i.driver, i.driver_info)?;
    writeln!(md, "- CPU threads: {}", rayon::current_num_threads())?;
    writeln!(md, "- largest storage binding: {} B", ctx.limits.max_storage_buffer_binding_size)?;

    let bench_opts = |sizes_asked: &[usize], cpu: Vec<Precision>, stages: bool| BenchOptions {
        sizes: sizes_asked.to_vec(),
        dims: vec![2, 3],
        cpu,
        gpu: true,
        adapter: opts.adapter.clone(),
        steps: 5,
        min_seconds: sizes.min_seconds,
        stages,
    };
    section(&mut md, "Throughput, both paths (`plumesph bench`)")?;
    let mut rows = bench::run(&bench_opts(&sizes.both, vec![Precision::F64, Precision::F32], false), &mut md)?;
    if !sizes.gpu_only.is_empty() {
        section(&mut md, "Throughput of the GPU at the largest sizes that fit")?;
        rows.extend(bench::run(&bench_opts(&sizes.gpu_only, vec![], false), &mut md)?);
    }
    bench::write_csv(&opts.dir.join("throughput.csv"), &rows)?;

    section(&mut md, "Where a GPU step's time goes (`plumesph bench --stages`)")?;
    let stage_opts = bench_opts(&[sizes.stages], vec![], true);
    let staged = bench::run(&stage_opts, &mut md)?;
    bench::write_stages(&mut md, &staged, stage_opts.steps)?;
    write_stages_csv(&opts.dir.join("stages.csv"), &staged)?;

    section(&mut md, "GPU against CPU f32 (`plumesph compare`)")?;
    writeln!(md, "| scene | steps | position / dx | velocity | density / rho0 | particles (GPU, CPU) | unmatched |")?;
    writeln!(md, "|---|---|---|---|---|---|---|")?;
    let mut csv = String::from("scene,steps,position,velocity,density,gpu_particles,cpu_particles,unmatched\n");
    for scene in ["cases/jet_3d_quick.toml", "cases/plume_3d_quick.toml"] {
        let case = Case::load(Path::new(scene))?;
        let d = compare::<3>(&ctx, &case, sizes.compare_steps)?;
        writeln!(
            md,
            "| {scene} | {} | {:.2e} | {:.2e} | {:.2e} | {}, {} | {} |",
            d.steps, d.position, d.velocity, d.density, d.particles.0, d.particles.1, d.unmatched
        )?;
        csv += &format!(
            "{scene},{},{:e},{:e},{:e},{},{},{}\n",
            d.steps, d.position, d.velocity, d.density, d.particles.0, d.particles.1, d.unmatched
        );
    }
    write(&opts.dir.join("compare.csv"), &csv)?;

    section(&mut md, &format!("A timed stretch of {}", sizes.plume_scene))?;
    let case = Case::load(Path::new(sizes.plume_scene))?;
    let particles = crate::init::initial_particles::<f32, 3>(&case);
    let mut solver = GpuSolver::<3>::new(&ctx, &case, particles, case.t_end)?;
    let wall = Instant::now();
    let mut particle_steps = 0.0;
    while solver.step < sizes.plume_steps && wall.elapsed().as_secs_f64() < sizes.plume_seconds {
        // Batches of steps, as a run takes them (the device times them, the host reads back behind).
        let batch = (sizes.plume_steps - solver.step).min(20);
        particle_steps += (batch * solver.particles() as u64) as f64;
        bench::advance_steps(&mut solver, batch).with_context(|| sizes.plume_scene.to_string())?;
    }
    let seconds = wall.elapsed().as_secs_f64();
    writeln!(
        md,
        "{} steps to t = {:.4e} in {seconds:.1} s: {:.3} ms/step, {:.3e} particle-steps/s, {} particles at the end",
        solver.step,
        solver.time,
        1e3 * seconds / solver.step.max(1) as f64,
        particle_steps / seconds,
        solver.particles()
    )?;
    write(
        &opts.dir.join("plume.csv"),
        &format!(
            "scene,steps,time,seconds,particle_steps_per_second,particles\n{},{},{:e},{seconds:.3},{:e},{}\n",
            sizes.plume_scene,
            solver.step,
            solver.time,
            particle_steps / seconds,
            solver.particles()
        ),
    )?;
    writeln!(md, "\nThe report took {:.0} s.", started.elapsed().as_secs_f64())?;
    let path = opts.dir.join("report.md");
    write(&path, std::str::from_utf8(&md)?)?;
    Ok(path)
}

fn section(md: &mut Vec<u8>, title: &str) -> Result<()> {
    Ok(writeln!(md, "\n## {title}\n")?)
}

fn write(path: &Path, text: &str) -> Result<()> {
    crate::output::snapshot::write_atomic(path, |tmp| Ok(std::fs::write(tmp, text)?))
        .with_context(|| format!("cannot write {}", path.display()))
}

fn write_stages_csv(path: &Path, rows: &[Row]) -> Result<()> {
    ensure!(rows.iter().any(|r| !r.stages.is_empty()), "no stage was timed");
    let mut text = String::from("dimension,particles,stage,ms_per_step,timed_by\n");
    for row in rows {
        for (stage, seconds) in &row.stages {
            let by = &row.stage_timing;
            text += &format!("{},{},{stage},{:.6},\"{by}\"\n", row.dimension, row.particles, 1e3 * seconds);
        }
    }
    write(path, &text)
}
