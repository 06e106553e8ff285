//! Host of stage `eos` (shaders/eos.wgsl; CPU twin src/cpu/eos.rs): every particle's neighbour record
//! (p/rho^2) and, with density diffusion, rho - rho_H, which it keeps for the rates stage.

use super::GpuContext;
use super::dispatch::Dispatch;
use crate::scene::{Case, EosKind};
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct EosUniform {
    /// rho0, B (Tait) or c0^2 (linear), gamma, background pressure.
    pub eos: Vec4,
    /// Particle count; 0 Tait, 1 linear, 2 no pressure; integer gamma (0: not an integer); the
    /// vertical axis.
    pub counts: UVec4,
    /// Density diffusion's reference profile rho_H (`Case::diffusion_reference`): k, surface,
    /// exponent, 1 where no power is needed.
    pub reference: Vec4,
}

impl EosUniform {
    pub fn new(case: &Case, particles: u32) -> Self {
        let r = case.diffusion_reference();
        let reference =
            Vec4::new(r.k as f32, r.surface as f32, r.exponent as f32, (r.exponent == 1.0 || r.k == 0.0) as u32 as f32);
        let vertical = case.vertical() as u32;
        match &case.effects.pressure {
            None => EosUniform {
                eos: Vec4::new(case.rho0 as f32, 0.0, 1.0, 0.0),
                counts: UVec4::new(particles, 2, 0, vertical),
                reference,
            },
            Some(e) => {
                let (kind, stiffness) = match e.kind {
                    EosKind::Tait => (0, case.rho0 * case.c0 * case.c0 / e.gamma),
                    EosKind::Linear => (1, case.c0 * case.c0),
                };
                let gamma_int = if e.gamma.fract() == 0.0 { e.gamma as u32 } else { 0 };
                EosUniform {
                    eos: Vec4::new(case.rho0 as f32, stiffness as f32, e.gamma as f32, e.background_pressure as f32),
                    counts: UVec4::new(particles, kind, gamma_int, vertical),
                    reference,
                }
            }
        }
    }
}

/// The buffers the stage reads and writes, all in cell order.
pub struct EosBuffers<'a> {
    pub pred: &'a wgpu::Buffer,
    pub p_term: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
}

pub struct GpuEos {
    eos: Dispatch,
    uniform: wgpu::Buffer,
    /// rho - rho_H per particle for density diffusion (written here, read by the rates stage); a
    /// 16-byte stand-in when the scene has none (bound anyway).
    pub diffusion: wgpu::Buffer,
}

impl GpuEos {
    pub fn new(ctx: &GpuContext, case: &Case, particles: u32, b: &EosBuffers<'_>) -> Result<GpuEos> {
        let n = particles;
        let uniform = ctx.uniform("eos params", &EosUniform::new(case, n));
        let diffusion = match case.effects.density_diffusion {
            Some(_) => {
                ctx.check_binding("the density diffusion's rho - rho_H", n as u64 * 4)?;
                ctx.storage_buffer("rho - rho_H", n as u64 * 4)
            }
            None => ctx.storage_buffer("unused rho - rho_H", 16),
        };
        let eos = Dispatch::entry(
            ctx,
            "eos",
            "main",
            &[(0, &uniform), (1, b.pred), (2, b.p_term), (3, b.pos), (4, &diffusion)],
            n,
            &crate::step::resources::eos_constants(case),
        )?;
        Ok(GpuEos { eos, uniform, diffusion })
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self.uniform.size() + self.diffusion.size()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.eos.record_pass(encoder, "eos");
    }
}
