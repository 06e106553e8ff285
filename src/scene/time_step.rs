//! The time step: the stable step of a scene and what limits it, the step count to an end time, and
//! the limits on steps, snapshots and the CFL number.

use super::{Case, Eos, EosKind, Num};

/// The largest acoustic CFL number a scene may give (dt = cfl h / (c + max|u|)). Leapfrog is stable
/// while the fastest mode's omega dt < 2; measured with the Wendland C2 kernel at h/dx = 1.3 (session
/// 11, docs/stability.md): cases/taylor_green_2d.toml runs to t = 3 and cases/hydrostatic_2d.toml to
/// t = 2 at 0.6, and both stop on the density guard at 0.7 (after 1,943 and 463 steps).
pub const MAX_CFL: f64 = 0.6;

/// Largest |rho/rho0 - 1| the step guard accepts (`step::guard`). Weakly compressible SPH assumes
/// about 1 % (Monaghan 2005, sec. 4: variations of order Mach^2); 30 % means the scene's c0 is far too
/// low for its flow. Scene validation refuses a column at rest that would start beyond it.
pub const MAX_DENSITY_DEVIATION: f64 = 0.3;

/// More snapshots than this are a slip in time.snapshot_interval: each is a whole HDF5 file.
pub const MAX_SNAPSHOTS: f64 = 1e4;
/// A run of more steps than this cannot finish on any machine.
pub const MAX_STEPS: f64 = 1e10;

/// Which limit sets the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DtLimit {
    Acoustic,
    Viscous,
    Force,
    Buoyancy,
    Sponge,
    DensityDiffusion,
    Fixed,
}

impl DtLimit {
    /// "set by the acoustic CFL ...", or "fixed by time.dt": what a message says about a step.
    pub fn set_by(self) -> String {
        if self == DtLimit::Fixed { self.name().to_string() } else { format!("set by {}", self.name()) }
    }

    /// One word or two, for progress lines and summaries.
    pub fn short(self) -> &'static str {
        match self {
            DtLimit::Acoustic => "acoustic",
            DtLimit::Viscous => "viscous",
            DtLimit::Force => "acceleration",
            DtLimit::Buoyancy => "buoyancy",
            DtLimit::DensityDiffusion => "density diffusion",
            DtLimit::Sponge => "sponge",
            DtLimit::Fixed => "fixed",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            DtLimit::Acoustic => "acoustic CFL, cfl h/(c + max|u|)",
            DtLimit::Viscous => "viscous diffusion, 0.125 h^2/nu",
            DtLimit::Force => "acceleration, 0.25 sqrt(h/max|a|)",
            DtLimit::Buoyancy => "buoyancy frequency, 0.25/N",
            DtLimit::Sponge => "sponge relaxation, 0.5/rate",
            DtLimit::DensityDiffusion => "density diffusion, 0.125 h/(delta c0)",
            DtLimit::Fixed => "fixed by time.dt",
        }
    }
}

/// The stable time step of a scene as numbers, evaluated by [`DtRule::dt`] on the host and by the GPU's
/// control stage on the device (shaders/control.wgsl, `stable_dt`). The limits that do not depend on
/// the flow are infinite where the scene has no such effect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtRule {
    /// cfl h: the acoustic limit is cfl h / (c + max|u|).
    pub cfl_h: f64,
    pub c0: f64,
    pub rho0: f64,
    /// The Tait sound speed is c0 (rho/rho0)^e with e = (gamma - 1)/2; 0 for a constant sound speed.
    pub sound_exponent: f64,
    pub h: f64,
    /// 0.125 h^2 / nu for the largest diffusivity (viscosity, scalar diffusion).
    pub viscous: f64,
    /// 0.125 h / (delta c0).
    pub density_diffusion: f64,
    /// 0.25 / N.
    pub buoyancy: f64,
    /// 0.5 / the sponge's rate.
    pub sponge: f64,
}

impl DtRule {
    /// The stable step and the limit that sets it: the smallest of the limits, the first in
    /// [`DtLimit`]'s order of test (acoustic, viscous, density diffusion, force, buoyancy, sponge) on a tie.
    pub fn dt(&self, max_speed: f64, max_accel: f64, max_density: f64) -> (f64, DtLimit) {
        let c = (self.c0 * (max_density / self.rho0).max(0.0).powf(self.sound_exponent)).max(self.c0);
        let mut dt = self.cfl_h / (c + max_speed);
        let mut limit = DtLimit::Acoustic;
        let force = if max_accel > 0.0 { 0.25 * (self.h / max_accel).sqrt() } else { f64::INFINITY };
        for (candidate, which) in [
            (self.viscous, DtLimit::Viscous),
            (self.density_diffusion, DtLimit::DensityDiffusion),
            (force, DtLimit::Force),
            (self.buoyancy, DtLimit::Buoyancy),
            (self.sponge, DtLimit::Sponge),
        ] {
            if candidate < dt {
                dt = candidate;
                limit = which;
            }
        }
        (dt, limit)
    }
}

impl Case {
    /// Time-step limits (Monaghan 1992; Morris, Fox & Zhu 1997, eqs. 8-10) for the largest speed,
    /// acceleration and density; returns the binding limit. The acoustic limit uses the sound speed at
    /// the largest density, which exceeds c0 when the fluid is compressed.
    pub fn stable_dt(&self, max_speed: f64, max_accel: f64, max_density: f64) -> (f64, DtLimit) {
        self.dt_rule().dt(max_speed, max_accel, max_density)
    }

    /// The scene's time-step rule as numbers (the GPU evaluates the same on the device).
    pub fn dt_rule(&self) -> DtRule {
        // A height-dependent eddy viscosity is largest at the top of the domain.
        let top = self.effects.eddy_profile.map_or(1.0, |p| p.factor(self.hi[self.vertical()]));
        let follow = |yes: bool| if yes { top } else { 1.0 };
        let diffusivity = [
            self.effects.viscosity.unwrap_or(0.0) * top,
            self.effects.buoyancy.as_ref().map_or(0.0, |b| b.diffusivity * follow(b.follows_viscosity)),
            self.effects.tracer.as_ref().map_or(0.0, |t| t.diffusivity * follow(t.follows_viscosity)),
        ]
        .into_iter()
        .fold(0.0, f64::max);
        let none = f64::INFINITY;
        let n = self.effects.buoyancy.as_ref().map_or(0.0, |b| b.stratification);
        DtRule {
            cfl_h: self.cfl * self.h,
            c0: self.c0,
            rho0: self.rho0,
            sound_exponent: match &self.effects.pressure {
                Some(Eos { kind: EosKind::Tait, gamma, .. }) => 0.5 * (gamma - 1.0),
                _ => 0.0,
            },
            h: self.h,
            viscous: if diffusivity > 0.0 { 0.125 * self.h * self.h / diffusivity } else { none },
            // Density diffusion is a diffusion of rho with diffusivity delta h c0: the same explicit limit.
            density_diffusion: self
                .effects
                .density_diffusion
                .as_ref()
                .map_or(none, |dd| 0.125 * self.h / (dd.delta * self.c0)),
            // The buoyancy oscillation w'' = -N^2 w: leapfrog is stable for N dt < 2; 0.25 keeps its
            // phase error below 0.3 % per period.
            buoyancy: if n > 0.0 { 0.25 / n } else { none },
            // The sponge's relaxation u' = -s u: leapfrog is stable for s dt < 2; 0.5 keeps it accurate.
            sponge: self.effects.sponge.as_ref().map_or(none, |sp| 0.5 / sp.rate),
        }
    }

    /// Speed and acceleration scales known before the run: the profile's velocity, the inflow speed, the
    /// body force and the source buoyancy.
    pub fn initial_scales(&self) -> (f64, f64) {
        let mut accel =
            self.effects.body_force.as_ref().map(|g| g.iter().map(|x| x * x).sum::<f64>().sqrt()).unwrap_or(0.0);
        let mut speed = self.profile_velocity.abs();
        if let Some(s) = &self.source {
            speed = speed.max(s.velocity);
            accel += s.buoyancy.abs();
        }
        (speed, accel)
    }

    /// The longest step a run of this scene can take: the fixed one, or the stable step of fluid at
    /// rest at rho0 (speeds, accelerations and compression only shorten it).
    pub fn longest_dt(&self) -> f64 {
        self.fixed_dt.unwrap_or_else(|| self.stable_dt(0.0, 0.0, self.rho0).0)
    }

    /// The steps a run to `t_end` takes at the initial stable step (or the fixed one), that step, and
    /// what sets it.
    pub fn steps_to(&self, t_end: f64) -> (f64, f64, DtLimit) {
        let (u, a) = self.initial_scales();
        let (dt, which) = self.stable_dt(u, a, self.initial_max_density());
        let (dt, which) = self.fixed_dt.map_or((dt, which), |f| (f, DtLimit::Fixed));
        (t_end / dt, dt, which)
    }

    /// Refuses an end time given outside the scene (`flag`: "--until", or a sweep's `until`) where the
    /// scene's own time.end would be refused: more than MAX_STEPS steps, or MAX_SNAPSHOTS snapshots.
    pub fn check_end_time(&self, t_end: f64, flag: &str) -> Result<(), String> {
        let (steps, dt, which) = self.steps_to(t_end);
        if !(steps <= MAX_STEPS) {
            return Err(format!(
                "{flag} {}: {} would need about {steps:.2e} steps of {dt:.3e} ({}) to get there, more than {MAX_STEPS:.0e}, which cannot finish; give a smaller {flag}",
                Num(t_end),
                self.path.display(),
                which.set_by()
            ));
        }
        let snapshots = t_end / self.snapshot_interval;
        if !(snapshots <= MAX_SNAPSHOTS) {
            return Err(format!(
                "{flag} {}: {} would write {snapshots:.3e} snapshots (time.snapshot_interval = {}), more than {MAX_SNAPSHOTS}; give a smaller {flag} or raise time.snapshot_interval",
                Num(t_end),
                self.path.display(),
                Num(self.snapshot_interval)
            ));
        }
        Ok(())
    }
}
