//! Host of stage `correction` (shaders/correction.wgsl; CPU twin src/cpu/correction.rs): each
//! particle's kernel gradient correction, three vec4 rows per particle (row 0's w: the normalisation n
//! of Morris's operator), which the rates stage reads.

use super::GpuContext;
use super::dispatch::Dispatch;
use super::grid::GridUniform;
use super::rates::kernel_uniform;
use crate::scene::Case;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct CorrectionUniform {
    /// The kernel's (common/kernel.wgsl), as the rates stage's.
    pub h: Vec4,
    pub support: Vec4,
    /// The dimension.
    pub counts: UVec4,
}

/// The buffers the stage reads, all in cell order.
pub struct CorrectionBuffers<'a> {
    pub start: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
}

pub struct GpuCorrection {
    correction: Dispatch,
    uniforms: [wgpu::Buffer; 2],
    /// Three vec4 per slot: the rows of L, row 0's w n (read by the rates stage).
    pub matrices: wgpu::Buffer,
}

impl GpuCorrection {
    pub fn new(ctx: &GpuContext, case: &Case, grid: GridUniform, b: &CorrectionBuffers<'_>) -> Result<GpuCorrection> {
        let n = grid.counts[0];
        ctx.check_binding("the kernel gradient corrections", n as u64 * 48)?;
        let matrices = ctx.storage_buffer("kernel gradient corrections", n as u64 * 48);
        let (h, support) = kernel_uniform(case);
        let uniform = CorrectionUniform { h, support, counts: UVec4::new(case.dimension as u32, 0, 0, 0) };
        let grid_u = ctx.uniform("grid", &grid);
        let params = ctx.uniform("correction params", &uniform);
        let correction = Dispatch::entry(
            ctx,
            "correction",
            "main",
            &[(0, &grid_u), (1, &params), (2, b.start), (3, b.pos), (4, b.pred), (5, b.kind), (6, &matrices)],
            n,
            &[crate::step::terms::kernel_constant(case)],
        )?;
        Ok(GpuCorrection { correction, uniforms: [grid_u, params], matrices })
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self.uniforms.iter().map(wgpu::Buffer::size).sum::<u64>() + self.matrices.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.correction.record_pass(encoder, "correction");
    }
}
