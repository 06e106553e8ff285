//! Host of stage `scatter` (shaders/scatter.wgsl; CPU twin src/cpu/scatter.rs): each particle's place
//! in cell order, stable within a cell as the CPU twin's.

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::UVec4;

pub struct GpuScatter {
    scatter: Dispatch,
    order_cells: Dispatch,
    next: wgpu::Buffer,
    params: wgpu::Buffer,
    n: u32,
    grid_cells: u32,
}

impl GpuScatter {
    /// Writes `order` (u32 per particle) from `cell` (per particle) and `start` (per cell, scanned)
    /// for a grid of `grid_cells` cells and the free slots' sentinel cell after them.
    pub fn new(
        ctx: &GpuContext,
        n: u32,
        grid_cells: u32,
        cell: &wgpu::Buffer,
        start: &wgpu::Buffer,
        order: &wgpu::Buffer,
    ) -> Result<GpuScatter> {
        ctx.check_binding("the sort order", n as u64 * 4)?;
        let params = ctx.uniform("scatter params", &UVec4::new(n, grid_cells, 0, 0));
        let next = ctx.storage_buffer("scatter next slot", (grid_cells as u64 + 1) * 4);
        let scatter = Dispatch::new(ctx, "scatter", &[&params, cell, start, &next, order], n)?;
        let order_cells =
            Dispatch::entry(ctx, "scatter", "order_cells", &[(0, &params), (2, start), (4, order)], grid_cells, &[])?;
        Ok(GpuScatter { scatter, order_cells, next, params, n, grid_cells })
    }

    /// On one rank of several: the slots `[a, b)` of this step's arrivals from lower ranks, which
    /// the next sort orders before the rank's own particles (shaders/scatter.wgsl, `order_key`).
    pub fn set_arrivals(&self, ctx: &GpuContext, (a, b): (u32, u32)) {
        ctx.write_uniform(&self.params, &UVec4::new(self.n, self.grid_cells, a, b));
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self.next.size() + self.params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.next, 0, None);
        self.scatter.record_pass(encoder, "scatter");
        self.order_cells.record_pass(encoder, "scatter: order cells");
    }
}
