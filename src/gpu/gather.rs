//! Host of stage `gather` (shaders/gather.wgsl; CPU twin src/cpu/gather.rs): a particle array
//! reordered by the sort.

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::UVec4;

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
