//! Host of stage `buoyancy` (shaders/buoyancy.wgsl; CPU twin src/cpu/buoyancy.rs).

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct BuoyancyUniform {
    n_squared: Vec4,
    counts: UVec4,
}

pub struct GpuBuoyancy {
    dispatch: Dispatch,
    _params: wgpu::Buffer,
}

/// The buffers the stage reads (kind, predicted velocity, scalars) and adds to (acc, dscal).
pub struct BuoyancyBuffers<'a> {
    pub kind: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub scal: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    pub dscal: &'a wgpu::Buffer,
}

impl GpuBuoyancy {
    /// `slot`: the buoyancy's place in the scalar record.
    pub fn new(
        ctx: &GpuContext,
        slots: u32,
        vertical: u32,
        slot: u32,
        n_squared: f32,
        b: &BuoyancyBuffers<'_>,
    ) -> Result<GpuBuoyancy> {
        let u = BuoyancyUniform {
            n_squared: Vec4::new(n_squared, 0.0, 0.0, 0.0),
            counts: UVec4::new(slots, vertical, slot, 0),
        };
        let params = ctx.uniform("buoyancy params", &u);
        let dispatch = Dispatch::new(ctx, "buoyancy", &[&params, b.kind, b.pred, b.scal, b.acc, b.dscal], slots)?;
        Ok(GpuBuoyancy { dispatch, _params: params })
    }

    pub fn bytes(&self) -> u64 {
        self._params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.dispatch.record_pass(encoder, "buoyancy");
    }
}
