//! `plumesph compare`: one scene on both backends, the same steps, the largest differences per field.
//! The CPU side runs in f32 so that the figures measure the GPU code, not the precision.

use super::GpuContext;
use super::solver::GpuSolver;
use crate::cpu::Solver;
use crate::init::initial_particles;
use crate::output::Snapshot;
use crate::scene::Case;
use anyhow::Result;
use std::collections::HashMap;

/// Largest differences after the steps, each on the scale given.
#[derive(Clone, Debug)]
pub struct Differences {
    pub steps: usize,
    /// |x_gpu - x_cpu| / dx (periodic images taken into account).
    pub position: f64,
    /// |u_gpu - u_cpu| / max |u_cpu| (or / c0 when the fluid is at rest).
    pub velocity: f64,
    /// |rho_gpu - rho_cpu| / rho0.
    pub density: f64,
    /// The speed the velocity difference is measured on.
    pub velocity_scale: f64,
    /// Per transported scalar (buoyancy, tracer): |phi_gpu - phi_cpu| / max |phi_cpu| (1 if that is 0).
    pub scalars: Vec<(String, f64)>,
    /// Particles on the GPU and on the CPU, and ids found on one side only.
    pub particles: (usize, usize),
    pub unmatched: usize,
    /// Injected, removed and entered (through an outlet) counts, GPU and CPU.
    pub injected: (u64, u64),
    pub removed: (u64, u64),
    pub entered: (u64, u64),
}

/// Runs `steps` steps of the scene on both backends (the CPU's time step for both).
pub fn compare<const D: usize>(ctx: &GpuContext, case: &Case, steps: usize) -> Result<Differences> {
    let mut cpu = Solver::<f32, D>::new(case, initial_particles::<f32, D>(case))
        .map_err(|b| anyhow::anyhow!("{}: the initial state fails the guard: {b}", case.path.display()))?;
    let mut gpu = GpuSolver::<D>::from_cpu(ctx, &cpu)?;
    for _ in 0..steps {
        let dt = cpu.dt;
        cpu.advance(dt).map_err(|b| anyhow::anyhow!("the CPU run stopped: {b}"))?;
        gpu.advance(dt)?.map_err(|b| anyhow::anyhow!("the GPU run stopped: {b}"))?;
    }
    Ok(differences::<D>(case, &gpu.snapshot()?, &cpu.snapshot(), steps))
}

/// For each CPU particle, the GPU snapshot's slot of the particle with its id, if any.
fn matched_slots(gpu: &Snapshot, cpu: &Snapshot) -> Vec<Option<usize>> {
    let slot_of: HashMap<u64, usize> = gpu.id.iter().enumerate().map(|(slot, &i)| (i, slot)).collect();
    cpu.id.iter().map(|i| slot_of.get(i).copied()).collect()
}

/// A difference of coordinate `k`, periodic images taken into account.
fn position_difference(case: &Case, k: usize, d: f64) -> f64 {
    if case.periodic[k] {
        let l = case.hi[k] - case.lo[k];
        d - l * (d / l).round()
    } else {
        d
    }
}

/// The largest difference of every field of two snapshots of one scene, particles matched by id, each
/// relative to the field's largest magnitude on the CPU, or to the floor `floors` gives that field
/// where it is larger (positions: to dx, periodic images taken into account); and the count of
/// particles found on one side only, or with another kind.
pub fn field_differences(
    case: &Case,
    gpu: &Snapshot,
    cpu: &Snapshot,
    floors: &[(&str, f64)],
) -> (Vec<(String, f64)>, usize) {
    let slots = matched_slots(gpu, cpu);
    let mismatched = (0..cpu.len()).filter(|&i| slots[i].is_none_or(|s| gpu.kind[s] != cpu.kind[i])).count()
        + gpu.len().saturating_sub(cpu.len());
    let mut out = Vec::new();
    for f in &cpu.fields {
        let Some(g) = gpu.field(&f.name) else { continue };
        let c = f.components;
        let scale = if f.name == "position" {
            case.dx
        } else {
            let floor = floors.iter().find(|(name, _)| *name == f.name).map_or(0.0, |&(_, v)| v);
            let top = f.data.iter().fold(floor, |m, x| m.max(x.abs()));
            if top > 0.0 { top } else { 1.0 }
        };
        let mut worst = 0.0f64;
        for (i, slot) in slots.iter().enumerate() {
            let Some(s) = *slot else { continue };
            for k in 0..c {
                let mut d = g.data[s * c + k] - f.data[i * c + k];
                if f.name == "position" {
                    d = position_difference(case, k, d);
                }
                worst = worst.max(d.abs() / scale);
            }
        }
        out.push((f.name.clone(), worst));
    }
    (out, mismatched)
}

/// The largest differences between two snapshots of one scene, particles matched by id.
pub fn differences<const D: usize>(case: &Case, gpu: &Snapshot, cpu: &Snapshot, steps: usize) -> Differences {
    let slots = matched_slots(gpu, cpu);
    let field = |s: &'_ Snapshot, name: &str| s.field(name).map(|f| f.data.clone()).unwrap_or_default();
    let (gx, cx) = (field(gpu, "position"), field(cpu, "position"));
    let (gu, cu) = (field(gpu, "velocity"), field(cpu, "velocity"));
    let (gr, cr) = (field(gpu, "density"), field(cpu, "density"));
    let speed =
        (0..cpu.len()).map(|i| (0..D).map(|k| cu[i * D + k] * cu[i * D + k]).sum::<f64>().sqrt()).fold(0.0, f64::max);
    let scale = if speed > 0.0 { speed } else { case.c0 };
    let counter = |s: &Snapshot, name: &str| s.counter(name).unwrap_or(0);
    let mut d = Differences {
        steps,
        position: 0.0,
        velocity: 0.0,
        density: 0.0,
        velocity_scale: scale,
        scalars: Vec::new(),
        particles: (gpu.len(), cpu.len()),
        unmatched: 0,
        injected: (counter(gpu, "injected"), counter(cpu, "injected")),
        removed: (counter(gpu, "removed"), counter(cpu, "removed")),
        entered: (counter(gpu, "entered"), counter(cpu, "entered")),
    };
    let scalar_names: Vec<&str> = ["buoyancy", "tracer"].into_iter().filter(|n| cpu.field(n).is_some()).collect();
    let scalars: Vec<(Vec<f64>, Vec<f64>, f64)> = scalar_names
        .iter()
        .map(|n| {
            let c = field(cpu, n);
            let top = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            (field(gpu, n), c, if top > 0.0 { top } else { 1.0 })
        })
        .collect();
    let mut scalar_diff = vec![0.0f64; scalars.len()];
    let mut matched = 0;
    for (i, slot) in slots.iter().enumerate() {
        let Some(s) = *slot else { continue };
        matched += 1;
        for k in 0..D {
            let dx = position_difference(case, k, gx[s * D + k] - cx[i * D + k]);
            d.position = d.position.max(dx.abs() / case.dx);
            d.velocity = d.velocity.max((gu[s * D + k] - cu[i * D + k]).abs() / scale);
        }
        d.density = d.density.max((gr[s] - cr[i]).abs() / case.rho0);
        for (m, (g, c, top)) in scalar_diff.iter_mut().zip(&scalars) {
            if let (Some(a), Some(b)) = (g.get(s), c.get(i)) {
                *m = m.max((a - b).abs() / top);
            }
        }
    }
    d.unmatched = (cpu.len() - matched) + (gpu.len() - matched);
    d.scalars = scalar_names.iter().map(|n| n.to_string()).zip(scalar_diff).collect();
    d
}
