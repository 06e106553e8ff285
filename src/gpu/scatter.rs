//! Host of stage `scatter` (shaders/scatter.wgsl; CPU twin src/cpu/scatter.rs): each particle's place
//! in cell order.

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::UVec4;

pub struct GpuScatter {
    dispatch: Dispatch,
    next: wgpu::Buffer,
    _params: wgpu::Buffer,
}

impl GpuScatter {
    /// Writes `order` (u32 per particle) from `cell` (per particle) and `start` (per cell, scanned).
    pub fn new(
        ctx: &GpuContext,
        n: u32,
        cells: u32,
        cell: &wgpu::Buffer,
        start: &wgpu::Buffer,
        order: &wgpu::Buffer,
    ) -> Result<GpuScatter> {
        ctx.check_binding("the sort order", n as u64 * 4)?;
        let params = ctx.uniform("scatter params", &UVec4::new(n, 0, 0, 0));
        let next = ctx.storage_buffer("scatter next slot", cells as u64 * 4);
        let dispatch = Dispatch::new(ctx, "scatter", &[&params, cell, start, &next, order], n)?;
        Ok(GpuScatter { dispatch, next, _params: params })
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self.next.size() + self._params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.next, 0, None);
        self.dispatch.record_pass(encoder, "scatter");
    }
}
