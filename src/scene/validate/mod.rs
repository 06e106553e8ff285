//! The checks that turn a parsed scene into a [`Case`], one file per section of the scene. A scene's
//! first error is the first check it fails, so `Validator::resolve` runs the sections in one fixed
//! order; later sections take the values earlier ones resolved (d, dx, h, c0, ...) as arguments.

mod base;
mod domain;
mod effects;
mod feasible;
mod fluid;
mod initial;
mod particles;
mod scalars;
mod source;
mod time;
mod top;
mod viscosity;

pub use viscosity::MAX_ENTRAINMENT;

use super::spec::SceneSpec;
use super::{Case, Effects, Num, SceneError, locate};
use std::path::Path;

/// Checks the scene `spec` parsed from `text` (the file at `path`) and resolves it into a [`Case`],
/// or says what is wrong with the first setting that fails.
pub(super) fn resolve(path: &Path, text: &str, spec: SceneSpec) -> Result<Case, SceneError> {
    Validator { path, text }.resolve(spec)
}

/// The scene being checked: its errors name the file, and the key with the line it is written on.
struct Validator<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Validator<'_> {
    fn err(&self, key: &str, message: impl Into<String>) -> SceneError {
        let parts: Vec<&str> = key.split('.').collect();
        SceneError {
            file: self.path.to_path_buf(),
            line: locate::line_of(self.text, &parts),
            key: key.to_string(),
            message: message.into(),
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<(), SceneError> {
        if !(v.is_finite() && v > 0.0) {
            return Err(self.err(key, format!("is {}; it must be a finite number > 0", Num(v))));
        }
        Ok(())
    }

    fn vector(&self, key: &str, v: &[f64], d: usize) -> Result<(), SceneError> {
        if v.len() != d {
            return Err(self.err(key, format!("has {} components; a {d}-D scene needs {d}", v.len())));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(self.err(key, format!("holds {}; every component must be finite", Num(*x))));
        }
        Ok(())
    }

    /// The sections in the order of the checks: the first error a scene gets, with its key, line and
    /// message, depends on it.
    fn resolve(&self, s: SceneSpec) -> Result<Case, SceneError> {
        let d = self.dimension(s.dimension)?;
        let dom = &s.domain;
        self.domain(dom, d)?;
        let lattice = self.particles(&s.particles, dom, d)?;
        let (dx, h) = (lattice.dx, lattice.h);
        let c0 = self.fluid(&s.fluid)?;
        let base_layers = self.base(s.base.as_ref(), dom, d, dx, h)?;
        let e = &s.effects;
        let pressure = self.pressure(e, &s.fluid, c0)?;
        let artificial_viscosity = self.artificial_viscosity(e)?;
        let body_force = self.body_force(e, d)?;
        let particle_shifting = self.particle_shifting(e)?;
        let density_diffusion = self.density_diffusion(e, pressure.as_ref())?;
        let gradient_correction = self.gradient_correction(e, pressure.as_ref())?;
        self.open_top(dom, d)?;
        let source = match &s.source {
            None => None,
            Some(src) => Some(self.source(src, d, dom, dx, base_layers)?),
        };
        self.source_speed(source.as_ref(), d, c0, e)?;
        let (viscosity, eddy_profile) = self.viscosity(e, source.as_ref(), d, dom)?;
        let entrainment = e.viscosity.as_ref().and_then(|v| v.entrainment);
        let buoyancy = self.buoyancy(e, viscosity)?;
        let tracer = self.tracer(e, viscosity)?;
        let sponge = self.sponge(e, dom, d, h)?;
        let outlet = self.outlet(e, dom, d, &lattice, sponge.as_ref())?;
        self.source_needs(source.as_ref(), buoyancy.as_ref(), dom)?;
        self.initial(&s.initial, dom, d, c0, pressure.is_some(), body_force.as_deref(), base_layers)?;
        self.time(&s.time)?;

        let (p, t) = (&s.particles, &s.time);
        let case = Case {
            path: self.path.to_path_buf(),
            text: self.text.to_string(),
            dimension: d,
            lo: dom.min.clone(),
            hi: dom.max.clone(),
            periodic: dom.periodic.clone(),
            dx,
            h,
            kernel: p.kernel,
            fill_lo: lattice.fill_lo,
            fill_hi: lattice.fill_hi,
            perturbation: p.fill.perturbation,
            seed: p.fill.seed,
            rho0: s.fluid.density,
            c0,
            base_layers,
            profile: s.initial.profile,
            profile_velocity: s.initial.velocity,
            t_end: t.end,
            cfl: t.cfl,
            snapshot_interval: t.snapshot_interval,
            fixed_dt: t.dt,
            effects: Effects {
                pressure,
                artificial_viscosity,
                viscosity,
                eddy_profile,
                body_force,
                particle_shifting,
                buoyancy,
                tracer,
                sponge,
                outlet,
                density_diffusion,
                gradient_correction,
            },
            source,
            open_top: dom.open_top,
            entrainment,
        };
        self.feasible(&case)?;
        Ok(case)
    }
}
