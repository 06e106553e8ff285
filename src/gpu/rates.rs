//! Host of stage `rates` (shaders/rates.wgsl; CPU twin src/cpu/rates.rs). The pipeline is specialised
//! to the scene's terms (`step::terms`) by override constants.

use super::GpuContext;
use super::dispatch::Dispatch;
use super::grid::GridUniform;
use crate::kernel::Kernel;
use crate::scene::Case;
use anyhow::Result;
use glam::{UVec4, Vec4};

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct RatesUniform {
    /// h, 1/h, sigma/h^d, sigma/h^(d+2).
    pub h: Vec4,
    /// (2h)^2, 1/W(dx).
    pub support: Vec4,
    /// c0, alpha, beta, nu.
    pub physics: Vec4,
    pub body_force: Vec4,
    /// The scalars' diffusivities, in record order.
    pub kappa: Vec4,
    /// The base's floor; the eddy profile's source height, 1/z_virtual and 1 for p = 1/2.
    pub column: Vec4,
    /// The vertical axis; bit s set where scalar s's diffusivity follows the eddy profile.
    pub axes: UVec4,
    /// delta h c0 of density diffusion.
    pub diffusion: Vec4,
    /// The eddy profile's largest phi (f32::MAX uncapped).
    pub eddy: Vec4,
}

/// The kernel's uniforms (common/kernel.wgsl's KernelParams): h, 1/h, sigma/h^D, sigma/h^(D+2); (2h)^2,
/// 1/W(dx). The rates and correction stages share them.
pub fn kernel_uniform(case: &Case) -> (Vec4, Vec4) {
    let d = case.dimension as i32;
    let sigma = case.kernel.sigma(case.dimension);
    let h = case.h;
    (
        Vec4::new(h as f32, (1.0 / h) as f32, (sigma / h.powi(d)) as f32, (sigma / h.powi(d + 2)) as f32),
        Vec4::new(
            (4.0 * h * h) as f32,
            (1.0 / Kernel::<f64>::new(case.kernel, h, case.dimension).value(case.dx)) as f32,
            0.0,
            0.0,
        ),
    )
}

impl RatesUniform {
    pub fn new(case: &Case) -> Self {
        let (h, support) = kernel_uniform(case);
        let (alpha, beta) = case.effects.artificial_viscosity.unwrap_or((0.0, 0.0));
        let mut body = Vec4::ZERO;
        if let Some(g) = &case.effects.body_force {
            for (k, v) in g.iter().enumerate() {
                body[k] = *v as f32;
            }
        }
        let s = crate::step::Scalars::of(case);
        let (mut kappa, mut follows) = (Vec4::ZERO, 0u32);
        if let (Some(i), Some(b)) = (s.buoyancy, &case.effects.buoyancy) {
            kappa[i] = b.diffusivity as f32;
            follows |= (b.follows_viscosity as u32) << i;
        }
        if let (Some(i), Some(t)) = (s.tracer, &case.effects.tracer) {
            kappa[i] = t.diffusivity as f32;
            follows |= (t.follows_viscosity as u32) << i;
        }
        let eddy = case.effects.eddy_profile.as_ref();
        RatesUniform {
            h,
            support,
            physics: Vec4::new(case.c0 as f32, alpha as f32, beta as f32, case.effects.viscosity.unwrap_or(0.0) as f32),
            body_force: body,
            kappa,
            column: Vec4::new(
                if case.base_layers > 0 { case.grid_lo()[case.vertical()] as f32 } else { -1e30 },
                eddy.map_or(0.0, |p| p.z_source as f32),
                eddy.map_or(0.0, |p| (1.0 / p.z_virtual) as f32),
                eddy.map_or(0.0, |p| p.exponent as f32),
            ),
            axes: UVec4::new(case.vertical() as u32, follows, 0, 0),
            diffusion: Vec4::new(
                case.effects.density_diffusion.map_or(0.0, |d| d.delta * case.h * case.c0) as f32,
                0.0,
                0.0,
                0.0,
            ),
            eddy: Vec4::new(eddy.map_or(f32::MAX, |p| p.cap.min(f32::MAX as f64) as f32), 0.0, 0.0, 0.0),
        }
    }
}

/// The buffers the pass reads and writes, all in cell order.
pub struct RatesBuffers<'a> {
    pub start: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub pred: &'a wgpu::Buffer,
    pub p_term: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    /// Five vec4 per particle of shifting gradients, when the scene shifts particles.
    pub shift_grad: Option<&'a wgpu::Buffer>,
    /// The scalars (vec4: state, predictions) and their rates (vec2), when the particles carry any.
    pub scalars: Option<(&'a wgpu::Buffer, &'a wgpu::Buffer)>,
    /// rho - rho_H per particle from the `eos` stage (`GpuEos::diffusion`).
    pub diffusion: &'a wgpu::Buffer,
    /// The kernel gradient corrections from the `correction` stage, when the scene has it.
    pub correction: Option<&'a wgpu::Buffer>,
}

pub struct GpuRates {
    rates: Dispatch,
    /// Uniforms and the unused-binding stand-ins.
    _uniforms: [wgpu::Buffer; 6],
}

impl GpuRates {
    pub fn new(ctx: &GpuContext, case: &Case, grid: GridUniform, b: &RatesBuffers<'_>) -> Result<GpuRates> {
        let n = grid.counts[0];
        let grid_u = ctx.uniform("grid", &grid);
        let rates_u = ctx.uniform("rates params", &RatesUniform::new(case));
        let e = &case.effects;
        let constants = crate::step::terms::rates_constants(case);
        // Bound whether or not the effect is on: automatic layouts keep a binding that the source
        // names, even in a branch an override constant switches off. Unused, a 16-byte buffer does.
        let unused = ctx.storage_buffer("unused shifting gradients", 16);
        let grad = match (e.particle_shifting.is_some(), b.shift_grad) {
            (false, _) => &unused,
            (true, Some(grad)) => {
                ctx.check_binding("the shifting gradients", n as u64 * 80)?;
                grad
            }
            (true, None) => anyhow::bail!("the scene shifts particles but no gradient buffer was given"),
        };
        // Two placeholders: one buffer cannot be bound read-only and read-write in one dispatch.
        let no_scalars = (ctx.storage_buffer("unused scalars", 16), ctx.storage_buffer("unused scalar rates", 16));
        let (scal, dscal) = b.scalars.unwrap_or((&no_scalars.0, &no_scalars.1));
        let no_correction = ctx.storage_buffer("unused kernel gradient corrections", 16);
        let correction = match (e.gradient_correction.is_some(), b.correction) {
            (false, _) => &no_correction,
            (true, Some(c)) => c,
            (true, None) => anyhow::bail!("the scene corrects the kernel gradient but no correction buffer was given"),
        };
        let bindings = [
            (0, &grid_u),
            (1, &rates_u),
            (2, b.start),
            (3, b.pos),
            (4, b.pred),
            (5, b.p_term),
            (6, b.kind),
            (7, b.acc),
            (8, grad),
            (9, scal),
            (10, dscal),
            (11, b.diffusion),
            (12, correction),
        ];
        let rates = Dispatch::entry(ctx, "rates", "main", &bindings, n, &constants)?;
        Ok(GpuRates { rates, _uniforms: [grid_u, rates_u, unused, no_scalars.0, no_scalars.1, no_correction] })
    }

    /// Bytes of the buffers this stage allocated.
    pub fn bytes(&self) -> u64 {
        self._uniforms.iter().map(wgpu::Buffer::size).sum()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        self.rates.record_pass(encoder, "rates");
    }
}
