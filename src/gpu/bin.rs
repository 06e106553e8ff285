//! Host of stage `bin` (shaders/bin.wgsl; CPU twin src/cpu/bin.rs): each particle's cell index and
//! the count per cell.

use super::GpuContext;
use super::dispatch::Dispatch;
use super::grid::GridUniform;
use anyhow::Result;

pub struct GpuBin {
    dispatch: Dispatch,
    count: wgpu::Buffer,
    _grid: wgpu::Buffer,
}

impl GpuBin {
    /// `pos`: vec4<f32> per particle, `kind` u32; writes `cell` (u32 per particle) and `count` (u32
    /// per cell, and one more for the free slots' sentinel cell).
    pub fn new(
        ctx: &GpuContext,
        grid: GridUniform,
        pos: &wgpu::Buffer,
        kind: &wgpu::Buffer,
        cell: &wgpu::Buffer,
        count: &wgpu::Buffer,
    ) -> Result<GpuBin> {
        ctx.check_binding("the particle positions", grid.counts[0] as u64 * 16)?;
        ctx.check_binding("the cell counts", (grid.counts[1] as u64 + 1) * 4)?;
        let grid_buffer = ctx.uniform("grid", &grid);
        let dispatch = Dispatch::new(ctx, "bin", &[&grid_buffer, pos, cell, count, kind], grid.counts[0])?;
        Ok(GpuBin { dispatch, count: count.clone(), _grid: grid_buffer })
    }

    /// Bytes of the buffers this stage allocated (`count` belongs to the caller).
    pub fn bytes(&self) -> u64 {
        self._grid.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.count, 0, None);
        self.dispatch.record_pass(encoder, "bin");
    }
}
