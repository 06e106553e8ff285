//! Host of stage `sponge` (shaders/sponge.wgsl; CPU twin src/cpu/sponge.rs).

use super::GpuContext;
use super::dispatch::Dispatch;
use crate::scene::Sponge;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct SpongeUniform {
    layer: Vec4,
    counts: UVec4,
}

pub struct GpuSponge {
    dispatch: Dispatch,
    /// The uniform and, without scalars, the two stand-ins for scal and dscal (bound anyway:
    /// automatic layouts keep a binding the source names; read-only and read-write need two).
    _buffers: Vec<wgpu::Buffer>,
}

/// The buffers the stage reads (kind, positions, predicted velocity and scalars) and adds to (acc and
/// the scalar rates); `scalars` is (scal, dscal) when the particles carry scalars.
pub struct SpongeBuffers<'a> {
    pub kind: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    pub scalars: Option<(&'a wgpu::Buffer, &'a wgpu::Buffer)>,
}

impl GpuSponge {
    /// `top`: the open top's height; `buoyancy`: the buoyancy's place in the scalar record, if any.
    pub fn new(
        ctx: &GpuContext,
        slots: u32,
        vertical: u32,
        top: f64,
        sponge: &Sponge,
        buoyancy: Option<usize>,
        b: &SpongeBuffers<'_>,
    ) -> Result<GpuSponge> {
        let u = SpongeUniform {
            layer: Vec4::new((top - sponge.thickness) as f32, (1.0 / sponge.thickness) as f32, sponge.rate as f32, 0.0),
            counts: UVec4::new(slots, vertical, buoyancy.unwrap_or(0) as u32, 0),
        };
        let mut buffers = vec![ctx.uniform("sponge params", &u)];
        if b.scalars.is_none() {
            buffers.push(ctx.storage_buffer("unused scalars", 16));
            buffers.push(ctx.storage_buffer("unused scalar rates", 16));
        }
        let (scal, dscal) = b.scalars.unwrap_or_else(|| (&buffers[1], &buffers[2]));
        let bindings = [(0, &buffers[0]), (1, b.kind), (2, b.pos), (3, b.pred), (4, b.acc), (5, scal), (6, dscal)];
        let constants = [("BUOYANCY", buoyancy.is_some() as u32 as f64)];
        let dispatch = Dispatch::entry(ctx, "sponge", "main", &bindings, slots, &constants)?;
        Ok(GpuSponge { dispatch, _buffers: buffers })
    }

    pub fn bytes(&self) -> u64 {
        self._buffers.iter().map(wgpu::Buffer::size).sum()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.dispatch.record_pass(encoder, "sponge");
    }
}
