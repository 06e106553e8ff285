//! Checks on the assembled [`Case`], in this order after every section: whether the column at rest,
//! the fixed step, the particle and cell counts, the inflow and the step count let a run start and
//! finish.

use super::Validator;
use crate::scene::lattice::{site, sites_along};
use crate::scene::{Case, DtLimit, MAX_STEPS, Num, SceneError};

impl Validator<'_> {
    pub(super) fn feasible(&self, case: &Case) -> Result<(), SceneError> {
        self.column_at_rest(case)?;
        self.fixed_step(case)?;
        self.counts(case)?;
        self.inflow_over_run(case)?;
        self.step_count(case)
    }

    /// A column resting on the base is held by its hydrostatic pressure, whose head g H must stay small
    /// against c0^2 as the flow's speed must (u <= 0.3 c0): the density at the bottom exceeds rho0 by
    /// about g H / c0^2. Where even the fluid at rest is compressed past the step guard's limit, every
    /// run of the scene stops: say so now, naming the fields.
    fn column_at_rest(&self, case: &Case) -> Result<(), SceneError> {
        let (d, dx, c0, base_layers) = (case.dimension, case.dx, case.c0, case.base_layers);
        if let (Some(g), true, true) = (&case.effects.body_force, base_layers > 0, case.effects.pressure.is_some()) {
            let v = d - 1;
            // The guard watches fluid particles only: the lowest fluid lattice site.
            let bottom = site(case.fill_lo[v], 0, dx);
            let deviation = case.hydrostatic_profile().density(bottom) / case.rho0 - 1.0;
            let limit = crate::scene::MAX_DENSITY_DEVIATION;
            if -g[v] > 0.0 && !(deviation <= limit) {
                let head = (-g[v] * (case.fill_hi[v] - bottom)).sqrt();
                return Err(self.err(
                    "effects.body_force.acceleration",
                    format!(
                        "compresses the column at rest by {:.0} % at the bottom (sqrt(g H) = {head:.4} against c0 = {c0}), past the {:.0} % at which a run stops; weakly compressible SPH wants sqrt(g H) <= 0.3 c0: lower |g| or raise the sound speed to at least {:.4} (10 sqrt(g H) = {:.4} is usual)",
                        100.0 * deviation,
                        100.0 * limit,
                        head / 0.3,
                        10.0 * head
                    ),
                ));
            }
        }
        Ok(())
    }

    /// time.dt against the stable step of the initial state.
    fn fixed_step(&self, case: &Case) -> Result<(), SceneError> {
        if let Some(dt) = case.fixed_dt {
            self.positive("time.dt", dt)?;
            let (u, a) = case.initial_scales();
            let (limit, which) = case.stable_dt(u, a, case.initial_max_density());
            if dt > limit {
                return Err(self.err(
                    "time.dt",
                    format!("is {}, above the stable limit {limit:.4e} set by {}; use a smaller dt or remove it for adaptive stepping", Num(dt), which.name()),
                ));
            }
        }
        Ok(())
    }

    /// The particles and the neighbour grid's cells, both indexed with u32.
    fn counts(&self, case: &Case) -> Result<(), SceneError> {
        let (d, dx, h, base_layers) = (case.dimension, case.dx, case.h, case.base_layers);
        // Counted in f64: the usize count of a tiny dx saturates and its product overflows.
        let sites =
            |lo: &[f64], hi: &[f64], axes: usize| -> f64 { (0..axes).map(|k| sites_along(lo[k], hi[k], dx)).product() };
        let base = if base_layers > 0 { sites(&case.lo, &case.hi, d - 1) * base_layers as f64 } else { 0.0 };
        let n = sites(&case.fill_lo, &case.fill_hi, d) + base;
        const MAX_PARTICLES: usize = u32::MAX as usize / 2;
        if !(n <= MAX_PARTICLES as f64) {
            return Err(self.err(
                "particles.spacing",
                format!("gives {n:.4e} particles, more than the {MAX_PARTICLES} this solver indexes; increase dx"),
            ));
        }
        // The neighbour grid (cells of h over the domain and the base) is indexed with u32 too.
        let cells = case.cell_count();
        if !(cells <= MAX_PARTICLES as f64) {
            return Err(self.err(
                "domain.max",
                format!("the neighbour grid (cells of h = {h:.4}) would have {cells:.4e} cells, more than the {MAX_PARTICLES} this solver indexes; shrink the domain or increase dx"),
            ));
        }
        Ok(())
    }

    /// The inflow must advance at least one particle spacing by time.end, or it injects nothing.
    fn inflow_over_run(&self, case: &Case) -> Result<(), SceneError> {
        if let Some(src) = &case.source
            && src.velocity * case.t_end < case.dx
        {
            return Err(self.err(
                "source.velocity",
                format!(
                    "is {}: by time.end = {} the inflow advances {:.3e}, less than one particle spacing ({}), so the source would inject nothing; give at least {:.3e}, or a later time.end",
                    src.velocity,
                    case.t_end,
                    src.velocity * case.t_end,
                    case.dx,
                    case.dx / case.t_end
                ),
            ));
        }
        Ok(())
    }

    /// At most MAX_STEPS steps to time.end, naming the setting that forces a tiny step.
    fn step_count(&self, case: &Case) -> Result<(), SceneError> {
        let (steps, dt, which) = case.steps_to(case.t_end);
        if !(steps <= MAX_STEPS) {
            // Name the setting that forces the tiny step.
            let force_key = match &case.source {
                Some(src)
                    if src.buoyancy.abs()
                        > case
                            .effects
                            .body_force
                            .as_ref()
                            .map_or(0.0, |g| g.iter().map(|x| x * x).sum::<f64>().sqrt()) =>
                {
                    "source.buoyancy"
                }
                _ => "effects.body_force.acceleration",
            };
            let (key, fix) = match which {
                DtLimit::Sponge => ("effects.sponge.rate", "lower the sponge rate"),
                DtLimit::Viscous => {
                    // The largest diffusivity sets the step: name its key.
                    let e = &case.effects;
                    let nu = e.viscosity.unwrap_or(0.0);
                    let kb = e.buoyancy.as_ref().map_or(0.0, |b| b.diffusivity);
                    let kt = e.tracer.as_ref().map_or(0.0, |t| t.diffusivity);
                    if kt > nu.max(kb) {
                        ("effects.tracer.diffusivity", "lower the tracer's diffusivity (or raise its schmidt number)")
                    } else if kb > nu {
                        (
                            "effects.buoyancy.diffusivity",
                            "lower the buoyancy's diffusivity (or raise its prandtl number)",
                        )
                    } else {
                        ("effects.viscosity.nu", "lower the viscosity or increase dx")
                    }
                }
                DtLimit::Buoyancy => ("effects.buoyancy.stratification", "lower the stratification N"),
                DtLimit::DensityDiffusion => ("effects.density_diffusion.delta", "lower delta"),
                DtLimit::Fixed => ("time.dt", "raise the fixed time step"),
                _ if case.cfl < 0.05 => ("time.cfl", "raise the CFL number (0.25 is usual)"),
                DtLimit::Force => (force_key, "lower it, or increase particles.spacing"),
                DtLimit::Acoustic => (
                    "time.end",
                    "shorten time.end, lower the sound speed (fluid.sound_speed, or fluid.mach's velocity_scale), or increase particles.spacing",
                ),
            };
            return Err(self.err(
                    key,
                    format!("makes the run need about {steps:.2e} steps of {dt:.3e} to t = {} ({}); more than {MAX_STEPS:.0e} cannot finish: {fix}", case.t_end, which.set_by()),
                ));
        }
        Ok(())
    }
}
