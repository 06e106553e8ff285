//! Host of stages `kick`, `predict` and `drift` (shaders/integrate.wgsl; CPU twin src/cpu/integrate.rs).

use super::GpuContext;
use super::dispatch::Dispatch;
use anyhow::Result;
use glam::{UVec4, Vec4};

/// The step parameters as shaders/integrate.wgsl reads them; each step copies its dt / 2 and dt in
/// from the control stage's clock.
#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct StepUniform {
    /// Half dt, dt.
    pub dt: Vec4,
    pub lo: Vec4,
    pub length: Vec4,
    /// Particle count; bit k set for a periodic axis k.
    pub counts: UVec4,
}

/// The particle buffers the integration stages touch (layout in shaders/common/particle.wgsl).
pub struct ParticleBuffers<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
    /// The scalars (state and predictions) and their rates, when the particles carry any.
    pub scalars: Option<(&'a wgpu::Buffer, &'a wgpu::Buffer)>,
}

pub struct GpuIntegrate {
    kick: Dispatch,
    predict: Dispatch,
    drift: Dispatch,
    /// kick_scalars and predict_scalars.
    scalars: Option<(Dispatch, Dispatch)>,
    params: wgpu::Buffer,
}

impl GpuIntegrate {
    pub fn new(ctx: &GpuContext, base: StepUniform, b: &ParticleBuffers<'_>) -> Result<GpuIntegrate> {
        let n = base.counts[0];
        ctx.check_binding("a particle array", n as u64 * 16)?;
        let params = ctx.uniform("step params", &base);
        let kick = Dispatch::entry(ctx, "integrate", "kick", &[(0, &params), (2, b.vel), (3, b.acc)], n, &[])?;
        let predict =
            Dispatch::entry(ctx, "integrate", "predict", &[(0, &params), (2, b.vel), (3, b.acc), (4, b.pred)], n, &[])?;
        let periodic = [("PERIODIC", if base.counts[1] != 0 { 1.0 } else { 0.0 })];
        let drift = Dispatch::entry(
            ctx,
            "integrate",
            "drift",
            &[(0, &params), (1, b.pos), (2, b.vel), (5, b.kind)],
            n,
            &periodic,
        )?;
        let scalars = match b.scalars {
            Some((scal, dscal)) => {
                let bind = [(0, &params), (6, scal), (7, dscal)];
                Some((
                    Dispatch::entry(ctx, "integrate", "kick_scalars", &bind, n, &[])?,
                    Dispatch::entry(ctx, "integrate", "predict_scalars", &bind, n, &[])?,
                ))
            }
            None => None,
        };
        Ok(GpuIntegrate { kick, predict, drift, scalars, params })
    }

    /// The parameters, whose first 8 bytes (dt / 2, dt) each step copies in.
    pub fn params(&self) -> &wgpu::Buffer {
        &self.params
    }

    /// First half of a step: kick, predict, drift.
    pub fn record_first_half(&self, encoder: &mut wgpu::CommandEncoder) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("kick, predict, drift"),
            timestamp_writes: None,
        });
        self.kick.record(&mut pass);
        self.predict.record(&mut pass);
        if let Some((kick, predict)) = &self.scalars {
            kick.record(&mut pass);
            predict.record(&mut pass);
        }
        self.drift.record(&mut pass);
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self.params.size()
    }

    /// The closing kick, after the rates.
    pub fn record_kick(&self, encoder: &mut wgpu::CommandEncoder) {
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("kick"), timestamp_writes: None });
        self.kick.record(&mut pass);
        if let Some((kick, _)) = &self.scalars {
            kick.record(&mut pass);
        }
    }
}
