//! Host of stage `control` (shaders/control.wgsl; CPU twin `cpu::control`): the per-step
//! reductions for the time step and the guard, read back with the run's counters: [`READ_BACK_BYTES`].

use super::dispatch::Dispatch;
use super::{GpuContext, dispatch_size};
use anyhow::Result;
use glam::{UVec4, Vec4};

/// What a step reads back: the reductions (16 B), the lowest slots of a particle outside the box and
/// of a non-finite value (8 B) and the run's counters (4 B each).
pub const READ_BACK_BYTES: u64 = 24 + 4 * crate::step::layout::counter::COUNT as u64;

/// What one step's reduction found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlResult {
    pub max_speed_sq: f32,
    pub max_accel_sq: f32,
    pub max_density: f32,
    pub max_density_deviation: f32,
    /// Lowest index (in the current order) of a particle with a non-finite value.
    pub non_finite: Option<u32>,
    /// Lowest index of a fluid particle outside the guard box.
    pub outside: Option<u32>,
    /// The run's counters (src/gpu/inject.rs: next id, injected, removed, live, slots needed).
    pub counters: [u32; crate::step::layout::counter::COUNT],
}

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct ControlUniform {
    rho0: Vec4,
    counts: UVec4,
    box_lo: Vec4,
    box_hi: Vec4,
    layer: Vec4,
    ambient: Vec4,
}

/// Where the base's excess density is measured (scenes with a source; `cpu::inject::base_excess`).
pub struct BaseLayer {
    /// The lowest height of the base's top layer.
    pub bottom: f32,
    pub vertical: u32,
    /// The ambient's density law (`cpu::ambient::AmbientDensity::power_law`).
    pub ambient: [f64; 3],
}

pub struct GpuControl {
    partials: Dispatch,
    finish: Dispatch,
    bad: wgpu::Buffer,
    result: wgpu::Buffer,
    /// Mappable copy of result (16 bytes), bad (8) and the counters (40), filled by the step's own
    /// commands, so a step reads back with one map and allocates nothing.
    staging: wgpu::Buffer,
    counters: wgpu::Buffer,
    _buffers: [wgpu::Buffer; 2],
}

/// The particle buffers the reduction reads (layout in shaders/common/particle.wgsl).
pub struct ControlBuffers<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
    pub counters: &'a wgpu::Buffer,
}

impl GpuControl {
    /// `guard_box`: the box fluid must stay in (`Case::guard_box`); `base`: where the base's excess is
    /// measured, for the inflow buffer (written into the counters).
    pub fn new(
        ctx: &GpuContext,
        n: u32,
        rho0: f32,
        guard_box: &(Vec<f64>, Vec<f64>),
        base: Option<&BaseLayer>,
        b: &ControlBuffers<'_>,
    ) -> Result<GpuControl> {
        let (lo, hi) = guard_box;
        let corner =
            |v: &[f64], fill: f32| Vec4::from_array(std::array::from_fn(|k| v.get(k).map_or(fill, |&x| x as f32)));
        let groups = dispatch_size(n, 256, ctx.limits.max_compute_workgroups_per_dimension);
        let blocks = n.div_ceil(256).max(1);
        let uniform = ControlUniform {
            rho0: Vec4::new(1.0 / rho0, 0.0, 0.0, 0.0),
            counts: UVec4::new(n, blocks, base.map_or(0, |l| l.vertical), base.is_some() as u32),
            box_lo: corner(lo, -1e30),
            box_hi: corner(hi, 1e30),
            layer: Vec4::new(base.map_or(0.0, |l| l.bottom), rho0, 0.0, 0.0),
            ambient: base.map_or(Vec4::ZERO, |l| super::inject::ambient_law(l.ambient)),
        };
        let params = ctx.uniform("control params", &uniform);
        let partial = ctx.storage_buffer("control partials", blocks as u64 * 32);
        let bad = ctx.storage_buffer("control guard indices", 8);
        let result = ctx.storage_buffer("control result", 16);
        let partials = Dispatch::entry(
            ctx,
            "control",
            "partials",
            &[(0, &params), (1, b.pos), (2, b.vel), (3, b.acc), (4, b.kind), (5, &partial), (6, &bad)],
            n,
            &[],
        )?
        .with_groups(groups);
        let finish = Dispatch::entry(
            ctx,
            "control",
            "finish",
            &[(0, &params), (5, &partial), (7, &result), (8, b.counters)],
            1,
            &[],
        )?
        .with_groups((1, 1));
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("control read-back"),
            size: READ_BACK_BYTES.next_multiple_of(8),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(GpuControl {
            partials,
            finish,
            bad,
            result,
            staging,
            counters: b.counters.clone(),
            _buffers: [params, partial],
        })
    }

    /// Bytes of the buffers this stage allocated, the mappable staging buffer included.
    pub fn bytes(&self) -> u64 {
        self._buffers.iter().chain([&self.bad, &self.result, &self.staging]).map(wgpu::Buffer::size).sum()
    }

    pub fn record(&self, ctx: &GpuContext, encoder: &mut wgpu::CommandEncoder) {
        ctx.queue.write_buffer(&self.bad, 0, bytemuck::cast_slice(&[u32::MAX; 2]));
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("control"), timestamp_writes: None });
        self.partials.record(&mut pass);
        self.finish.record(&mut pass);
        drop(pass);
        encoder.copy_buffer_to_buffer(&self.result, 0, &self.staging, 0, 16);
        encoder.copy_buffer_to_buffer(&self.bad, 0, &self.staging, 16, 8);
        encoder.copy_buffer_to_buffer(
            &self.counters,
            0,
            &self.staging,
            24,
            4 * crate::step::layout::counter::COUNT as u64,
        );
    }

    /// Reads the step's [`READ_BACK_BYTES`] (waits for the step's commands).
    pub fn read(&self, ctx: &GpuContext) -> Result<ControlResult> {
        let bytes = ctx.map_read(&self.staging, READ_BACK_BYTES)?;
        let r: &[f32] = bytemuck::cast_slice(&bytes[..16]);
        let index = |at: usize| {
            let i = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
            (i != u32::MAX).then_some(i)
        };
        Ok(ControlResult {
            max_speed_sq: r[0],
            max_accel_sq: r[1],
            max_density: r[2],
            max_density_deviation: r[3],
            non_finite: index(16),
            outside: index(20),
            counters: std::array::from_fn(|k| {
                let at = 24 + 4 * k;
                u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
            }),
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_read_back_is_84_bytes() {
        // docs/performance.md and docs/stability.md quote this size.
        assert_eq!(super::READ_BACK_BYTES, 84);
    }
}
