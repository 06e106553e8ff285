//! `plumesph bench --savings CASE`: what simulating only a scene's effects saves. The scene is timed
//! as it is and with every other physical effect switched on but zero (buoyancy with N = 0 and b = 0,
//! a tracer, viscosity nu = 0, artificial viscosity alpha = beta = 0, a zero body force): the same
//! flow, computed by the general solver a code without a run plan would run. Particle shifting and
//! density diffusion are remedies whose size cannot be zero (the scene checks refuse a zero
//! coefficient), so they stay as the scene has them.

use crate::commands::bench::{BenchOptions, measure_cpu, measure_gpu};
use crate::gpu::GpuContext;
use crate::run::Precision;
use crate::scene::{Case, override_key};
use anyhow::{Context, Result};
use std::io::Write;
use toml::Value;

/// The scene with every zero-able effect it lacks switched on but zero.
pub fn all_effects_on_but_zero(case: &Case) -> Result<Case> {
    let e = &case.effects;
    let mut text = case.text.clone();
    let mut set = |key: &str, value: Value| -> Result<()> {
        text = override_key(&text, key, value).map_err(|m| anyhow::anyhow!("{key}: {m}"))?;
        Ok(())
    };
    if e.buoyancy.is_none() {
        set("effects.buoyancy.stratification", Value::Float(0.0))?;
    }
    if e.tracer.is_none() {
        set("effects.tracer", Value::Table(toml::Table::new()))?;
    }
    if e.viscosity.is_none() {
        set("effects.viscosity.nu", Value::Float(0.0))?;
    }
    if e.artificial_viscosity.is_none() {
        set("effects.artificial_viscosity.alpha", Value::Float(0.0))?;
        set("effects.artificial_viscosity.beta", Value::Float(0.0))?;
    }
    if e.body_force.is_none() {
        set("effects.body_force.acceleration", Value::Array(vec![Value::Float(0.0); case.dimension]))?;
    }
    Case::from_text(&case.path, &text).with_context(|| "the scene with every effect on but zero")
}

/// Times both variants on each backend of the options and prints the table of time per step and
/// bytes per particle, with the saving of the scene's own plan.
pub fn run(case: &Case, opts: &BenchOptions, out: &mut dyn Write) -> Result<()> {
    let all = all_effects_on_but_zero(case)?;
    let gpu = if opts.gpu { Some(GpuContext::new(opts.adapter.as_deref())?) } else { None };
    writeln!(out, "plumesph bench --savings {}: {} CPU threads\n", case.path.display(), rayon::current_num_threads())?;
    let stages = |c: &Case| crate::step::Plan::of(c).describe(c).join("; ");
    writeln!(out, "only its effects: {}", stages(case))?;
    writeln!(out, "every effect on but zero: {}\n", stages(&all))?;
    writeln!(
        out,
        "| backend | particles | only its effects ms/step | all on ms/step | time saved | only its effects B/particle | all on B/particle | memory saved |"
    )?;
    writeln!(out, "|---|---|---|---|---|---|---|---|")?;
    let mut pairs = Vec::new();
    for &p in &opts.cpu {
        let measure = |c: &Case| match (c.dimension, p) {
            (2, Precision::F64) => measure_cpu::<f64, 2>(c, opts),
            (2, Precision::F32) => measure_cpu::<f32, 2>(c, opts),
            (_, Precision::F64) => measure_cpu::<f64, 3>(c, opts),
            (_, Precision::F32) => measure_cpu::<f32, 3>(c, opts),
        };
        pairs.push((measure(case)?, measure(&all)?));
    }
    if let Some(ctx) = &gpu {
        let measure = |c: &Case| match c.dimension {
            2 => measure_gpu::<2>(ctx, c, opts),
            _ => measure_gpu::<3>(ctx, c, opts),
        };
        pairs.push((measure(case)?, measure(&all)?));
    }
    for (only, every) in &pairs {
        writeln!(
            out,
            "| {} | {} | {:.3} | {:.3} | {:.0} % | {:.1} | {:.1} | {:.0} % |",
            only.backend,
            only.particles,
            1e3 * only.median_seconds,
            1e3 * every.median_seconds,
            100.0 * (1.0 - only.median_seconds / every.median_seconds),
            only.bytes_per_particle,
            every.bytes_per_particle,
            100.0 * (1.0 - only.bytes_per_particle / every.bytes_per_particle)
        )?;
        out.flush()?;
    }
    Ok(())
}
