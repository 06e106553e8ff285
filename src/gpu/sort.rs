//! Hosts of the counting-sort stages `bin` (shaders/bin.wgsl; CPU twin src/cpu/bin.rs: cell index and
//! count per cell), `scatter` (shaders/scatter.wgsl; CPU twin src/cpu/scatter.rs: the sort order) and
//! `gather` (shaders/gather.wgsl; CPU twin src/cpu/gather.rs: a vec4 particle array reordered by it).

use super::GpuContext;
use super::dispatch::Dispatch;
use crate::cpu::grid::Grid;
use anyhow::Result;
use glam::{UVec4, Vec4};

/// The grid as the shaders read it (shaders/common/grid.wgsl).
#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct GridUniform {
    pub lo: Vec4,
    pub length: Vec4,
    pub inv_cell: Vec4,
    pub cells: UVec4,
    /// Particle count, cell count, periodic axes as bits.
    pub counts: UVec4,
}

impl GridUniform {
    /// The same f32 values the CPU twin uses, so both bin every particle into the same cell.
    pub fn new<const D: usize>(grid: &Grid<f32, D>, particles: u32) -> Self {
        let mut u = GridUniform {
            lo: Vec4::ZERO,
            length: Vec4::ONE,
            inv_cell: Vec4::ZERO,
            cells: UVec4::ONE,
            counts: UVec4::new(particles, grid.cell_count() as u32, 0, 0),
        };
        for k in 0..D {
            u.lo[k] = grid.lo[k];
            u.length[k] = grid.length[k];
            u.inv_cell[k] = grid.inv_cell[k];
            u.cells[k] = grid.cells[k] as u32;
            if grid.periodic[k] {
                u.counts[2] |= 1 << k;
            }
        }
        u
    }
}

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

/// Reorders one particle array (`src` into `dst`) by the sort order: vec4<f32> or u32 elements.
pub struct GpuGather {
    dispatch: Dispatch,
    _params: wgpu::Buffer,
}

impl GpuGather {
    pub fn new(
        ctx: &GpuContext,
        n: u32,
        order: &wgpu::Buffer,
        src: &wgpu::Buffer,
        dst: &wgpu::Buffer,
    ) -> Result<GpuGather> {
        ctx.check_binding("a particle array", n as u64 * 16)?;
        let params = ctx.uniform("gather params", &UVec4::new(n, 0, 0, 0));
        let dispatch = Dispatch::new(ctx, "gather", &[&params, order, src, dst], n)?;
        Ok(GpuGather { dispatch, _params: params })
    }

    /// The same for a u32 array (kind, id).
    pub fn new_u32(
        ctx: &GpuContext,
        n: u32,
        order: &wgpu::Buffer,
        src: &wgpu::Buffer,
        dst: &wgpu::Buffer,
    ) -> Result<GpuGather> {
        let params = ctx.uniform("gather params", &UVec4::new(n, 0, 0, 0));
        let dispatch =
            Dispatch::entry(ctx, "gather", "gather_u32", &[(0, &params), (1, order), (4, src), (5, dst)], n, &[])?;
        Ok(GpuGather { dispatch, _params: params })
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self._params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.dispatch.record_pass(encoder, "gather");
    }
}
