//! Host of stage `shift` (shaders/shift.wgsl; CPU twin src/cpu/shift.rs).

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct ShiftUniform {
    /// A h, the cap 0.1 h (dt and U come from the control stage's clock).
    pub coefficient: Vec4,
    pub lo: Vec4,
    pub length: Vec4,
    /// Particle count; bit k set for a periodic axis k.
    pub counts: UVec4,
}

pub struct GpuShift {
    dispatch: Dispatch,
    params: wgpu::Buffer,
}

impl GpuShift {
    pub fn new(
        ctx: &GpuContext,
        base: ShiftUniform,
        pos: &wgpu::Buffer,
        vel: &wgpu::Buffer,
        kind: &wgpu::Buffer,
        shift_grad: &wgpu::Buffer,
        clock: &wgpu::Buffer,
    ) -> Result<GpuShift> {
        let params = ctx.uniform("shift params", &base);
        let dispatch = Dispatch::new(ctx, "shift", &[&params, pos, vel, kind, shift_grad, clock], base.counts[0])?;
        Ok(GpuShift { dispatch, params })
    }

    /// Bytes of the buffers this stage allocated (the gradients belong to the caller).
    pub fn bytes(&self) -> u64 {
        self.params.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.dispatch.record_pass(encoder, "shift");
    }
}
