//! The scene file as written: every table and key a case file may hold, with its defaults.
//! Unknown keys are refused by serde (`deny_unknown_fields`), with the line the parser reports.

use crate::kernel::KernelKind;
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// 2 or 3. The last axis is the vertical one (y in 2-D, z in 3-D).
    pub dimension: usize,
    pub domain: DomainSpec,
    pub particles: ParticlesSpec,
    pub fluid: FluidSpec,
    #[serde(default)]
    pub base: Option<BaseSpec>,
    #[serde(default)]
    pub initial: InitialSpec,
    pub time: TimeSpec,
    #[serde(default)]
    pub effects: EffectsSpec,
    /// An inflow through the base: a slot (2-D) or a disc (3-D).
    #[serde(default)]
    pub source: Option<SourceSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    pub periodic: Vec<bool>,
    /// Particles that cross the top (domain.max along the vertical) leave the domain and are removed.
    #[serde(default)]
    pub open_top: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSpec {
    /// Lattice spacing dx.
    pub spacing: f64,
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f64,
    #[serde(default = "default_kernel")]
    pub kernel: KernelKind,
    #[serde(default)]
    pub fill: FillSpec,
}

fn default_h_over_dx() -> f64 {
    1.3
}
fn default_kernel() -> KernelKind {
    KernelKind::WendlandC2
}

/// The fluid block filled with a lattice at t = 0; the whole domain where min/max are absent.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillSpec {
    pub min: Option<Vec<f64>>,
    pub max: Option<Vec<f64>>,
    /// Largest displacement of each coordinate from its lattice site, as a fraction of dx.
    #[serde(default)]
    pub perturbation: f64,
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_seed() -> u64 {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density rho0.
    pub density: f64,
    /// Sound speed c0; or give `mach` and `velocity_scale` and c0 = velocity_scale / mach.
    pub sound_speed: Option<f64>,
    pub mach: Option<f64>,
    pub velocity_scale: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseSpec {
    /// Layers of fixed particles below the domain's lower vertical bound.
    pub layers: usize,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    #[serde(default)]
    pub profile: ProfileKind,
    /// Velocity amplitude U of the profile (Taylor-Green).
    #[serde(default)]
    pub velocity: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProfileKind {
    /// Fluid at rest, density rho0.
    #[default]
    Rest,
    /// At rest with the hydrostatic density for the body force (needs a base and a body force).
    Hydrostatic,
    /// The 2-D Taylor-Green vortex on a periodic square (velocity and pressure fields).
    TaylorGreen,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    pub end: f64,
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    pub snapshot_interval: f64,
    /// A fixed time step; checked against the stability limits. Absent: adaptive.
    pub dt: Option<f64>,
}

fn default_cfl() -> f64 {
    0.25
}

/// Each effect is a table; a table present switches the effect on.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSpec {
    pub pressure: Option<PressureSpec>,
    pub artificial_viscosity: Option<ArtificialViscositySpec>,
    pub viscosity: Option<ViscositySpec>,
    pub body_force: Option<BodyForceSpec>,
    pub particle_shifting: Option<ShiftingSpec>,
    pub buoyancy: Option<BuoyancySpec>,
    pub tracer: Option<TracerSpec>,
    pub density_diffusion: Option<DensityDiffusionSpec>,
    pub gradient_correction: Option<GradientCorrectionSpec>,
    pub sponge: Option<SpongeSpec>,
    pub outlet: Option<OutletSpec>,
}

/// An open outlet under the top (needs `domain.open_top`): the top `layers` particle layers of the domain
/// are a buffer whose particles move with the velocity of the fluid one h below it and carry the
/// ambient's density at rest, so fluid leaves at its own velocity where it rises and ambient fluid
/// enters where the flow comes down (docs/physics.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutletSpec {
    /// Thickness of the buffer in particle layers: at least the kernel support 2h/dx.
    pub layers: usize,
}

/// An absorbing layer under the open top (needs `domain.open_top`): the vertical velocity and buoyancy
/// of fluid in it are relaxed towards the ambient at rest, Dw/Dt -= s w and Db/Dt -= s b with
/// s = rate (depth into the layer / thickness)^2, so that the flow's vertical momentum and buoyancy are
/// absorbed before the top (docs/physics.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpongeSpec {
    /// Thickness d of the layer below the top (at most half the domain's height).
    pub thickness: f64,
    /// Largest relaxation rate s at the top (1/time).
    pub rate: f64,
}

/// A slot (2-D) or disc (3-D) in the base through which fluid enters at a constant rate: the base's
/// layers there are an inflow buffer of particles moving up at `velocity`; each becomes fluid as it
/// crosses the top of the base and is replaced at the bottom of the buffer, keeping the lattice regular.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    /// Horizontal position of the source's centre (1 component in 2-D, 2 in 3-D).
    pub centre: Vec<f64>,
    /// Slot width (2-D) or disc diameter (3-D).
    pub width: f64,
    /// Inflow speed w0 (> 0: it sets the injection rate, w0/dx particles per lattice column per time).
    pub velocity: f64,
    /// Buoyancy b0 of the injected fluid relative to the ambient at the source (needs effects.buoyancy).
    #[serde(default)]
    pub buoyancy: f64,
}

/// Buoyancy b of each particle relative to the ambient stratification (Boussinesq): Du/Dt gets b along
/// the vertical, Db/Dt = kappa lap b - w N^2.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuoyancySpec {
    /// Buoyancy frequency N of the ambient (1/time); 0 for a uniform ambient.
    #[serde(default)]
    pub stratification: f64,
    /// Turbulent Prandtl number: kappa = nu / prandtl (default 1). Exclusive with `diffusivity`.
    pub prandtl: Option<f64>,
    /// kappa given directly (0 switches diffusion of b off).
    pub diffusivity: Option<f64>,
}

/// A passive tracer: 1 in injected fluid, 0 in the ambient; Dc/Dt = kappa_c lap c.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TracerSpec {
    /// Turbulent Schmidt number: kappa_c = nu / schmidt (default 1). Exclusive with `diffusivity`.
    pub schmidt: Option<f64>,
    /// kappa_c given directly (0 switches diffusion of the tracer off).
    pub diffusivity: Option<f64>,
}

/// Fickian particle shifting (Lind, Xu, Stansby & Rogers 2012, JCP 231, 1499): keeps particles from
/// lining up along the stretching directions of a strain (the failure mode of Taylor-Green).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftingSpec {
    /// A in D = A h |u| dt (Lind et al. 2012, eq. 14: 1 to 6 work, 2 is theirs).
    #[serde(default = "default_shift_coefficient")]
    pub coefficient: f64,
}

fn default_shift_coefficient() -> f64 {
    2.0
}

/// Kernel gradient correction (Bonet & Lok 1999, CMAME 180, 97) of the pressure term: each particle's
/// kernel gradient is multiplied by the inverse of its moment matrix sum_j V_j x_ji (x) grad_i W_ij, so
/// that the gradient of a linear field is exact on a disordered particle set; a pair uses the mean of
/// its two particles' matrices, which keeps the pair forces antisymmetric (momentum is conserved)
/// (docs/physics.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradientCorrectionSpec {
    /// Correct the continuity term's gradient too, with the same pair vector, so that the pressure's
    /// work and the compression still balance (the energy-consistent form) [default: true]; false
    /// corrects the pressure term alone.
    #[serde(default = "default_true")]
    pub continuity: bool,
    /// Normalise Morris's diffusion operator (viscosity, scalar diffusion) per particle so that it is
    /// exact for quadratic fields on the particles as they are, removing the lattice's and the
    /// 0.01 h^2 regularisation's deficit of a few per cent [default: false].
    #[serde(default)]
    pub laplacian: bool,
}

/// Density diffusion (delta-SPH; Molteni & Colagrossi 2009, CPC 180, 861) in the continuity equation:
/// Drho_i/Dt += delta h c0 sum_j psi_ij . grad_i W_ij V_j, between fluid particles. It damps the
/// high-frequency density (pressure) noise of weakly compressible SPH (docs/stability.md).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityDiffusionSpec {
    /// The dimensionless coefficient delta, 0 < delta <= 1 (0.1 is the usual value).
    #[serde(default = "default_delta")]
    pub delta: f64,
    /// Diffuse rho - rho_H, the departure from the hydrostatic density of the body force (Fourtakas et
    /// al. 2019), rather than rho itself: without it the term diffuses the hydrostatic profile and
    /// drives a spurious flow in a column at rest [default: true].
    #[serde(default = "default_true")]
    pub hydrostatic: bool,
}

fn default_delta() -> f64 {
    0.1
}
fn default_true() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureSpec {
    #[serde(default)]
    pub equation_of_state: EosKind,
    /// Tait exponent (7 when not given); the linear equation of state has none.
    pub gamma: Option<f64>,
    /// Constant added to the pressure (counters tensile instability where p < 0).
    #[serde(default)]
    pub background_pressure: f64,
}

/// Tait's exponent for water (Monaghan 1994, sec. 3; Batchelor 1967).
pub const DEFAULT_GAMMA: f64 = 7.0;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EosKind {
    #[default]
    Tait,
    Linear,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArtificialViscositySpec {
    /// Linear (bulk) part; the seed study keeps only the quadratic anti-penetration part, so 0.
    #[serde(default)]
    pub alpha: f64,
    #[serde(default = "default_beta")]
    pub beta: f64,
}

fn default_beta() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscositySpec {
    /// Kinematic viscosity nu (laminar, or a constant eddy viscosity nu_T).
    pub nu: Option<f64>,
    /// Or the entrainment coefficient alpha (top-hat), from which nu_T follows with the source's scales
    /// (docs/physics.md, "Eddy viscosity"). Needs [source].
    pub entrainment: Option<f64>,
    /// Height above the source at which nu_T is matched to the self-similar flow (planar flows and
    /// plumes, whose nu_T varies with height) [default: half the domain's height]. Only with the
    /// `constant` profile.
    pub reference_height: Option<f64>,
    /// How nu_T varies with height (with `entrainment`): `constant` [default], one value matched at
    /// `reference_height`; or `self_similar`, nu_T(z) of the self-similar planar jet (Goertler 1942,
    /// growing as z^(1/2)), line plume (Schmidt 1941, growing as z) or round plume (growing as z^(2/3))
    /// at every height, with the virtual origin that gives the source's volume flux (the round jet's is
    /// its constant nu_T; docs/physics.md); or `potential_core` (round jets), the constant far-field
    /// nu_T reached over the jet's potential core, growing linearly to it from a tenth of it at the
    /// source (docs/physics.md, "The round jet's potential core").
    #[serde(default)]
    pub profile: EddyProfileKind,
    /// With the `potential_core` profile: the height above the source where nu_T reaches its far-field
    /// value [default: 5 source diameters].
    pub core_length: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EddyProfileKind {
    #[default]
    Constant,
    SelfSimilar,
    PotentialCore,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyForceSpec {
    /// Acceleration vector, e.g. gravity [0, -9.81].
    pub acceleration: Vec<f64>,
}
