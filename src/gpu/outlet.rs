//! Host of stages `outlet_transfer` and `outlet` (shaders/outlet.wgsl; CPU twin src/cpu/outlet.rs):
//! the buffer under an open top. The transfer lists the step's crossings (buffer particles that
//! descended out of it) in a short list sized to the buffer, so that ranking them by id costs the list's
//! length squared, not the particle count.

use super::GpuContext;
use super::dispatch::Dispatch;
use super::grid::GridUniform;
use super::inject::InjectBuffers;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct OutletUniform {
    /// The kernel (shaders/common/kernel.wgsl): h, 1/h, sigma/h^d, sigma/h^(d+2); (2h)^2.
    h: Vec4,
    support: Vec4,
    layer: Vec4,
    ambient: Vec4,
    counts: UVec4,
    tally: Vec4,
}

/// The outlet as the GPU sees it.
pub struct OutletSpec {
    pub bottom: f32,
    pub depth: f32,
    pub sample_height: f32,
    pub rho0: f32,
    /// The ambient density's power law (k, surface, e) (`cpu::ambient::AmbientDensity::power_law`).
    pub ambient: [f64; 3],
    /// h, 1/h, sigma/h^d, sigma/h^(d+2), as the rates pass takes them.
    pub kernel: Vec4,
    /// Room in the crossing list: more crossings in one step stop the run.
    pub list: u32,
    /// No replacement is made closer than this to a buffer particle (src/cpu/outlet.rs).
    pub clearance_sq: f32,
}

/// The particle buffers the stages read and rewrite (those injection uses), and the cell starts for
/// the fluid's velocity below the buffer.
pub struct OutletBuffers<'a> {
    pub particles: &'a InjectBuffers<'a>,
    pub start: &'a wgpu::Buffer,
}

pub struct GpuOutlet {
    transfer: Dispatch,
    spawn: Dispatch,
    tally: Dispatch,
    outlet: Dispatch,
    buffers: Vec<wgpu::Buffer>,
}

impl GpuOutlet {
    pub fn new(
        ctx: &GpuContext,
        slots: u32,
        vertical: u32,
        grid: GridUniform,
        spec: &OutletSpec,
        unit: f64,
        buffers: &OutletBuffers<'_>,
    ) -> Result<GpuOutlet> {
        let (b, start) = (buffers.particles, buffers.start);
        let h = spec.kernel.x;
        let u = OutletUniform {
            h: spec.kernel,
            support: Vec4::new(4.0 * h * h, 0.0, 0.0, 0.0),
            layer: Vec4::new(spec.bottom, spec.depth, spec.sample_height, spec.rho0),
            ambient: super::inject::ambient_law(spec.ambient),
            counts: UVec4::new(slots, vertical, spec.list, 0),
            tally: Vec4::new((1.0 / unit) as f32, spec.clearance_sq, 0.0, 0.0),
        };
        let params = ctx.uniform("outlet params", &u);
        let grid = ctx.uniform("outlet grid", &grid);
        let list = ctx.storage_buffer("outlet crossings", spec.list as u64 * 8);
        let placeholder = ctx.storage_buffer("no scalars", 16);
        let scal = b.scal.unwrap_or(&placeholder);
        let constants = [("SCALARS", if b.scal.is_some() { 1.0 } else { 0.0 })];
        let transfer = Dispatch::entry(
            ctx,
            "outlet",
            "transfer",
            &[
                (0, &params),
                (1, b.pos),
                (3, b.pred),
                (4, b.kind),
                (5, b.id),
                (6, &list),
                (7, b.counters),
                (9, &grid),
                (10, start),
            ],
            slots,
            &[],
        )?;
        let spawn = Dispatch::entry(
            ctx,
            "outlet",
            "spawn",
            &[
                (0, &params),
                (1, b.pos),
                (2, b.vel),
                (3, b.pred),
                (4, b.kind),
                (5, b.id),
                (6, &list),
                (7, b.counters),
                (8, scal),
            ],
            spec.list,
            &constants,
        )?;
        let tally =
            Dispatch::entry(ctx, "outlet", "tally", &[(0, &params), (7, b.counters)], 1, &[])?.with_groups((1, 1));
        let outlet = Dispatch::entry(
            ctx,
            "outlet",
            "main",
            &[(0, &params), (1, b.pos), (2, b.vel), (3, b.pred), (4, b.kind), (8, scal), (9, &grid), (10, start)],
            slots,
            &constants,
        )?;
        Ok(GpuOutlet { transfer, spawn, tally, outlet, buffers: vec![params, grid, list, placeholder] })
    }

    /// Bytes of the buffers this stage allocated (its parameters and the crossing list).
    pub fn bytes(&self) -> u64 {
        self.buffers.iter().map(wgpu::Buffer::size).sum()
    }

    /// Stage `outlet_transfer`, after `inject`.
    pub fn record_transfer(&self, encoder: &mut wgpu::CommandEncoder) {
        self.transfer.record_pass(encoder, "outlet: transfer");
        self.spawn.record_pass(encoder, "outlet: spawn");
        self.tally.record_pass(encoder, "outlet: tally");
    }

    /// Stage `outlet`, after the sort and before the rates.
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.outlet.record_pass(encoder, "outlet");
    }
}
