//! The resolved scene: [`Case`], the effects it simulates, and the geometry of its box.

use super::{EddyProfile, Source};
use crate::kernel::KernelKind;
use crate::scene::spec::{EosKind, ProfileKind};
use std::path::PathBuf;

/// The equation of state of `[effects.pressure]`.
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
    /// Kernel gradient correction (`[effects.gradient_correction]`): of the pressure term, and of the
    /// continuity term and Morris's operator where its keys say so.
    pub gradient_correction: Option<GradientCorrection>,
    pub sponge: Option<Sponge>,
    pub outlet: Option<Outlet>,
}

impl Effects {
    /// The effects the scene simulates, by their `[effects.*]` names.
    pub fn names(&self) -> Vec<&'static str> {
        [
            (self.pressure.is_some(), "pressure"),
            (self.artificial_viscosity.is_some(), "artificial_viscosity"),
            (self.viscosity.is_some(), "viscosity"),
            (self.body_force.is_some(), "body_force"),
            (self.particle_shifting.is_some(), "particle_shifting"),
            (self.buoyancy.is_some(), "buoyancy"),
            (self.tracer.is_some(), "tracer"),
            (self.density_diffusion.is_some(), "density_diffusion"),
            (self.gradient_correction.is_some(), "gradient_correction"),
            (self.sponge.is_some(), "sponge"),
            (self.outlet.is_some(), "outlet"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }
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

/// The kernel gradient correction (docs/physics.md): always of the pressure term; of the continuity
/// term and Morris's diffusion operator as its keys say.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientCorrection {
    /// Also of the continuity term (the energy-consistent pair).
    pub continuity: bool,
    /// Morris's diffusion operator (viscosity, scalar diffusion) normalised per particle so that it is
    /// exact for quadratic fields (`cpu::correction`).
    pub laplacian: bool,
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

impl Case {
    /// The scene file's name without its directory (what a run directory records as its owner).
    pub fn file_name(&self) -> String {
        self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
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
}
