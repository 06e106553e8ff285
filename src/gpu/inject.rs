//! Hosts of stages `inject` and `remove` (shaders/inject.wgsl; CPU twin src/cpu/inject.rs): the
//! source's inflow buffer and the open top, on particle buffers of a fixed number of slots. The run's
//! counters (next id, injected, removed, live particles, slots needed) stay in a GPU buffer; the
//! control stage copies them into its read-back each step.

use super::GpuContext;
use super::dispatch::Dispatch;
use super::scan::GpuScan;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct InjectUniform {
    inflow: Vec4,
    scalars: Vec4,
    counts: UVec4,
    top: Vec4,
    ambient: Vec4,
}

/// The unit of the GPU's mass tallies: 2^-20 of the largest initial particle mass, so that a
/// particle's mass rounds to 2^-21 of itself and 2^44 particles' worth fit in 64 bits.
pub fn mass_unit(largest_mass: f64) -> f64 {
    largest_mass * (-20f64).exp2()
}

/// A mass tally from the counters (low word at `at`), in mass units.
pub fn mass_tally(counters: &[u32], at: usize, unit: f64) -> f64 {
    ((counters[at + 1] as u64) << 32 | counters[at] as u64) as f64 * unit
}

/// The counters' words for a mass (rounded to the unit).
pub fn mass_words(mass: f64, unit: f64) -> [u32; 2] {
    let q = (mass / unit).round() as u64;
    [q as u32, (q >> 32) as u32]
}

/// The ambient's law as common/ambient.wgsl takes it, from `cpu::ambient::AmbientDensity::power_law`.
pub fn ambient_law([k, surface, e]: [f64; 3]) -> Vec4 {
    Vec4::new(k as f32, surface as f32, e as f32, (e == 1.0 || k == 0.0) as u32 as f32)
}

/// The buffers the stages rewrite.
pub struct InjectBuffers<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
    pub id: &'a wgpu::Buffer,
    /// The scalars (vec4 per slot), when the particles carry any.
    pub scal: Option<&'a wgpu::Buffer>,
    pub counters: &'a wgpu::Buffer,
}

/// The scene's inflow buffer as the GPU sees it.
pub struct InflowSpec {
    pub base_top: f32,
    pub depth: f32,
    pub speed: f32,
    pub rho0: f32,
    /// The ambient density's power law (k, surface, e) (`cpu::ambient::AmbientDensity::power_law`).
    pub ambient: [f64; 3],
    pub scalars: [f32; 2],
    pub first_id: u32,
    pub particles: u32,
}

pub struct GpuInject {
    mark: Dispatch,
    scan: GpuScan,
    inject: Dispatch,
    tally: Dispatch,
    buffers: Vec<wgpu::Buffer>,
}

pub struct GpuRemove {
    remove: Dispatch,
    _params: wgpu::Buffer,
}

fn uniform(slots: u32, vertical: u32, inflow: Option<&InflowSpec>, top: f32, unit: f64) -> InjectUniform {
    let (inflow, scalars, first, count, ambient) = match inflow {
        Some(s) => (
            Vec4::new(s.base_top, s.depth, s.speed, s.rho0),
            Vec4::new(s.scalars[0], s.scalars[1], 0.0, 0.0),
            s.first_id,
            s.particles,
            ambient_law(s.ambient),
        ),
        None => (Vec4::ZERO, Vec4::ZERO, 0, 0, Vec4::ZERO),
    };
    InjectUniform {
        inflow,
        scalars,
        counts: UVec4::new(slots, first, count, vertical),
        top: Vec4::new(top, (1.0 / unit) as f32, 0.0, 0.0),
        ambient,
    }
}

impl GpuInject {
    pub fn new(
        ctx: &GpuContext,
        slots: u32,
        vertical: u32,
        spec: &InflowSpec,
        unit: f64,
        b: &InjectBuffers<'_>,
    ) -> Result<GpuInject> {
        let params = ctx.uniform("inject params", &uniform(slots, vertical, Some(spec), 0.0, unit));
        let flags = ctx.storage_buffer("inflow flags", spec.particles as u64 * 4);
        let rank = ctx.storage_buffer("inflow ranks", (spec.particles as u64 + 1) * 4);
        let scan = GpuScan::new(ctx, &flags, &rank, spec.particles)?;
        let placeholder = ctx.storage_buffer("no scalars", 16);
        let scal = b.scal.unwrap_or(&placeholder);
        let mark = Dispatch::entry(
            ctx,
            "inject",
            "mark",
            &[(0, &params), (1, b.pos), (2, b.vel), (3, b.pred), (4, b.kind), (5, b.id), (6, &flags), (8, b.counters)],
            slots,
            &[],
        )?;
        let constants = [("SCALARS", if b.scal.is_some() { 1.0 } else { 0.0 })];
        let inject = Dispatch::entry(
            ctx,
            "inject",
            "inject",
            &[
                (0, &params),
                (1, b.pos),
                (2, b.vel),
                (3, b.pred),
                (4, b.kind),
                (5, b.id),
                (7, &rank),
                (8, b.counters),
                (9, scal),
            ],
            slots,
            &constants,
        )?;
        let tally = Dispatch::entry(ctx, "inject", "tally", &[(0, &params), (7, &rank), (8, b.counters)], 1, &[])?
            .with_groups((1, 1));
        Ok(GpuInject { mark, scan, inject, tally, buffers: vec![params, flags, rank, placeholder] })
    }

    /// Bytes of the buffers this stage allocated (flags, ranks and the scan's levels).
    pub fn bytes(&self) -> u64 {
        self.buffers.iter().map(wgpu::Buffer::size).sum::<u64>() + self.scan.bytes()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.mark.record_pass(encoder, "inject: mark");
        self.scan.record(encoder);
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("inject"), timestamp_writes: None });
        self.inject.record(&mut pass);
        drop(pass);
        self.tally.record_pass(encoder, "inject: tally");
    }
}

impl GpuRemove {
    pub fn new(
        ctx: &GpuContext,
        slots: u32,
        vertical: u32,
        top: f32,
        unit: f64,
        b: &InjectBuffers<'_>,
    ) -> Result<GpuRemove> {
        let params = ctx.uniform("remove params", &uniform(slots, vertical, None, top, unit));
        let remove = Dispatch::entry(
            ctx,
            "inject",
            "remove",
            &[(0, &params), (1, b.pos), (4, b.kind), (8, b.counters)],
            slots,
            &[],
        )?;
        Ok(GpuRemove { remove, _params: params })
    }

    pub fn bytes(&self) -> u64 {
        self._params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.remove.record_pass(encoder, "remove");
    }
}
