//! Scenes: a TOML case file, checked completely before any work starts, resolved into a [`Case`].

mod eddy;
pub(crate) mod locate;
pub mod spec;

pub use eddy::{EddyProfile, eddy_viscosity, planar_plume_coefficient, self_similar_eddy_viscosity};

use crate::init::{site, sites_along};
use crate::kernel::KernelKind;
use spec::SceneSpec;
pub use spec::{EddyProfileKind, EosKind, ProfileKind};
use std::fmt;
use std::path::{Path, PathBuf};

/// A scene error: the file, the line, the key, what is wrong and what would be valid.
#[derive(Debug, Clone)]
pub struct SceneError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub key: String,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": `{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

#[derive(Clone, Debug)]
pub struct Eos {
    pub kind: EosKind,
    pub gamma: f64,
    pub background_pressure: f64,
}

/// The effects a scene simulates; the solver builds stages for these only.
#[derive(Clone, Debug, Default)]
pub struct Effects {
    pub pressure: Option<Eos>,
    /// Monaghan's Pi_ij: (alpha, beta).
    pub artificial_viscosity: Option<(f64, f64)>,
    /// Kinematic viscosity nu (with `eddy_profile`, its value at the source).
    pub viscosity: Option<f64>,
    /// A height-dependent eddy viscosity nu(z) = viscosity x phi(z) (`effects.viscosity.profile =
    /// "self_similar"`); scalar diffusivities derived from nu follow it.
    pub eddy_profile: Option<EddyProfile>,
    pub body_force: Option<Vec<f64>>,
    /// Particle shifting coefficient A.
    pub particle_shifting: Option<f64>,
    pub buoyancy: Option<Buoyancy>,
    pub tracer: Option<Tracer>,
    pub density_diffusion: Option<DensityDiffusion>,
    pub sponge: Option<Sponge>,
    pub outlet: Option<Outlet>,
}

/// The open outlet under the top: a buffer `depth` = layers dx thick (`cpu::outlet`).
#[derive(Clone, Copy, Debug)]
pub struct Outlet {
    pub layers: usize,
    pub depth: f64,
}

/// The absorbing layer under the open top: thickness d and the relaxation rate at the top.
#[derive(Clone, Copy, Debug)]
pub struct Sponge {
    pub thickness: f64,
    pub rate: f64,
}

/// Density diffusion (delta-SPH) in the continuity equation (docs/physics.md, docs/stability.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DensityDiffusion {
    /// delta in delta h c0.
    pub delta: f64,
    /// Diffuse the departure from the hydrostatic density (Fourtakas et al. 2019) rather than rho.
    pub hydrostatic: bool,
}

/// Buoyancy relative to the ambient (Boussinesq): N and the diffusivity kappa of b.
#[derive(Clone, Debug)]
pub struct Buoyancy {
    pub stratification: f64,
    pub diffusivity: f64,
    /// The diffusivity is nu / Pr (given as a Prandtl number or by default), so it follows a
    /// height-dependent eddy viscosity.
    pub follows_viscosity: bool,
}

/// A passive tracer with diffusivity kappa_c.
#[derive(Clone, Debug)]
pub struct Tracer {
    pub diffusivity: f64,
    /// The diffusivity is nu / Sc, so it follows a height-dependent eddy viscosity.
    pub follows_viscosity: bool,
}

/// rho_H(z) = rho0 (1 + k (surface - z))^exponent: Tait k = rho0 g / B, exponent 1/gamma; linear
/// k = g / c0^2, exponent 1; k = 0 (rho0 everywhere) without a vertical body force or pressure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HydrostaticProfile {
    pub rho0: f64,
    pub k: f64,
    pub surface: f64,
    pub exponent: f64,
}

impl HydrostaticProfile {
    pub fn density(&self, z: f64) -> f64 {
        self.rho0 * (1.0 + self.k * (self.surface - z)).max(0.0).powf(self.exponent)
    }
}

/// An inflow slot (2-D) or disc (3-D) in the base.
#[derive(Clone, Debug)]
pub struct Source {
    /// Horizontal coordinates of the centre (dimension - 1 of them).
    pub centre: Vec<f64>,
    /// Slot width or disc diameter.
    pub width: f64,
    pub velocity: f64,
    pub buoyancy: f64,
    /// Lattice columns of the base inside the slot or disc: the source injects through these, each
    /// dx^(dimension - 1) across.
    pub columns: usize,
    /// The area those columns cover, in the top-hat convention of [`Source::area`].
    pub resolved_area: f64,
}

impl Source {
    fn new(centre: Vec<f64>, width: f64, velocity: f64, buoyancy: f64, lo: &[f64], hi: &[f64], dx: f64) -> Source {
        let mut s = Source { centre, width, velocity, buoyancy, columns: 0, resolved_area: 0.0 };
        s.columns = s.lattice_columns(lo, hi, dx);
        let covered = s.columns as f64 * dx.powi(lo.len() as i32);
        let resolved = if lo.len() == 1 { covered } else { covered / std::f64::consts::PI };
        // A spacing that divides the width resolves it: keep the nominal value to the last bit, so that
        // such a run does not change with the rounding of columns x dx.
        let nominal = s.nominal_area(lo.len() + 1);
        s.resolved_area = if (resolved / nominal - 1.0).abs() < 1e-9 { nominal } else { resolved };
        s
    }

    /// Whether a horizontal position (the first dimension - 1 coordinates) lies in the slot or disc.
    /// A site on the edge counts as inside whatever the rounding of its coordinates: a slot n dx wide
    /// centred between two sites for an odd n has sites exactly on both edges, and a tie decided by
    /// rounding would make the source's width depend on the last bit of its centre.
    pub fn contains(&self, x: &[f64]) -> bool {
        let r2: f64 = self.centre.iter().zip(x).map(|(c, x)| (x - c) * (x - c)).sum();
        r2 <= 0.25 * self.width * self.width * (1.0 + 1e-9)
    }

    /// Columns of the base lattice (sites lo + (i + 1/2) dx, as `init::lattice` places them) that
    /// `contains` takes in, counted over the source's bounding box only.
    fn lattice_columns(&self, lo: &[f64], hi: &[f64], dx: f64) -> usize {
        let ranges: Vec<std::ops::Range<usize>> = (0..lo.len())
            .map(|k| {
                let n = sites_along(lo[k], hi[k], dx) as usize;
                let first = ((self.centre[k] - 0.5 * self.width - lo[k]) / dx - 1.0).floor().max(0.0) as usize;
                let last = (((self.centre[k] + 0.5 * self.width - lo[k]) / dx + 1.0).ceil().max(0.0) as usize).min(n);
                first.min(last)..last
            })
            .collect();
        let coordinate = |k: usize, i: usize| site(lo[k], i, dx);
        match ranges.len() {
            1 => ranges[0].clone().filter(|&i| self.contains(&[coordinate(0, i)])).count(),
            _ => ranges[0]
                .clone()
                .flat_map(|i| ranges[1].clone().map(move |j| (i, j)))
                .filter(|&(i, j)| self.contains(&[coordinate(0, i), coordinate(1, j)]))
                .count(),
        }
    }

    /// Top-hat source scales (docs/physics.md; no pi): area A (slot width, or disc radius squared),
    /// volume flux Q0 = A w0, momentum flux M0 = A w0^2, buoyancy flux F0 = A w0 b0. A is the area the
    /// lattice resolves (`resolved_area`): the source injects through whole columns of dx, so a slot
    /// 2.8 dx wide injects through 2 or 3 of them and a disc through the sites inside it, and these
    /// are the fluxes the run has (the eddy viscosity and the analysis use them).
    pub fn area(&self) -> f64 {
        self.resolved_area
    }

    /// A warning where the resolved area differs from the nominal one by more than 1 %: the fluxes
    /// then differ from what the scene's width implies, and the fix is a spacing that divides it.
    pub fn resolution_note(&self, dimension: usize, dx: f64) -> Option<String> {
        let ratio = self.resolved_area / self.nominal_area(dimension);
        if (ratio - 1.0).abs() <= 0.01 {
            return None;
        }
        let across = self.width / dx;
        let n = across.round().max(2.0);
        let (shape, fix) = if dimension == 3 {
            ("disc", "a finer spacing resolves it better".to_string())
        } else {
            // A slot n dx wide holds n columns unless its edges fall on sites, which happens for an odd
            // n centred between two sites or an even n centred on one.
            let spacing = if (across - n).abs() < 1e-6 {
                format!("the width is {n:.0} spacings")
            } else {
                format!("a spacing that divides the width (width / n, e.g. {} for n = {n:.0})", Num(self.width / n))
            };
            let fix = format!(
                "{spacing} resolves it when the slot's edges fall between sites (sites at domain.min + (i + 1/2) dx): centre it on a site for an odd count, between two for an even one"
            );
            ("slot", fix)
        };
        Some(format!(
            "note: the {shape} of width {} holds {} lattice column(s) of dx = {}, so it injects through {:+.1} % of its nominal area; Q0, M0, F0, the eddy viscosity and the analysis use the injected fluxes; {fix}",
            Num(self.width),
            self.columns,
            Num(dx),
            100.0 * (ratio - 1.0)
        ))
    }

    /// The area the scene asked for: the slot width, or the disc's radius squared.
    pub fn nominal_area(&self, dimension: usize) -> f64 {
        if dimension == 2 { self.width } else { 0.25 * self.width * self.width }
    }
}

/// A validated scene with everything that follows from it.
#[derive(Clone, Debug)]
pub struct Case {
    pub path: PathBuf,
    pub text: String,
    pub dimension: usize,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub periodic: Vec<bool>,
    pub dx: f64,
    pub h: f64,
    pub kernel: KernelKind,
    pub fill_lo: Vec<f64>,
    pub fill_hi: Vec<f64>,
    pub perturbation: f64,
    pub seed: u64,
    pub rho0: f64,
    pub c0: f64,
    pub base_layers: usize,
    pub profile: ProfileKind,
    pub profile_velocity: f64,
    pub t_end: f64,
    pub cfl: f64,
    pub snapshot_interval: f64,
    pub fixed_dt: Option<f64>,
    pub effects: Effects,
    pub source: Option<Source>,
    /// Particles crossing the top are removed.
    pub open_top: bool,
    /// The entrainment coefficient nu_T was derived from, if the scene gave one.
    pub entrainment: Option<f64>,
}

/// Which limit sets the time step.
/// More snapshots than this are a slip in time.snapshot_interval: each is a whole HDF5 file.
/// The largest acoustic CFL number a scene may give (dt = cfl h / (c + max|u|)). Leapfrog is stable
/// while the fastest mode's omega dt < 2; measured with the Wendland C2 kernel at h/dx = 1.3 (session
/// 11, docs/stability.md): cases/taylor_green_2d.toml runs to t = 3 and cases/hydrostatic_2d.toml to
/// t = 2 at 0.6, and both stop on the density guard at 0.7 (after 1,943 and 463 steps).
pub const MAX_CFL: f64 = 0.6;

/// A user's number in a message: as written for everyday magnitudes, with an exponent beyond them
/// (1e30, not thirty-one digits), and a `{:.N}` precision kept either way.
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        let everyday = v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs());
        match (everyday, f.precision()) {
            (true, Some(p)) => write!(f, "{v:.p$}"),
            (true, None) => write!(f, "{v}"),
            (false, Some(p)) => write!(f, "{v:.p$e}"),
            (false, None) => write!(f, "{v:e}"),
        }
    }
}

/// The largest entrainment coefficient a scene may give (see `viscosity`: the slender-flow limit).
pub const MAX_ENTRAINMENT: f64 = 0.3;

pub const MAX_SNAPSHOTS: f64 = 1e4;
/// A run of more steps than this cannot finish on any machine.
pub const MAX_STEPS: f64 = 1e10;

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

impl Case {
    /// The scene file's name without its directory (what a run directory records as its owner).
    pub fn file_name(&self) -> String {
        self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }

    pub fn load(path: &Path) -> Result<Case, SceneError> {
        let text = read_case_file(path).map_err(|message| SceneError {
            file: path.to_path_buf(),
            line: None,
            key: String::new(),
            message,
        })?;
        Case::from_text(path, &text)
    }

    pub fn from_text(path: &Path, text: &str) -> Result<Case, SceneError> {
        let spec: SceneSpec = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| locate::line_of_offset(text, s.start));
            let key = line.and_then(|l| locate::key_on_line(text, l)).unwrap_or_default();
            let mut message = plain_type_message(e.message().trim());
            if key == "dimension" {
                message = format!("{message}: give 2 or 3");
            }
            SceneError { file: path.to_path_buf(), line, key, message }
        })?;
        Validator { path, text }.resolve(spec)
    }

    pub fn vertical(&self) -> usize {
        self.dimension - 1
    }

    /// Lower corner of everything that holds particles: the domain and the base below it.
    pub fn grid_lo(&self) -> Vec<f64> {
        let mut lo = self.lo.clone();
        if self.base_layers > 0 {
            lo[self.vertical()] -= self.base_layers as f64 * self.dx;
        }
        lo
    }

    /// Lattice sites per axis of the fluid fill.
    pub fn fill_counts(&self) -> Vec<usize> {
        (0..self.dimension).map(|k| sites_along(self.fill_lo[k], self.fill_hi[k], self.dx) as usize).collect()
    }

    pub fn fluid_count(&self) -> usize {
        self.fill_counts().iter().product()
    }

    /// Lattice sites of one horizontal layer of the domain (a base or outlet layer).
    pub fn sites_across(&self) -> usize {
        (0..self.vertical()).map(|k| sites_along(self.lo[k], self.hi[k], self.dx) as usize).product()
    }

    pub fn base_count(&self) -> usize {
        if self.base_layers == 0 {
            return 0;
        }
        self.sites_across() * self.base_layers
    }

    /// Particles of the initial fill that start in the outlet's buffer (the lattice's layers at or above
    /// its bottom; perturbation aside), of `fluid_count`.
    pub fn outlet_count(&self) -> usize {
        let Some(o) = &self.effects.outlet else { return 0 };
        let v = self.vertical();
        let counts = self.fill_counts();
        let bottom = self.hi[v] - o.depth;
        let layers = (0..counts[v]).filter(|&k| site(self.fill_lo[v], k, self.dx) >= bottom).count();
        counts.iter().enumerate().filter(|&(k, _)| k != v).map(|(_, c)| c).product::<usize>() * layers
    }

    pub fn particle_count(&self) -> usize {
        self.fluid_count() + self.base_count()
    }

    /// Sound speed at density rho: c0 for the linear equation of state, c0 (rho/rho0)^((gamma-1)/2) for
    /// Tait (c^2 = dp/drho).
    pub fn sound_speed(&self, rho: f64) -> f64 {
        match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                self.c0 * (rho / self.rho0).max(0.0).powf(0.5 * (gamma - 1.0))
            }
            _ => self.c0,
        }
    }

    /// The hydrostatic density profile of the body force, rho_H(z) (the `hydrostatic` initial profile,
    /// src/init.rs): the equation of state's density at the pressure p_b + rho0 g (surface - z), with
    /// the surface at the top of the fill and g the downward vertical body force.
    pub fn hydrostatic_profile(&self) -> HydrostaticProfile {
        let v = self.vertical();
        let g = self.effects.body_force.as_ref().map_or(0.0, |b| -b[v]);
        let (k, exponent) = match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                (self.rho0 * g / (self.rho0 * self.c0 * self.c0 / gamma), 1.0 / gamma)
            }
            Some(Eos { kind: EosKind::Linear, .. }) => (g / (self.c0 * self.c0), 1.0),
            None => (0.0, 1.0),
        };
        HydrostaticProfile { rho0: self.rho0, k, surface: self.fill_hi[v], exponent }
    }

    /// The density at which the equation of state gives p_b + dp (rho0 without pressure).
    pub fn density_at_excess(&self, dp: f64) -> f64 {
        match &self.effects.pressure {
            Some(Eos { kind: EosKind::Tait, gamma, .. }) => {
                self.rho0 * (1.0 + dp * gamma / (self.rho0 * self.c0 * self.c0)).max(0.0).powf(1.0 / gamma)
            }
            Some(Eos { kind: EosKind::Linear, .. }) => self.rho0 + dp / (self.c0 * self.c0),
            None => self.rho0,
        }
    }

    /// The largest density of the initial state, where the run's first acoustic limit takes the sound
    /// speed: the hydrostatic profile's at the lowest base layer, the Taylor-Green pressure maximum
    /// rho0 U^2 / 2, or the rest density.
    pub fn initial_max_density(&self) -> f64 {
        match self.profile {
            ProfileKind::Hydrostatic => {
                let v = self.vertical();
                let lowest = if self.base_layers > 0 { site(self.grid_lo()[v], 0, self.dx) } else { self.fill_lo[v] };
                self.hydrostatic_profile().density(lowest)
            }
            ProfileKind::TaylorGreen => self.density_at_excess(0.5 * self.rho0 * self.profile_velocity.powi(2)),
            ProfileKind::Rest => self.rho0,
        }
    }

    /// The density that density diffusion leaves alone: rho_H of the body force with the hydrostatic
    /// correction, the uniform rest density rho0 without it.
    pub fn diffusion_reference(&self) -> HydrostaticProfile {
        let hp = self.hydrostatic_profile();
        match &self.effects.density_diffusion {
            Some(d) if d.hydrostatic => hp,
            _ => HydrostaticProfile { k: 0.0, ..hp },
        }
    }

    /// Time-step limits (Monaghan 1992; Morris, Fox & Zhu 1997, eqs. 8-10) for the largest speed,
    /// acceleration and density; returns the binding limit. The acoustic limit uses the sound speed at
    /// the largest density, which exceeds c0 when the fluid is compressed.
    pub fn stable_dt(&self, max_speed: f64, max_accel: f64, max_density: f64) -> (f64, DtLimit) {
        let c = self.sound_speed(max_density).max(self.c0);
        let mut dt = self.cfl * self.h / (c + max_speed);
        let mut limit = DtLimit::Acoustic;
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
        if diffusivity > 0.0 {
            let dv = 0.125 * self.h * self.h / diffusivity;
            if dv < dt {
                dt = dv;
                limit = DtLimit::Viscous;
            }
        }
        // Density diffusion is a diffusion of rho with diffusivity delta h c0: the same explicit limit.
        if let Some(dd) = &self.effects.density_diffusion {
            let dd = 0.125 * self.h / (dd.delta * self.c0);
            if dd < dt {
                dt = dd;
                limit = DtLimit::DensityDiffusion;
            }
        }
        if max_accel > 0.0 {
            let da = 0.25 * (self.h / max_accel).sqrt();
            if da < dt {
                dt = da;
                limit = DtLimit::Force;
            }
        }
        // The buoyancy oscillation w'' = -N^2 w: leapfrog is stable for N dt < 2; 0.25 keeps its phase
        // error below 0.3 % per period.
        let n = self.effects.buoyancy.as_ref().map_or(0.0, |b| b.stratification);
        if n > 0.0 && 0.25 / n < dt {
            dt = 0.25 / n;
            limit = DtLimit::Buoyancy;
        }
        // The sponge's relaxation u' = -s u: leapfrog is stable for s dt < 2; 0.5 keeps it accurate.
        if let Some(sp) = &self.effects.sponge {
            if 0.5 / sp.rate < dt {
                dt = 0.5 / sp.rate;
                limit = DtLimit::Sponge;
            }
        }
        (dt, limit)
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

    /// The box fluid must stay in (the step guard): the grid (domain and base) widened by one kernel
    /// support on non-periodic axes; unbounded on periodic ones (positions wrap). Fluid beyond it went
    /// through the base or out of a closed side.
    pub fn guard_box(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = self.grid_lo();
        (0..self.dimension)
            .map(|k| if self.periodic[k] { (-1e30, 1e30) } else { (lo[k] - 2.0 * self.h, self.hi[k] + 2.0 * self.h) })
            .unzip()
    }

    /// Fixed-particle layers below the domain: the base, and the inflow buffer inside it.
    pub fn base_depth(&self) -> f64 {
        self.base_layers as f64 * self.dx
    }

    /// Bytes held per particle by the CPU solver (the arrays are listed in `crate::plan::cpu_arrays`).
    pub fn bytes_per_particle(&self, real_bytes: usize) -> usize {
        crate::plan::bytes_per_particle(&crate::plan::cpu_arrays(self), real_bytes)
    }

    /// Transported scalars per particle (buoyancy, tracer).
    pub fn scalar_count(&self) -> usize {
        self.effects.buoyancy.is_some() as usize + self.effects.tracer.is_some() as usize
    }

    /// Base particles inside the source (the inflow buffer), of `base_count`.
    pub fn inflow_count(&self) -> usize {
        self.source.as_ref().map_or(0, |src| src.columns * self.base_layers)
    }

    /// Particle slots the GPU path allocates for a run of `duration` from `particles` particles. Without
    /// an inflow the count never grows. With one, each inflow column injects one particle per dx/w0
    /// (src/cpu/inject.rs), and in the worst case (nothing leaves through the top) all of them stay.
    /// An outlet lets ambient in where the flow comes down, about as much as leaves elsewhere (the
    /// volume under its fixed pressure stays), so it adds one buffer's worth of slots for the swings.
    pub fn capacity(&self, particles: usize, duration: f64) -> usize {
        let outlet = self.effects.outlet.map_or(0, |o| self.sites_across() * o.layers);
        let Some(src) = &self.source else { return particles + outlet };
        let columns = self.inflow_count() / self.base_layers.max(1);
        let per_column = (src.velocity * duration.max(0.0) / self.dx).ceil() as usize + 1;
        particles + columns * per_column + outlet
    }

    /// Cells of the neighbour grid (each holds three u32: count, start, next).
    pub fn cell_count(&self) -> f64 {
        let lo = self.grid_lo();
        (0..self.dimension).map(|k| ((self.hi[k] - lo[k]) / self.h).floor().max(1.0)).product()
    }

    pub fn memory_estimate(&self, real_bytes: usize) -> usize {
        self.particle_count() * self.bytes_per_particle(real_bytes) + 12 * self.cell_count() as usize
    }

    /// Refuses a domain so far from the origin that positions in reals of `real_bytes` bytes are
    /// resolved to more than 1 % of the particle spacing there. Pair distances (up to 2h) are then off
    /// by over 1 % of dx, so the kernel's gradients by as much, beyond anything the f32 comparisons
    /// allow (tests/suite/gpu_run.rs), and a step's displacement at Mach 0.1, about 0.03 dx, is rounded by a
    /// third. At the origin a domain would need 84,000 particles across to reach that in f32.
    pub fn check_precision(&self, real_bytes: usize) -> Result<(), String> {
        let reach = self.grid_lo().iter().chain(&self.hi).fold(0.0f64, |m, x| m.max(x.abs()));
        let epsilon = if real_bytes == 8 { f64::EPSILON } else { f32::EPSILON as f64 };
        let resolution = reach * epsilon;
        if resolution > 0.01 * self.dx {
            return Err(format!(
                "{}: domain: the domain reaches {reach:.3e} from the origin, where {} positions are resolved to {:.2} particle spacings (at most 0.01 keeps pair distances and steps accurate); move the domain to the origin (domain.min and domain.max){}",
                self.path.display(),
                if real_bytes == 8 { "f64" } else { "f32" },
                resolution / self.dx,
                if real_bytes == 8 { "" } else { ", or run in f64 on the CPU (--backend cpu --precision f64)" }
            ));
        }
        // A step moves the flow by u dt = cfl h u/(c0 + u), a small fraction of dx at a low Mach
        // number; positions rounded to a third of that lose a third of every step's motion.
        let (speed, _) = self.initial_scales();
        let motion = speed * self.longest_dt();
        if speed > 0.0 && resolution > motion / 3.0 {
            return Err(format!(
                "{}: a step moves the flow (at {speed}) by {motion:.3e}, but {} positions {reach:.3e} from the origin are resolved to {resolution:.3e}, more than a third of that motion; raise fluid.mach or lower fluid.sound_speed (longer steps){}",
                self.path.display(),
                if real_bytes == 8 { "f64" } else { "f32" },
                if real_bytes == 8 { "" } else { ", or run in f64 on the CPU (--backend cpu --precision f64)" }
            ));
        }
        Ok(())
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
                "{flag} {t_end}: {} would need about {steps:.2e} steps of {dt:.3e} ({}) to get there, more than {MAX_STEPS:.0e}, which cannot finish; give a smaller {flag}",
                self.path.display(),
                which.set_by()
            ));
        }
        let snapshots = t_end / self.snapshot_interval;
        if !(snapshots <= MAX_SNAPSHOTS) {
            return Err(format!(
                "{flag} {t_end}: {} would write {snapshots:.3e} snapshots (time.snapshot_interval = {}), more than {MAX_SNAPSHOTS}; give a smaller {flag} or raise time.snapshot_interval",
                self.path.display(),
                self.snapshot_interval
            ));
        }
        Ok(())
    }

    /// The stages one step runs, in order, for this scene's effects.
    pub fn stages(&self) -> Vec<String> {
        let scalars: Vec<&str> =
            [(self.effects.buoyancy.is_some(), "buoyancy"), (self.effects.tracer.is_some(), "tracer")]
                .iter()
                .filter(|(on, _)| *on)
                .map(|&(_, name)| name)
                .collect();
        let with_scalars = |what: &str| {
            if scalars.is_empty() { what.to_string() } else { format!("{what}, {}", scalars.join(", ")) }
        };
        let mut s = vec![format!("kick (half step: {})", with_scalars("velocity, density"))];
        s.push(if self.periodic.iter().any(|&p| p) {
            "drift + periodic wrap".to_string()
        } else {
            "drift".to_string()
        });
        if self.source.is_some() {
            s.push("inject (inflow buffer: particles crossing the base top become fluid)".into());
        }
        if self.effects.outlet.is_some() {
            s.push("outlet transfer (fluid rising into the outlet joins it; outlet particles descending out of it become fluid and are replaced at its top)".into());
            s.push("remove (outlet particles above the open top)".into());
        } else if self.open_top {
            s.push("remove (fluid above the open top)".into());
        }
        s.push("bin (cell index and count)".into());
        s.push("scan (exclusive prefix sum over cells)".into());
        s.push("scatter (reorder particles by cell)".into());
        let mut eos = if self.effects.pressure.is_some() {
            "eos (neighbour records with the pressure term p/rho^2".to_string()
        } else {
            "eos (neighbour records, no pressure".to_string()
        };
        if let Some(dd) = &self.effects.density_diffusion {
            eos.push_str(if dd.hydrostatic {
                "; rho - rho_H for density diffusion)"
            } else {
                "; rho for density diffusion)"
            });
        } else {
            eos.push(')');
        }
        if self.effects.outlet.is_some() {
            s.push("outlet (buffer particles take the fluid's velocity one h below the buffer, straight under them, and the ambient's density)".into());
        }
        s.push(eos);
        let mut terms = vec!["continuity"];
        if self.effects.pressure.is_some() {
            terms.push("pressure");
        }
        if self.effects.artificial_viscosity.is_some() {
            terms.push("artificial viscosity");
        }
        if self.effects.viscosity.is_some() {
            terms.push("viscosity");
        }
        if let Some(dd) = &self.effects.density_diffusion {
            terms.push(if dd.hydrostatic {
                "density diffusion (delta-SPH, hydrostatic correction)"
            } else {
                "density diffusion (delta-SPH)"
            });
        }
        if self.effects.particle_shifting.is_some() {
            terms.push("shifting gradients");
        }
        let diffusion: Vec<String> = scalars.iter().map(|n| format!("{n} diffusion")).collect();
        terms.extend(diffusion.iter().map(|x| x.as_str()));
        s.push(format!("rates, one neighbour pass ({})", terms.join(", ")));
        if let Some(b) = &self.effects.buoyancy {
            s.push(if b.stratification > 0.0 {
                "buoyancy (b along the vertical, -w N^2)".to_string()
            } else {
                "buoyancy (b along the vertical)".to_string()
            });
        }
        if self.effects.sponge.is_some() {
            s.push(
                if self.effects.buoyancy.is_some() {
                    "sponge (relax w and b towards rest in the layer under the top)"
                } else {
                    "sponge (relax w towards rest in the layer under the top)"
                }
                .into(),
            );
        }
        let mut kick = "kick (half step)".to_string();
        if self.effects.body_force.is_some() {
            kick.push_str(" + body force");
        }
        s.push(kick);
        if self.effects.particle_shifting.is_some() {
            s.push("shift (Fickian particle shifting with Taylor correction)".into());
        }
        s.push("time-step control".into());
        s
    }
}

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

    fn source(
        &self,
        src: &spec::SourceSpec,
        d: usize,
        dom: &spec::DomainSpec,
        dx: f64,
        base_layers: usize,
    ) -> Result<Source, SceneError> {
        if base_layers == 0 {
            return Err(self.err("source", "sits in the base, but the scene has no [base]; add [base] with layers"));
        }
        if src.centre.len() != d - 1 {
            return Err(self.err(
                "source.centre",
                format!(
                    "has {} components; in a {d}-D scene the source centre needs {} (its horizontal coordinates; the source sits on the base)",
                    src.centre.len(),
                    d - 1
                ),
            ));
        }
        self.vector("source.centre", &src.centre, d - 1)?;
        self.positive("source.width", src.width)?;
        self.positive("source.velocity", src.velocity)?;
        if !src.buoyancy.is_finite() {
            return Err(self.err("source.buoyancy", format!("is {}; give a finite value", Num(src.buoyancy))));
        }
        if src.width < 2.0 * dx {
            return Err(self.err(
                "source.width",
                format!(
                    "is {}, less than two particle spacings (dx = {}); widen it or reduce dx",
                    Num(src.width),
                    Num(dx)
                ),
            ));
        }
        for k in 0..d - 1 {
            let (a, b) = (src.centre[k] - 0.5 * src.width, src.centre[k] + 0.5 * src.width);
            if a < dom.min[k] || b > dom.max[k] {
                return Err(self.err(
                    "source.centre",
                    format!(
                        "the source spans {a}..{b} along axis {k}, outside the domain {}..{}",
                        dom.min[k], dom.max[k]
                    ),
                ));
            }
        }
        for k in 0..d - 1 {
            let across = dom.max[k] - dom.min[k];
            // A jet or plume entrains the ambient beside it and the ambient flows back down beside it;
            // a source over most of the box leaves neither (even 20 widths proved narrow for the planar
            // jet, docs/validation.md), so what runs is no free shear flow.
            if src.width > 0.5 * across {
                return Err(self.err(
                    "source.width",
                    format!(
                        "is {}, more than half the domain's width along axis {k} ({across}): a jet or plume needs ambient fluid beside it to entrain; widen the domain to many source widths or narrow the source",
                        Num(src.width)
                    ),
                ));
            }
        }
        let horizontal = d - 1;
        Ok(Source::new(
            src.centre.clone(),
            src.width,
            src.velocity,
            src.buoyancy,
            &dom.min[..horizontal],
            &dom.max[..horizontal],
            dx,
        ))
    }

    /// nu (at the source, for a height-dependent profile) and the profile.
    fn viscosity(
        &self,
        v: &spec::ViscositySpec,
        source: Option<&Source>,
        d: usize,
        dom: &spec::DomainSpec,
        buoyancy: Option<&spec::BuoyancySpec>,
    ) -> Result<(f64, Option<EddyProfile>), SceneError> {
        if v.profile == EddyProfileKind::SelfSimilar {
            const KEY: &str = "effects.viscosity.profile";
            if v.entrainment.is_none() {
                return Err(self.err(
                    KEY,
                    "\"self_similar\" derives nu_T(z) from the entrainment coefficient: give `entrainment` (with a [source]) instead of `nu`",
                ));
            }
            if d != 2 {
                return Err(self.err(
                    KEY,
                    "\"self_similar\" is for 2-D scenes: the round jet's constant nu_T is already self-similar (docs/physics.md), and the round plume's profile is not implemented; remove it",
                ));
            }
            if v.reference_height.is_some() {
                return Err(self.err(
                    "effects.viscosity.reference_height",
                    "matches a constant nu_T at one height; the \"self_similar\" profile matches every height: remove one of them",
                ));
            }
            if let Some(b) = buoyancy {
                if b.diffusivity.is_some() && source.is_some_and(|s| s.buoyancy != 0.0) {
                    return Err(self.err(
                        "effects.buoyancy.diffusivity",
                        "is constant, but the \"self_similar\" line plume needs the buoyancy's diffusivity to follow nu_T(z): give `prandtl` instead",
                    ));
                }
            }
        }
        match (v.nu, v.entrainment) {
            (Some(nu), None) => {
                self.positive("effects.viscosity.nu", nu)?;
                if v.reference_height.is_some() {
                    return Err(self.err("effects.viscosity.reference_height", "is used only with `entrainment`"));
                }
                Ok((nu, None))
            }
            (None, Some(alpha)) => {
                // nu_T follows from self-similarity under the boundary-layer approximation, which needs
                // a slender flow: a jet's top-hat half-width grows as db/dz = 2 alpha (6 alpha/5 in a
                // round plume; Morton, Taylor & Turner 1956), so alpha = 0.3 already spreads it at 31
                // degrees. Measured top-hat alpha are about 0.05-0.16 (Carazzo, Kaminski & Tait 2006).
                if !(alpha.is_finite() && alpha > 0.0 && alpha <= MAX_ENTRAINMENT) {
                    return Err(self.err(
                        "effects.viscosity.entrainment",
                        format!(
                            "is {}; give the top-hat entrainment coefficient, 0 < alpha <= {MAX_ENTRAINMENT} (about 0.1): a larger one spreads the flow too widely for the slender-flow argument nu_T comes from",
                            Num(alpha)
                        ),
                    ));
                }
                let Some(src) = source else {
                    return Err(self.err(
                        "effects.viscosity.entrainment",
                        "derives nu_T from the source's scales, but the scene has no [source]; give `nu` instead",
                    ));
                };
                if v.profile == EddyProfileKind::SelfSimilar {
                    let prandtl = buoyancy.and_then(|b| b.prandtl).unwrap_or(1.0);
                    if !(prandtl.is_finite() && prandtl > 0.0) {
                        return Err(self.err(
                            "effects.buoyancy.prandtl",
                            format!("is {}; give a turbulent Prandtl number > 0 (0.7-1 is usual)", Num(prandtl)),
                        ));
                    }
                    return self_similar_eddy_viscosity(src, alpha, dom.min[d - 1], prandtl)
                        .map(|(nu, p)| (nu, Some(p)))
                        .map_err(|m| self.err("effects.buoyancy.prandtl", m));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                let z_ref = v.reference_height.unwrap_or(0.5 * height);
                if !(z_ref.is_finite() && z_ref > 0.0 && z_ref <= height) {
                    return Err(self.err(
                        "effects.viscosity.reference_height",
                        format!(
                            "is {}; give a height above the source within the domain (0 < z <= {height})",
                            Num(z_ref)
                        ),
                    ));
                }
                Ok((eddy_viscosity(d, src, alpha, z_ref), None))
            }
            (Some(_), Some(_)) => {
                Err(self.err("effects.viscosity.entrainment", "give either `nu` or `entrainment`, not both"))
            }
            (None, None) => Err(self.err(
                "effects.viscosity",
                "needs `nu` (a kinematic or eddy viscosity) or `entrainment` (alpha, with a [source])",
            )),
        }
    }

    fn resolve(&self, s: SceneSpec) -> Result<Case, SceneError> {
        let d = s.dimension;
        if d != 2 && d != 3 {
            return Err(self.err("dimension", format!("is {d}; it must be 2 or 3")));
        }
        let dom = &s.domain;
        self.vector("domain.min", &dom.min, d)?;
        self.vector("domain.max", &dom.max, d)?;
        if dom.periodic.len() != d {
            return Err(self.err(
                "domain.periodic",
                format!("has {} entries; a {d}-D scene needs {d} (true or false per axis)", dom.periodic.len()),
            ));
        }
        for k in 0..d {
            if dom.max[k] <= dom.min[k] {
                return Err(self.err(
                    "domain.max",
                    format!("axis {k}: max {} is not above min {}; give max > min", dom.max[k], dom.min[k]),
                ));
            }
        }

        let p = &s.particles;
        let dx = p.spacing;
        self.positive("particles.spacing", dx)?;
        if !(p.h_over_dx.is_finite() && p.h_over_dx >= 1.0 && p.h_over_dx <= 4.0) {
            return Err(self.err(
                "particles.h_over_dx",
                format!(
                    "is {}; h must not be smaller than dx, and above 4 the neighbour count explodes: give 1 to 4 (1.2-2 is usual)",
                    Num(p.h_over_dx)
                ),
            ));
        }
        let h = p.h_over_dx * dx;
        for k in 0..d {
            let len = dom.max[k] - dom.min[k];
            if dx > len {
                return Err(self.err(
                    "particles.spacing",
                    format!("dx = {dx} is larger than the domain's extent {len} along axis {k}"),
                ));
            }
            if dom.periodic[k] {
                let n = len / dx;
                if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
                    return Err(self.err(
                        "particles.spacing",
                        format!(
                            "the periodic axis {k} has length {len}, which is {n:.4} spacings; a periodic lattice needs a whole number: use dx = {}",
                            len / n.round().max(1.0)
                        ),
                    ));
                }
                if len < 6.0 * h {
                    return Err(self.err(
                        "domain.max",
                        format!(
                            "the periodic axis {k} is {len} long, less than three kernel supports (6h = {}); enlarge it or reduce dx",
                            6.0 * h
                        ),
                    ));
                }
            }
        }

        let fill = &p.fill;
        let fill_lo = fill.min.clone().unwrap_or_else(|| dom.min.clone());
        let fill_hi = fill.max.clone().unwrap_or_else(|| dom.max.clone());
        self.vector("particles.fill.min", &fill_lo, d)?;
        self.vector("particles.fill.max", &fill_hi, d)?;
        for k in 0..d {
            if fill_lo[k] < dom.min[k] - 1e-12 || fill_hi[k] > dom.max[k] + 1e-12 {
                return Err(self.err(
                    "particles.fill",
                    format!("the fill box leaves the domain along axis {k}; keep it within domain.min..domain.max"),
                ));
            }
            if fill_hi[k] - fill_lo[k] < dx {
                return Err(self.err(
                    "particles.fill.max",
                    format!("the fill box is thinner than dx along axis {k}; it would hold no particle"),
                ));
            }
            if dom.periodic[k] && (fill_lo[k] > dom.min[k] + 1e-12 || fill_hi[k] < dom.max[k] - 1e-12) {
                return Err(self.err(
                    "particles.fill",
                    format!("axis {k} is periodic, so the fill must span it whole (min and max as the domain's)"),
                ));
            }
        }
        if !(fill.perturbation.is_finite() && (0.0..0.5).contains(&fill.perturbation)) {
            return Err(self.err(
                "particles.fill.perturbation",
                format!("is {}; give a fraction of dx in [0, 0.5)", Num(fill.perturbation)),
            ));
        }

        let fl = &s.fluid;
        self.positive("fluid.density", fl.density)?;
        // The GPU and --precision f32 hold masses (rho0 dx^D) and pressures (rho0 c0^2) in f32, whose
        // normal range is 1e-38..3e38; this range leaves room for both in any unit system.
        if !(1e-12..=1e12).contains(&fl.density) {
            return Err(self.err(
                "fluid.density",
                format!(
                    "is {:e}; give a value in 1e-12..1e12 (masses and pressures built from it must fit in f32)",
                    fl.density
                ),
            ));
        }
        let c0 = match (fl.sound_speed, fl.mach) {
            (Some(c), None) => {
                self.positive("fluid.sound_speed", c)?;
                if fl.velocity_scale.is_some() {
                    return Err(self.err(
                        "fluid.velocity_scale",
                        "is used only with `mach`; remove it or give `mach` instead of `sound_speed`",
                    ));
                }
                c
            }
            (None, Some(m)) => {
                if !(m.is_finite() && m > 0.0 && m <= 0.3) {
                    return Err(self.err(
                        "fluid.mach",
                        format!("is {}; weakly compressible SPH needs a low Mach number, 0 < mach <= 0.3 (density varies as mach^2; 0.1 is usual)", Num(m)),
                    ));
                }
                let Some(u) = fl.velocity_scale else {
                    return Err(self.err(
                        "fluid.mach",
                        "needs `velocity_scale` (the flow's largest speed), from which c0 = velocity_scale / mach",
                    ));
                };
                self.positive("fluid.velocity_scale", u)?;
                u / m
            }
            (Some(_), Some(_)) => {
                return Err(
                    self.err("fluid.mach", "give either `sound_speed` or `mach` (with `velocity_scale`), not both")
                );
            }
            (None, None) => {
                return Err(self.err("fluid", "needs `sound_speed`, or `mach` with `velocity_scale`"));
            }
        };
        if !(fl.density * c0 * c0 <= 1e30) {
            return Err(self.err(
                "fluid",
                format!(
                    "the pressure scale rho0 c0^2 (density {:e}, sound speed {c0:e}) is above 1e30, too near f32's limit (3e38) for the pressure terms; give smaller values",
                    fl.density
                ),
            ));
        }

        let base_layers = match &s.base {
            None => 0,
            Some(b) => {
                let v = d - 1;
                if dom.periodic[v] {
                    return Err(self.err(
                        "base",
                        format!("a fixed base needs a non-periodic vertical axis, but domain.periodic[{v}] is true; make it false or remove [base]"),
                    ));
                }
                let need = (2.0 * h / dx - 1e-9).ceil() as usize;
                if b.layers < need || b.layers > 64 {
                    return Err(self.err(
                        "base.layers",
                        format!("is {}; the base must be at least the kernel support thick (2h = {:.4} = {need} layers) and at most 64 layers", b.layers, 2.0 * h),
                    ));
                }
                b.layers
            }
        };

        let e = &s.effects;
        let pressure = match &e.pressure {
            None => None,
            Some(ps) => {
                if ps.equation_of_state == EosKind::Linear && ps.gamma.is_some() {
                    return Err(self.err(
                        "effects.pressure.gamma",
                        "is the Tait equation's exponent, but equation_of_state is \"linear\": remove gamma or set equation_of_state = \"tait\"",
                    ));
                }
                let gamma = ps.gamma.unwrap_or(spec::DEFAULT_GAMMA);
                if !(gamma.is_finite() && (1.0..=10.0).contains(&gamma)) {
                    return Err(self.err(
                        "effects.pressure.gamma",
                        format!("is {}; give 1 to 10 (7 for water-like Tait)", Num(gamma)),
                    ));
                }
                if !(ps.background_pressure.is_finite() && ps.background_pressure >= 0.0) {
                    return Err(self.err(
                        "effects.pressure.background_pressure",
                        format!("is {}; give a finite value >= 0", Num(ps.background_pressure)),
                    ));
                }
                // A background pressure only offsets p, but rounding in p/rho^2 grows with it: beyond the
                // stiffness rho0 c0^2 the pressure gradient drowns in the offset's round-off.
                if ps.background_pressure > fl.density * c0 * c0 {
                    return Err(self.err(
                        "effects.pressure.background_pressure",
                        format!(
                            "is {}, more than the stiffness rho0 c0^2 = {:.4e}; a few per cent of it is usual (it only counters tensile instability)",
                            Num(ps.background_pressure),
                            fl.density * c0 * c0
                        ),
                    ));
                }
                Some(Eos { kind: ps.equation_of_state, gamma, background_pressure: ps.background_pressure })
            }
        };
        let artificial_viscosity = match &e.artificial_viscosity {
            None => None,
            Some(av) => {
                for (key, v) in [("alpha", av.alpha), ("beta", av.beta)] {
                    if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                        return Err(self.err(
                            &format!("effects.artificial_viscosity.{key}"),
                            format!("is {}; give 0 to 10", Num(v)),
                        ));
                    }
                }
                Some((av.alpha, av.beta))
            }
        };
        let body_force = match &e.body_force {
            None => None,
            Some(b) => {
                self.vector("effects.body_force.acceleration", &b.acceleration, d)?;
                if !b.acceleration.iter().map(|x| x * x).sum::<f64>().is_finite() {
                    return Err(
                        self.err("effects.body_force.acceleration", "its magnitude overflows; give smaller components")
                    );
                }
                Some(b.acceleration.clone())
            }
        };

        let particle_shifting = match &e.particle_shifting {
            None => None,
            Some(sh) => {
                if !(sh.coefficient.is_finite() && sh.coefficient > 0.0 && sh.coefficient <= 10.0) {
                    return Err(self.err(
                        "effects.particle_shifting.coefficient",
                        format!("is {}; give 0 < A <= 10 (Lind et al. 2012 use 2)", Num(sh.coefficient)),
                    ));
                }
                Some(sh.coefficient)
            }
        };

        let density_diffusion = match &e.density_diffusion {
            None => None,
            Some(dd) => {
                if !(dd.delta.is_finite() && dd.delta > 0.0 && dd.delta <= 1.0) {
                    return Err(self.err(
                        "effects.density_diffusion.delta",
                        format!("is {}; give 0 < delta <= 1 (0.1 is usual: Molteni & Colagrossi 2009)", Num(dd.delta)),
                    ));
                }
                if pressure.is_none() {
                    return Err(self.err(
                        "effects.density_diffusion",
                        "diffuses the density, which acts on the flow only through the pressure: add [effects.pressure] or remove it",
                    ));
                }
                Some(DensityDiffusion { delta: dd.delta, hydrostatic: dd.hydrostatic })
            }
        };

        if dom.open_top && dom.periodic[d - 1] {
            return Err(self.err(
                "domain.open_top",
                format!("an open top needs a non-periodic vertical axis, but domain.periodic[{}] is true", d - 1),
            ));
        }
        let source = match &s.source {
            None => None,
            Some(src) => Some(self.source(src, d, dom, dx, base_layers)?),
        };
        if let Some(src) = &source {
            if src.velocity > 0.3 * c0 {
                return Err(self.err(
                    "source.velocity",
                    format!(
                        "is {}, Mach {:.3} against c0 = {}; weakly compressible SPH needs velocity <= 0.3 c0 (raise fluid.sound_speed to at least {:.4})",
                        Num(src.velocity),
                        Num(src.velocity / c0),
                        Num(c0),
                        Num(src.velocity / 0.3)
                    ),
                ));
            }
        }
        if let Some(src) = &source
            && src.buoyancy != 0.0
        {
            // The plume's own velocity scale, which buoyancy reaches above any source (MTT top-hat,
            // ../shared/REFERENCE.md): planar (F0/(2 alpha))^(1/3); round, where the plume is as wide as
            // the disc (b = 6 alpha z/5 = r0), (5/(6 alpha)) (9 alpha F0/10)^(1/3) z^(-1/3).
            let alpha = e.viscosity.as_ref().and_then(|v| v.entrainment).unwrap_or(0.1);
            let f0 = src.area() * src.velocity * src.buoyancy.abs();
            let w = if d == 2 {
                (f0 / (2.0 * alpha)).cbrt()
            } else {
                // r0 of the resolved disc (area() is r^2 in the top-hat convention).
                let z = 5.0 * src.area().sqrt() / (6.0 * alpha);
                5.0 / (6.0 * alpha) * (0.9 * alpha * f0).cbrt() / z.cbrt()
            };
            if w > 0.3 * c0 {
                return Err(self.err(
                    "source.buoyancy",
                    format!(
                        "is {}: the plume's velocity scale is about {:.4} (MTT with alpha = {alpha}), Mach {:.3} against c0 = {}; weakly compressible SPH needs <= 0.3 c0: raise the sound speed to at least {:.4} or lower the buoyancy",
                        Num(src.buoyancy),
                        Num(w),
                        Num(w / c0),
                        Num(c0),
                        Num(w / 0.3)
                    ),
                ));
            }
        }
        let (viscosity, eddy_profile) = match &e.viscosity {
            None => (None, None),
            Some(v) => {
                let (nu, profile) = self.viscosity(v, source.as_ref(), d, dom, e.buoyancy.as_ref())?;
                (Some(nu), profile)
            }
        };
        let entrainment = e.viscosity.as_ref().and_then(|v| v.entrainment);
        let scalar_diffusivity = |key: &str, number: Option<f64>, number_name: &str, given: Option<f64>| {
            match (number, given) {
                (Some(_), Some(_)) => Err(self.err(
                    &format!("{key}.diffusivity"),
                    format!("give either `{number_name}` or `diffusivity`, not both"),
                )),
                (None, Some(k)) => {
                    if !(k.is_finite() && k >= 0.0) {
                        return Err(
                            self.err(&format!("{key}.diffusivity"), format!("is {}; give a finite value >= 0", Num(k)))
                        );
                    }
                    Ok(k)
                }
                (Some(pr), None) => {
                    self.positive(&format!("{key}.{number_name}"), pr)?;
                    match viscosity {
                        Some(nu) => Ok(nu / pr),
                        None => Err(self.err(
                            &format!("{key}.{number_name}"),
                            "sets the diffusivity as nu / number, but the scene has no [effects.viscosity]; give `diffusivity` instead",
                        )),
                    }
                }
                // Default: the eddy viscosity's diffusivity (number 1), or none without viscosity.
                (None, None) => Ok(viscosity.unwrap_or(0.0)),
            }
        };
        let buoyancy = match &e.buoyancy {
            None => None,
            Some(b) => {
                let n = b.stratification;
                if !(n.is_finite() && n >= 0.0) {
                    return Err(self.err(
                        "effects.buoyancy.stratification",
                        format!("is {}; give the buoyancy frequency N >= 0 (0 for a uniform ambient)", Num(n)),
                    ));
                }
                let kappa = scalar_diffusivity("effects.buoyancy", b.prandtl, "prandtl", b.diffusivity)?;
                Some(Buoyancy { stratification: n, diffusivity: kappa, follows_viscosity: b.diffusivity.is_none() })
            }
        };
        let tracer = match &e.tracer {
            None => None,
            Some(t) => Some(Tracer {
                diffusivity: scalar_diffusivity("effects.tracer", t.schmidt, "schmidt", t.diffusivity)?,
                follows_viscosity: t.diffusivity.is_none(),
            }),
        };
        let sponge = match &e.sponge {
            None => None,
            Some(sp) => {
                if !dom.open_top {
                    return Err(self.err(
                        "effects.sponge",
                        "absorbs the flow under the open top, but the scene has none: set domain.open_top = true or remove it",
                    ));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                if !(sp.thickness.is_finite() && sp.thickness > 0.0 && sp.thickness <= 0.5 * height) {
                    return Err(self.err(
                        "effects.sponge.thickness",
                        format!(
                            "is {}; give a layer 0 < d <= half the domain's height ({})",
                            Num(sp.thickness),
                            0.5 * height
                        ),
                    ));
                }
                if sp.thickness < 2.0 * h {
                    return Err(self.err(
                        "effects.sponge.thickness",
                        format!(
                            "is {}, thinner than the kernel support 2h = {:.4}: no particle layer would feel it smoothly; give at least 2h",
                            Num(sp.thickness),
                            2.0 * h
                        ),
                    ));
                }
                self.positive("effects.sponge.rate", sp.rate)?;
                Some(Sponge { thickness: sp.thickness, rate: sp.rate })
            }
        };
        let outlet = match &e.outlet {
            None => None,
            Some(o) => {
                if !dom.open_top {
                    return Err(self.err(
                        "effects.outlet",
                        "lets the flow out through the open top, but the scene has none: set domain.open_top = true or remove it",
                    ));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                let need = (2.0 * h / dx - 1e-9).ceil() as usize;
                let depth = o.layers as f64 * dx;
                if o.layers < need || depth > 0.5 * height {
                    return Err(self.err(
                        "effects.outlet.layers",
                        format!(
                            "is {}; the outlet must be at least the kernel support thick (2h = {:.4} = {need} layers) and at most half the domain's height ({})",
                            o.layers,
                            2.0 * h,
                            0.5 * height
                        ),
                    ));
                }
                if sponge.is_some() {
                    return Err(self.err(
                        "effects.outlet",
                        "and effects.sponge both act under the open top: the sponge brings to rest the flow the outlet lets out, so the box fills; keep one of them",
                    ));
                }
                if fill_hi[d - 1] < dom.max[d - 1] - 1e-12 {
                    return Err(self.err(
                        "effects.outlet",
                        "needs fluid up to the top, where its buffer starts full: remove particles.fill.max's vertical limit",
                    ));
                }
                Some(Outlet { layers: o.layers, depth })
            }
        };
        if let Some(src) = &source {
            if src.buoyancy != 0.0 && buoyancy.is_none() {
                return Err(self.err(
                    "source.buoyancy",
                    "is not zero, but the scene has no [effects.buoyancy]; add it or set buoyancy = 0",
                ));
            }
            if !dom.open_top {
                return Err(self.err("source", "adds fluid, which needs a way out: set domain.open_top = true"));
            }
        }

        let init = &s.initial;
        match init.profile {
            ProfileKind::Rest => {
                if init.velocity != 0.0 {
                    return Err(self.err("initial.velocity", "is set, but the `rest` profile has no velocity; remove it or choose profile = \"taylor_green\""));
                }
            }
            ProfileKind::TaylorGreen => {
                if d != 2 || !dom.periodic.iter().all(|&p| p) {
                    return Err(self.err("initial.profile", "taylor_green needs a 2-D scene periodic on both axes"));
                }
                if ((dom.max[0] - dom.min[0]) - (dom.max[1] - dom.min[1])).abs() > 1e-12 {
                    return Err(self.err("initial.profile", "taylor_green needs a square domain"));
                }
                self.positive("initial.velocity", init.velocity)?;
                if init.velocity > 0.3 * c0 {
                    return Err(self.err(
                        "initial.velocity",
                        format!("is {}, Mach {:.3} against c0 = {}; weakly compressible SPH needs velocity <= 0.3 c0 (raise the sound speed)", Num(init.velocity), Num(init.velocity / c0), Num(c0)),
                    ));
                }
            }
            ProfileKind::Hydrostatic => {
                if pressure.is_none() {
                    return Err(self.err(
                        "initial.profile",
                        "is \"hydrostatic\", but the scene has no [effects.pressure] to hold the column up: add it (equation_of_state = \"tait\")",
                    ));
                }
                let down = body_force.as_ref().map(|g| g[d - 1]).unwrap_or(0.0);
                if !(down < 0.0) || base_layers == 0 {
                    return Err(self.err(
                        "initial.profile",
                        "hydrostatic needs [base] and [effects.body_force] with a downward vertical component",
                    ));
                }
            }
        }
        if !init.velocity.is_finite() {
            return Err(self.err("initial.velocity", "must be finite"));
        }

        let t = &s.time;
        self.positive("time.end", t.end)?;
        self.positive("time.snapshot_interval", t.snapshot_interval)?;
        if t.end.is_finite() && t.end / t.snapshot_interval > MAX_SNAPSHOTS {
            return Err(self.err(
                "time.snapshot_interval",
                format!(
                    "is {}: the run would write {:.3e} snapshots to t = {}, more than {MAX_SNAPSHOTS}; give at least {:.3e}",
                    Num(t.snapshot_interval),
                    t.end / t.snapshot_interval,
                    Num(t.end),
                    t.end / MAX_SNAPSHOTS
                ),
            ));
        }
        if !(t.cfl.is_finite() && t.cfl > 0.0 && t.cfl <= MAX_CFL) {
            return Err(self.err(
                "time.cfl",
                format!(
                    "is {}; give 0 < cfl <= {MAX_CFL}: above it the leapfrog steps of these kernels grow the fastest acoustic modes (measured: Taylor-Green and the hydrostatic column stop at 0.7, docs/stability.md); 0.25 is usual",
                    Num(t.cfl)
                ),
            ));
        }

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
            fill_lo,
            fill_hi,
            perturbation: fill.perturbation,
            seed: fill.seed,
            rho0: fl.density,
            c0,
            base_layers,
            profile: init.profile,
            profile_velocity: init.velocity,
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
            },
            source,
            open_top: dom.open_top,
            entrainment,
        };

        // A column resting on the base is held by its hydrostatic pressure, whose head g H must stay small
        // against c0^2 as the flow's speed must (u <= 0.3 c0): the density at the bottom exceeds rho0 by
        // about g H / c0^2. Where even the fluid at rest is compressed past the step guard's limit, every
        // run of the scene stops: say so now, naming the fields.
        if let (Some(g), true, true) = (&case.effects.body_force, base_layers > 0, case.effects.pressure.is_some()) {
            let v = d - 1;
            // The guard watches fluid particles only: the lowest fluid lattice site.
            let bottom = site(case.fill_lo[v], 0, dx);
            let deviation = case.hydrostatic_profile().density(bottom) / case.rho0 - 1.0;
            let limit = crate::cpu::solver::MAX_DENSITY_DEVIATION;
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
        if let Some(dt) = t.dt {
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
        // Counted in f64: the usize count of a tiny dx saturates and its product overflows.
        let sites =
            |lo: &[f64], hi: &[f64], axes: usize| -> f64 { (0..axes).map(|k| sites_along(lo[k], hi[k], dx)).product() };
        let base = if base_layers > 0 { sites(&dom.min, &dom.max, d - 1) * base_layers as f64 } else { 0.0 };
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
        {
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
                            (
                                "effects.tracer.diffusivity",
                                "lower the tracer's diffusivity (or raise its schmidt number)",
                            )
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
        }
        Ok(case)
    }
}

/// Case files (scenes, sweeps) are a few kB; anything past this is not one (a device such as
/// /dev/zero would otherwise be read until memory runs out).
const MAX_CASE_FILE_BYTES: u64 = 1 << 20;

/// Reads a case file (a scene or a sweep): a regular file (a FIFO would block, a device never end) of
/// at most MAX_CASE_FILE_BYTES, in UTF-8, a byte-order mark dropped. The error says what to fix.
pub fn read_case_file(path: &Path) -> Result<String, String> {
    use std::io::Read as _;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if meta.is_dir() {
        return Err("is a directory; give a .toml case file".into());
    }
    if !meta.is_file() {
        return Err("is not a regular file (a device, FIFO or socket); give a .toml case file".into());
    }
    if meta.len() > MAX_CASE_FILE_BYTES {
        return Err(format!("is {} bytes, more than a case file's {MAX_CASE_FILE_BYTES}: not a case file", meta.len()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_CASE_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read the file: {e}"))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        format!("is not UTF-8 text: line {line} holds a byte that is not (at byte {at}); save the file as UTF-8")
    })?;
    Ok(text.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(text))
}

/// Serde's type names in TOML errors ("expected usize"), said as a scene's author would: the kind of
/// value the key takes.
fn plain_type_message(message: &str) -> String {
    const PLAIN: [(&str, &str); 9] = [
        // An enum (kernel, equation_of_state, profile) given a number.
        ("wanted string or table", "expected one of its names in quotes, e.g. kernel = \"wendland_c2\""),
        ("expected usize", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected u64", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected u32", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected i64", "expected a whole number (no decimal point, no quotes)"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
        ("expected a sequence", "expected an array in brackets, e.g. [0.0, 1.0]"),
        ("expected a string", "expected a text in quotes"),
    ];
    let mut m = message.to_string();
    for (serde, plain) in PLAIN {
        m = m.replace(serde, plain);
    }
    // Serde names the struct it wanted ("expected struct EffectsSpec"): a table in the file.
    if let Some(i) = m.find("expected struct ") {
        m.replace_range(i.., "expected a table of settings ([name] with keys under it)");
    }
    m
}

/// The scene text with one key set to a new value (e.g. "particles.spacing" = 0.01): how tests and
/// sweeps make variants of a shipped scene. Comments are not kept.
pub fn override_key(text: &str, key: &str, value: toml::Value) -> Result<String, String> {
    let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let (last, tables) = parts.split_last().ok_or("empty key")?;
    let mut table = &mut root;
    for part in tables {
        table = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{part}` in `{key}` is not a table"))?;
    }
    table.insert(last.to_string(), value);
    toml::to_string(&root).map_err(|e| e.to_string())
}

/// The scene text without one key or table (e.g. "effects.particle_shifting").
pub fn remove_key(text: &str, key: &str) -> Result<String, String> {
    let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let (last, tables) = parts.split_last().ok_or("empty key")?;
    let mut table = &mut root;
    for part in tables {
        table = table.get_mut(*part).and_then(|v| v.as_table_mut()).ok_or_else(|| format!("no table `{part}`"))?;
    }
    table.remove(*last).ok_or_else(|| format!("no key `{key}`"))?;
    toml::to_string(&root).map_err(|e| e.to_string())
}
