//! `plumesph stress`: the hard cases of issue 6, each a shipped scene with a few keys overridden, run
//! for a number of steps with the state sampled as it goes. Each case asserts finite fields, a bounded
//! density deviation, no growth of energy without forcing, no fluid particle below the base and an
//! exact mass balance; the deliberately unstable scene must instead stop with its report and keep its
//! last good snapshot. Quick variants are the tests in tests/suite/stress.rs; `--long` runs the long ones.
//! docs/stability.md gives the bounds, why, and the measured results.

use crate::cpu::Solver;
use crate::gpu::GpuContext;
use crate::gpu::solver::GpuSolver;
use crate::init::{initial_particles, site};
use crate::output::Snapshot;
use crate::run::RunOptions;
use crate::scene::{Case, Eos, EosKind, override_key};
use crate::step::FLUID;
use crate::step::Stepper;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use toml::Value;

/// The cases, in the order they run.
pub const CASES: [&str; 9] = [
    "strong_stratification",
    "fast_jet",
    "strong_buoyancy",
    "disordered",
    "long_run",
    "intrusion",
    "near_inviscid",
    "plume_3d",
    "unstable",
];

/// Energy may grow by at most this fraction of the largest kinetic energy the run had (unforced cases):
/// the dissipative terms can only take energy out, so growth is time-integration error (leapfrog:
/// bounded, O((omega dt)^2)) and the non-conservative parts of shifting (docs/stability.md).
pub const ENERGY_GROWTH_TOLERANCE: f64 = 0.02;

/// And by this fraction of the energy's magnitude (sum of |potential| + |internal| + kinetic per
/// particle): the resolution of the state's precision. In f32 (the GPU) positions and densities are
/// stored to 6e-8, and the column's energy, 1e5 times its kinetic energy, is resolved to about 1e-6 of
/// itself (measured: growth 4e-2 of the kinetic energy over 3,000 steps, 1.2e-7 of the magnitude).
pub fn energy_resolution(backend: StressBackend) -> f64 {
    match backend {
        StressBackend::Cpu => 1e-13,
        StressBackend::Gpu => 1e-6,
    }
}

/// How far a fluid particle may dip into the source's inflow buffer, in dx. Over the fixed base any
/// depth is a wall penetrated; the slot or disc is an open pipe whose particles rise at w0 and push
/// back what enters its mouth. A strong cross-flow over a lazy source (the long strong_buoyancy case:
/// ambient swept along the base at 3 w0 towards the necking plume) dips a fluid particle 0.12 dx into
/// the buffer's top layer and out again within 40 steps; deeper than half of that layer, dx/2, it would
/// be inside the pipe.
pub const SOURCE_MOUTH_DIP: f64 = 0.5;

/// Mass balance: sum m = initial + injected - removed to this fraction of the initial mass (sums of
/// 1e4-1e5 f64 masses in different orders: 1e-13 at most).
pub const MASS_TOLERANCE: f64 = 1e-12;

/// The mass balance's tolerance after `events` injections and removals among `particles` initial
/// particles: the GPU tallies each event's mass as an integer multiple of 2^-20 of the largest initial
/// mass (shaders/inject.wgsl), so each is off by at most 2^-21 of it, a particle's mass to within its
/// spread (a few per cent): 2^-20 of a mean mass per event bounds the sum.
pub fn mass_tolerance(backend: StressBackend, events: u64, particles: usize) -> f64 {
    match backend {
        StressBackend::Cpu => MASS_TOLERANCE,
        StressBackend::Gpu => MASS_TOLERANCE + events as f64 * (-20f64).exp2() / particles.max(1) as f64,
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum StressBackend {
    Cpu,
    Gpu,
}

impl StressBackend {
    pub fn name(self) -> &'static str {
        match self {
            StressBackend::Cpu => "cpu",
            StressBackend::Gpu => "gpu",
        }
    }
}

/// One stress case: the scene, how long, and what it must satisfy.
#[derive(Clone, Debug)]
pub struct StressCase {
    pub name: &'static str,
    /// What it stresses, one line.
    pub what: &'static str,
    pub case: Case,
    pub steps: u64,
    /// No source and no buoyancy: nothing puts energy in, so the energy must not grow.
    pub unforced: bool,
    /// Bound on |rho/rho0 - 1| over the fluid at t = 0 ([`density_bound`]); it grows by the weight of the
    /// lifted stratification, [`filling_pressure_rate`] t.
    pub density_bound: f64,
    pub filling_pressure_rate: f64,
    /// The deliberately unstable scene: must stop with blow_up.toml and a good last snapshot.
    pub expect_stop: bool,
}

/// The density deviation a weakly compressible run may reach, the sum of:
/// - the hydrostatic compression at the bottom of the column, rho_H(bottom)/rho0 - 1 = g H / c0^2 (1 %
///   in the shipped scenes);
/// - with a source, its impulsive start: the inflow jumps from rest to w0 at t = 0 and launches a
///   compression wave of pressure rho0 c0 w0 (Joukowsky's water hammer; linear acoustics), the density of
///   that pressure by the equation of state ((1 + gamma w0/c0)^(1/gamma) - 1 for Tait, w0/c0 linear);
/// - twice the Bernoulli (stagnation) deviation (1/2) Ma^2 of the case's velocity scale U (Monaghan
///   2005, sec. 4: variations of order Ma^2);
/// - 3 % for the discretisation: the continuity density follows the kernel sum of the particles
///   (d/dt sum_j m_j W_ij is the continuity rate), whose quadrature error on a lattice is 2 % at
///   h/dx = 1.3 (docs/verification.md), and a flow that distorts the lattice moves it by as much (the
///   shipped Taylor-Green's mean density drifts by 1.9 % by t = 0.4); 1 % more for acoustic noise.
///
/// Anything above is numerical density noise or drift (what density diffusion removes,
/// docs/stability.md). Capped at 90 % of the guard's 30 %.
pub fn density_bound(case: &Case, velocity_scale: f64) -> f64 {
    let v = case.vertical();
    let bottom = site(case.grid_lo()[v], 0, case.dx);
    let hydrostatic = (case.hydrostatic_profile().density(bottom) / case.rho0 - 1.0).abs();
    let start = case
        .source
        .as_ref()
        .map_or(0.0, |s| case.density_at_excess(case.rho0 * case.c0 * s.velocity) / case.rho0 - 1.0);
    let mach = velocity_scale / case.c0;
    // Never above nine tenths of the guard: the check must be stricter than the guard that stops the run.
    (hydrostatic + start + mach * mach + DISCRETISATION_ALLOWANCE).min(0.9 * crate::step::MAX_DENSITY_DEVIATION)
}

/// A source in a stratified ambient with an open top lifts the whole ambient at the injected volume
/// rate over the horizontal area, w_d = Q0 / A; the ambient's buoyancy relative to the fixed profile
/// N^2 z then falls as b = -N^2 w_d t everywhere (a filling box; physical, not numerical), and the column
/// weighs rho0 N^2 w_d t H more on the base. Returns that pressure per unit time (0 without the three).
pub fn filling_pressure_rate(case: &Case) -> f64 {
    let (Some(src), Some(b)) = (&case.source, &case.effects.buoyancy) else { return 0.0 };
    if !case.open_top {
        return 0.0;
    }
    let v = case.vertical();
    let columns = (case.inflow_count() / case.base_layers.max(1)) as f64;
    let volume_rate = columns * case.dx.powi(v as i32) * src.velocity;
    let area: f64 = (0..v).map(|k| case.hi[k] - case.lo[k]).product();
    let height = case.hi[v] - case.lo[v];
    case.rho0 * b.stratification * b.stratification * volume_rate / area * height
}

impl StressCase {
    /// The density bound at time t: [`density_bound`] plus the lifted stratification's weight.
    pub fn density_bound_at(&self, t: f64) -> f64 {
        let c = &self.case;
        let lifted = c.density_at_excess(self.filling_pressure_rate * t) / c.rho0 - 1.0;
        (self.density_bound + lifted).min(0.9 * crate::step::MAX_DENSITY_DEVIATION)
    }
}

/// The discretisation part of [`density_bound`].
pub const DISCRETISATION_ALLOWANCE: f64 = 0.03;

fn scene_text(cases: &Path, name: &str) -> Result<(PathBuf, String)> {
    let path = cases.join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok((path, text))
}

/// A shipped scene with keys overridden (a value of None removes the key or table).
fn variant(cases: &Path, scene: &str, overrides: &[(&str, Option<Value>)]) -> Result<Case> {
    let (path, mut text) = scene_text(cases, scene)?;
    for (key, value) in overrides {
        text = match value {
            Some(v) => override_key(&text, key, v.clone()),
            None => crate::scene::remove_key(&text, key),
        }
        .map_err(|e| anyhow::anyhow!("{}: {key}: {e}", path.display()))?;
    }
    Ok(Case::from_text(&path, &text)?)
}

fn f(x: f64) -> Option<Value> {
    Some(Value::Float(x))
}

/// The table `[effects.density_diffusion]` with this delta.
fn delta(d: f64) -> Value {
    let mut t = toml::Table::new();
    t.insert("delta".into(), Value::Float(d));
    Value::Table(t)
}

/// Builds one case (quick or long) from the scenes in `cases` (the shipped cases/ directory).
pub fn case(cases: &Path, name: &str, long: bool) -> Result<StressCase> {
    case_with(cases, name, long, &[])
}

/// The same with further keys set (Some) or removed (None) after the case's own overrides: how
/// docs/stability.md measures each case with and without a remedy (`plumesph stress --set/--unset`).
pub fn case_with(cases: &Path, name: &str, long: bool, extra: &[(String, Option<Value>)]) -> Result<StressCase> {
    let mut sc = base_case(cases, name, long)?;
    if !extra.is_empty() {
        let mut text = sc.case.text.clone();
        for (key, value) in extra {
            text = match value {
                Some(v) => override_key(&text, key, v.clone()),
                None => crate::scene::remove_key(&text, key),
            }
            .map_err(|e| anyhow::anyhow!("{name}: {key}: {e}"))?;
        }
        // The rewritten text's line numbers are not the file's, and the key may be one --set added.
        let given: Vec<String> = extra
            .iter()
            .map(|(k, v)| match v {
                Some(v) => format!("--set {k}={v}"),
                None => format!("--unset {k}"),
            })
            .collect();
        sc.case = Case::from_text(&sc.case.path, &text).map_err(|mut e| {
            e.line = None;
            anyhow::anyhow!("stress case {name} with {}: {e}", given.join(" "))
        })?;
    }
    Ok(sc)
}

fn base_case(cases: &Path, name: &str, long: bool) -> Result<StressCase> {
    let pick = |quick: u64, long_steps: u64| if long { long_steps } else { quick };
    let mut unforced = false;
    let mut expect_stop = false;
    let (what, case, steps, speed) = match name {
        "strong_stratification" => {
            // N = 10 against the source time scale W/w0 = 0.2: N W/w0 = 2 (the shipped N = 1.5 gives 0.3);
            // MTT's rise height 1.661 alpha^(-1/3) F0^(1/3)/N = 0.08, seven particle spacings. c0 = 12, twice
            // the shipped: the source lifts the whole ambient at Q0/L, so its buoyancy relative to the fixed
            // profile falls as -N^2 Q0 t/L and its weight grows ([`filling_pressure_rate`]); at N = 20 and
            // c0 = 6 that weight stops the run on the density guard at t = 4.4 (docs/stability.md).
            let c = variant(
                cases,
                "stratified_plume_2d_quick",
                &[("effects.buoyancy.stratification", f(10.0)), ("fluid.sound_speed", f(12.0))],
            )?;
            ("plume in a strong stratification, N W/w0 = 5, c0 = 12", c, pick(600, 30_000), 0.4)
        }
        "fast_jet" => {
            // w0 = 3 with c0 = 10: Mach 0.3 at the source, the limit of weak compressibility. Without
            // density diffusion a particle by the base expands by 35 % at t = 1.9 and the guard stops the run
            // (docs/stability.md). The shipped jet's delta = 0.2, named here so that the case keeps it.
            let c = variant(
                cases,
                "jet_2d_quick",
                &[("source.velocity", f(3.0)), ("effects.density_diffusion", Some(delta(0.2)))],
            )?;
            ("jet at Mach 0.3 (w0 = 3, c0 = 10), density diffusion delta = 0.2", c, pick(500, 10_000), 3.0)
        }
        "strong_buoyancy" => {
            // A lazy source, w0 = 0.1, b0 = 10: the plume velocity scale (F0/(2 alpha))^(1/3) is 0.86,
            // Mach 0.14 against c0 = 6 (14x the shipped pure source's g'0 = 0.7).
            let c = variant(cases, "plume_2d_quick", &[("source.velocity", f(0.1)), ("source.buoyancy", f(10.0))])?;
            ("lazy plume with source buoyancy b0 = 10 (w0 = 0.1)", c, pick(600, 12_000), 0.86)
        }
        "disordered" => {
            unforced = true;
            let c = variant(cases, "taylor_green_2d", &[("particles.fill.perturbation", f(0.2))])?;
            ("Taylor-Green from a lattice displaced randomly by up to 0.2 dx", c, pick(300, 1600), 1.0)
        }
        "long_run" => {
            unforced = true;
            let c = variant(cases, "hydrostatic_2d", &[("time.end", f(1e3))])?;
            ("hydrostatic column at rest, 1e5 steps in --long", c, pick(1500, 100_000), 0.0)
        }
        "intrusion" => {
            // A dense release (b0 = -1) through the source: it falls back at once and spreads over the
            // base as a gravity current.
            let c = variant(cases, "plume_2d_quick", &[("source.velocity", f(0.1)), ("source.buoyancy", f(-1.0))])?;
            ("dense release (b0 = -1) spreading over the base", c, pick(600, 12_000), 0.4)
        }
        "near_inviscid" => {
            unforced = true;
            // nu = 1e-6: Re = 1e6, no physical dissipation at this resolution. Without density diffusion
            // the density drifts and grows noisy: 5.6 % from rho0 by t = 0.9 (docs/stability.md).
            let c = variant(
                cases,
                "taylor_green_2d",
                &[("effects.viscosity.nu", f(1e-6)), ("effects.density_diffusion", Some(delta(0.1)))],
            )?;
            ("Taylor-Green at nu = 1e-6 (Re 1e6), density diffusion delta = 0.1", c, pick(300, 1600), 1.0)
        }
        "plume_3d" => {
            // Quick: dx = 0.04 (6 k particles, the source 3 spacings across); long: the shipped 0.02.
            let dx = if long { 0.02 } else { 0.04 };
            let c = variant(cases, "plume_3d_quick", &[("particles.spacing", f(dx))])?;
            ("3-D round plume", c, pick(200, 1500), 0.4)
        }
        "unstable" => {
            expect_stop = true;
            // The column from uniform density with c0 = 5 m/s against sqrt(g H) = 3.2 m/s: at rest it would
            // be compressed by 21 % at the bottom (within the guard, so the scene is accepted), but falling
            // from uniform density it overshoots past 30 %, and the density guard must stop it.
            let c = variant(
                cases,
                "hydrostatic_2d",
                &[
                    ("initial.profile", Some(Value::String("rest".into()))),
                    ("fluid.sound_speed", f(5.0)),
                    ("time.snapshot_interval", f(0.02)),
                ],
            )?;
            ("c0 far too low (5 m/s against sqrt(g H) = 3.2): must stop", c, 20_000, 0.0)
        }
        _ => anyhow::bail!("no stress case `{name}`; the cases are {}", CASES.join(", ")),
    };
    let density_bound = density_bound(&case, speed);
    let filling_pressure_rate = filling_pressure_rate(&case);
    Ok(StressCase {
        name: CASES.iter().find(|&&n| n == name).unwrap(),
        what,
        case,
        steps,
        unforced,
        density_bound,
        filling_pressure_rate,
        expect_stop,
    })
}

/// The backend a case runs on when `wanted` is asked for: the GPU only where the GPU path supports the
/// scene (`plan::gpu_unsupported`), so cases join the GPU runs as their stages land there.
pub fn backend_for(case: &Case, wanted: StressBackend) -> (StressBackend, Option<&'static str>) {
    match (wanted, crate::step::resources::gpu_unsupported(case)) {
        (StressBackend::Gpu, None) => (StressBackend::Gpu, None),
        (StressBackend::Gpu, Some(why)) => (StressBackend::Cpu, Some(why)),
        (StressBackend::Cpu, _) => (StressBackend::Cpu, None),
    }
}

/// What one run of a case measured.
#[derive(Clone, Debug)]
pub struct StressResult {
    pub name: &'static str,
    pub backend: StressBackend,
    /// Why it ran on the CPU though the GPU was asked for.
    pub fallback: Option<&'static str>,
    pub steps: u64,
    pub time: f64,
    pub particles: usize,
    pub max_density_deviation: f64,
    pub density_bound: f64,
    pub kinetic_initial: f64,
    pub kinetic_max: f64,
    pub kinetic_final: f64,
    /// Largest energy growth over the start, as a fraction of the largest kinetic energy (unforced).
    pub energy_growth: Option<f64>,
    /// Lowest fluid particle above the top of the fixed base, in dx, and which particle it was, where
    /// and when.
    pub lowest_above_base: f64,
    pub lowest_where: String,
    /// The same over the source's slot or disc, where the base is the inflow buffer (infinite without).
    pub lowest_over_source: f64,
    pub source_where: String,
    /// |sum m - (initial + injected - removed)| / initial.
    pub mass_error: f64,
    pub wall_seconds: f64,
    /// The run stopped: the guard's message.
    pub stopped: Option<String>,
    /// What failed; empty: passed.
    pub failures: Vec<String>,
}

impl StressResult {
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// Internal energy per unit mass, e(rho) = int_rho0^rho p/rho'^2 drho', so that kinetic + internal +
/// potential energy is what the pressure and body forces conserve (Monaghan 2005, sec. 2.5).
fn internal_energy(eos: Option<&Eos>, rho0: f64, c0: f64, rho: f64) -> f64 {
    match eos {
        None => 0.0,
        Some(Eos { kind: EosKind::Tait, gamma, background_pressure }) => {
            let b = rho0 * c0 * c0 / gamma;
            b / ((gamma - 1.0) * rho0) * ((rho / rho0).powf(gamma - 1.0) - 1.0)
                + (background_pressure - b) * (1.0 / rho0 - 1.0 / rho)
        }
        Some(Eos { kind: EosKind::Linear, background_pressure, .. }) => {
            c0 * c0 * (rho / rho0).ln() + (c0 * c0 * rho0 - background_pressure) * (1.0 / rho - 1.0 / rho0)
        }
    }
}

/// What a sample of the state gives.
struct Sample {
    kinetic: f64,
    energy: f64,
    /// Sum of the magnitudes of the energy's terms.
    energy_scale: f64,
    max_deviation: f64,
    /// The lowest fluid particle over the fixed base and over the source: height in dx above the
    /// base's top, id and position.
    lowest: [Lowest; 2],
    mass: f64,
    finite: bool,
}

fn sample(case: &Case, snap: &Snapshot) -> Sample {
    let d = snap.dimension;
    let field = |name: &str| snap.field(name).map(|f| f.data.as_slice()).unwrap_or(&[]);
    let (pos, vel, rho, mass) = (field("position"), field("velocity"), field("density"), field("mass"));
    let g = case.effects.body_force.clone().unwrap_or_else(|| vec![0.0; d]);
    let eos = case.effects.pressure.as_ref();
    let mut s = Sample {
        kinetic: 0.0,
        energy: 0.0,
        energy_scale: 0.0,
        max_deviation: 0.0,
        lowest: [Lowest::default(), Lowest::default()],
        mass: 0.0,
        finite: true,
    };
    for i in 0..snap.len() {
        let m = mass[i];
        s.mass += m;
        s.finite &=
            snap.fields.iter().all(|f| f.data[i * f.components..(i + 1) * f.components].iter().all(|x| x.is_finite()));
        // Every particle's internal energy: the base's compression stores the energy it returns.
        let internal = m * internal_energy(eos, case.rho0, case.c0, rho[i]);
        s.energy += internal;
        s.energy_scale += internal.abs();
        if snap.kind[i] != FLUID {
            continue;
        }
        let u2: f64 = (0..d).map(|k| vel[i * d + k] * vel[i * d + k]).sum();
        // Potential energy from the domain's lower corner (its magnitude sets the resolution).
        let potential: f64 = -(0..d).map(|k| g[k] * (pos[i * d + k] - case.lo[k])).sum::<f64>();
        s.kinetic += 0.5 * m * u2;
        s.energy += 0.5 * m * u2 + m * potential;
        s.energy_scale += 0.5 * m * u2 + (m * potential).abs();
        s.max_deviation = s.max_deviation.max((rho[i] / case.rho0 - 1.0).abs());
        track_lowest(case, &mut s.lowest, &pos[i * d..(i + 1) * d], snap.id.get(i).copied().unwrap_or(0));
    }
    s
}

/// Keeps the lowest fluid particle over the fixed base (`lowest[0]`) and over the source (`lowest[1]`).
fn track_lowest(case: &Case, lowest: &mut [Lowest; 2], x: &[f64], id: u64) {
    let v = x.len() - 1;
    let height = (x[v] - case.lo[v]) / case.dx;
    let lowest = &mut lowest[case.source.as_ref().is_some_and(|src| src.contains(&x[..v])) as usize];
    if height < lowest.height {
        *lowest = Lowest { height, id, at: x.to_vec() };
    }
}

/// A region's lowest fluid particle.
#[derive(Clone, Debug)]
struct Lowest {
    height: f64,
    id: u64,
    at: Vec<f64>,
}

impl Default for Lowest {
    fn default() -> Self {
        Lowest { height: f64::INFINITY, id: 0, at: Vec::new() }
    }
}

/// "particle 12 at [0.5, -0.001], t = 3.2": which particle was lowest, for the report.
fn lowest_where(l: &Lowest, time: f64) -> String {
    let at: Vec<String> = l.at.iter().map(|x| format!("{x:.4}")).collect();
    format!("particle {} at [{}], t = {time:.3}", l.id, at.join(", "))
}

/// What the stress driver reads of a solver beyond [`Stepper`].
trait Probe {
    /// Mass injected and removed so far.
    fn mass_flux(&self) -> (f64, f64);
    /// Particles injected plus removed.
    fn events(&self) -> u64;
    /// The lowest fluid particles (see [`track_lowest`]), read every step: a particle can dip into the
    /// base and rise out again between two full samples. (On the GPU a read-back per step, a cost of
    /// this checker only: `run` reads nothing back between snapshots but the step's control values.)
    fn lowest(&self, case: &Case) -> Result<[Lowest; 2]>;
}

impl<const D: usize> Probe for Solver<f64, D> {
    fn mass_flux(&self) -> (f64, f64) {
        (self.injected_mass + self.entered_mass, self.removed_mass)
    }

    fn events(&self) -> u64 {
        self.injected + self.entered + self.removed
    }

    fn lowest(&self, case: &Case) -> Result<[Lowest; 2]> {
        let mut lowest = [Lowest::default(), Lowest::default()];
        let s = &self.state;
        for i in (0..s.len()).filter(|&i| s.kind[i] == FLUID) {
            track_lowest(case, &mut lowest, &s.pos[i], s.id[i]);
        }
        Ok(lowest)
    }
}

impl<const D: usize> Probe for GpuSolver<'_, D> {
    /// The GPU's integer tallies (shaders/inject.wgsl), each particle to 2^-21 of the largest mass.
    fn mass_flux(&self) -> (f64, f64) {
        (self.injected_mass() + self.entered_mass(), self.removed_mass())
    }

    fn events(&self) -> u64 {
        self.injected() + self.entered() + self.removed()
    }

    fn lowest(&self, case: &Case) -> Result<[Lowest; 2]> {
        let mut lowest = [Lowest::default(), Lowest::default()];
        let (pos, kind, id) = self.read_positions()?;
        for i in (0..pos.len()).filter(|&i| kind[i] == FLUID as u32) {
            let x: [f64; D] = std::array::from_fn(|k| pos[i][k] as f64);
            track_lowest(case, &mut lowest, &x, id[i] as u64);
        }
        Ok(lowest)
    }
}

/// Runs one case on one backend (`gpu` must be given for the GPU).
pub fn run_case(
    sc: &StressCase,
    wanted: StressBackend,
    gpu: Option<&Arc<GpuContext>>,
    out: &Path,
) -> Result<StressResult> {
    let (backend, fallback) = backend_for(&sc.case, wanted);
    if sc.expect_stop {
        return run_unstable(sc, backend, fallback, gpu, out);
    }
    let wall = Instant::now();
    match (backend, sc.case.dimension) {
        (StressBackend::Cpu, 2) => drive(sc, backend, fallback, make_cpu::<2>(&sc.case)?, wall),
        (StressBackend::Cpu, _) => drive(sc, backend, fallback, make_cpu::<3>(&sc.case)?, wall),
        (StressBackend::Gpu, d) => {
            let ctx: &GpuContext = gpu.context("the GPU backend needs an adapter")?;
            let case = &sc.case;
            if d == 2 {
                drive(sc, backend, fallback, GpuSolver::<2>::new(ctx, case, initial_particles(case), case.t_end)?, wall)
            } else {
                drive(sc, backend, fallback, GpuSolver::<3>::new(ctx, case, initial_particles(case), case.t_end)?, wall)
            }
        }
    }
}

fn make_cpu<const D: usize>(case: &Case) -> Result<Solver<f64, D>> {
    Solver::new(case, initial_particles(case))
        .map_err(|b| anyhow::anyhow!("{}: the initial state fails the guard: {b}", case.path.display()))
}

/// Steps a solver, sampling the state about 100 times and at the end, and judges the samples.
fn drive(
    sc: &StressCase,
    backend: StressBackend,
    fallback: Option<&'static str>,
    mut solver: impl Stepper + Probe,
    wall: Instant,
) -> Result<StressResult> {
    let every = (sc.steps / 100).max(1);
    let first = sample(&sc.case, &solver.snapshot()?);
    let mut r = StressResult {
        name: sc.name,
        backend,
        fallback,
        steps: 0,
        time: 0.0,
        particles: solver.particles(),
        max_density_deviation: first.max_deviation,
        density_bound: sc.density_bound,
        kinetic_initial: first.kinetic,
        kinetic_max: first.kinetic,
        kinetic_final: first.kinetic,
        energy_growth: None,
        lowest_above_base: first.lowest[0].height,
        lowest_where: lowest_where(&first.lowest[0], solver.time()),
        lowest_over_source: first.lowest[1].height,
        source_where: lowest_where(&first.lowest[1], solver.time()),
        mass_error: 0.0,
        wall_seconds: 0.0,
        stopped: None,
        failures: Vec::new(),
    };
    let n0 = r.particles;
    let mut energy_max = first.energy;
    let mut finite = first.finite;
    let mut mass_error: f64 = 0.0;
    let mut over_bound: Option<(f64, f64, f64)> = None;
    let start = solver.step();
    while solver.step() - start < sc.steps {
        let (dt, _) = solver.dt();
        if let Err(b) = solver.advance(dt)? {
            r.stopped = Some(format!("step {}: {b}", solver.step()));
            break;
        }
        let done = solver.step() - start;
        let [base, source] = solver.lowest(&sc.case)?;
        if base.height < r.lowest_above_base {
            r.lowest_above_base = base.height;
            r.lowest_where = lowest_where(&base, solver.time());
        }
        if source.height < r.lowest_over_source {
            r.lowest_over_source = source.height;
            r.source_where = lowest_where(&source, solver.time());
        }
        if done % every == 0 || done == sc.steps {
            let s = sample(&sc.case, &solver.snapshot()?);
            let (injected, removed) = solver.mass_flux();
            mass_error = mass_error.max((s.mass - (first.mass + injected - removed)).abs() / first.mass);
            finite &= s.finite;
            r.max_density_deviation = r.max_density_deviation.max(s.max_deviation);
            // Judged at each sample against the bound of its time (it grows in a filling box).
            if s.max_deviation > sc.density_bound_at(solver.time()) {
                over_bound.get_or_insert((solver.time(), s.max_deviation, sc.density_bound_at(solver.time())));
            }
            r.kinetic_max = r.kinetic_max.max(s.kinetic);
            r.kinetic_final = s.kinetic;
            energy_max = energy_max.max(s.energy);
        }
    }
    r.steps = solver.step() - start;
    r.time = solver.time();
    r.particles = solver.particles();
    r.mass_error = mass_error;
    r.wall_seconds = wall.elapsed().as_secs_f64();
    r.density_bound = sc.density_bound_at(r.time);
    // Growth beyond the state's resolution, as a fraction of the largest kinetic energy.
    if sc.unforced {
        let resolved = energy_resolution(backend) * first.energy_scale;
        r.energy_growth = Some(((energy_max - first.energy) - resolved).max(0.0) / r.kinetic_max.max(1e-300));
    }
    if let Some(s) = &r.stopped {
        r.failures.push(format!("the guard stopped it: {s}"));
    }
    if !finite {
        r.failures.push("a field is not finite".into());
    }
    if !first.max_deviation.is_finite() || first.max_deviation > sc.density_bound {
        over_bound.get_or_insert((0.0, first.max_deviation, sc.density_bound));
    }
    if let Some((t, dev, bound)) = over_bound {
        r.failures.push(format!("density deviation {dev:.4} above the bound {bound:.4} at t = {t:.4}"));
    }
    if let Some(g) = r.energy_growth {
        if !(g <= ENERGY_GROWTH_TOLERANCE) {
            r.failures.push(format!(
                "energy grew by {g:.4} of the largest kinetic energy (allowed {ENERGY_GROWTH_TOLERANCE})"
            ));
        }
    }
    if sc.case.base_layers > 0 && !(r.lowest_above_base >= 0.0) {
        r.failures.push(format!(
            "a fluid particle went below the top of the base ({:.3} dx: {})",
            r.lowest_above_base, r.lowest_where
        ));
    }
    if !(r.lowest_over_source >= -SOURCE_MOUTH_DIP) {
        r.failures.push(format!(
            "a fluid particle went into the source's inflow buffer ({:.3} dx, allowed {SOURCE_MOUTH_DIP}: {})",
            r.lowest_over_source, r.source_where
        ));
    }
    let mass_tolerance = mass_tolerance(backend, solver.events(), n0);
    if !(r.mass_error <= mass_tolerance) {
        r.failures.push(format!(
            "mass balance off by {:.3e} of the initial mass (allowed {mass_tolerance:.1e})",
            r.mass_error
        ));
    }
    Ok(r)
}

/// The unstable scene through `run::run`, as a user would meet it: it must fail, name the density,
/// write blow_up.toml and keep a last good snapshot that itself passes the guard.
fn run_unstable(
    sc: &StressCase,
    backend: StressBackend,
    fallback: Option<&'static str>,
    gpu: Option<&Arc<GpuContext>>,
    out: &Path,
) -> Result<StressResult> {
    let dir = out.join(format!("{}_{}", sc.name, backend.name()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut opts = RunOptions::new(&dir);
    opts.max_steps = Some(sc.steps);
    if backend == StressBackend::Gpu {
        opts.gpu = Some(gpu.context("the GPU backend needs an adapter")?.clone());
    }
    let wall = Instant::now();
    let outcome = crate::run::run(&sc.case, &opts);
    let mut r = StressResult {
        name: sc.name,
        backend,
        fallback,
        steps: 0,
        time: 0.0,
        particles: sc.case.particle_count(),
        max_density_deviation: 0.0,
        density_bound: crate::step::MAX_DENSITY_DEVIATION,
        kinetic_initial: 0.0,
        kinetic_max: 0.0,
        kinetic_final: 0.0,
        energy_growth: None,
        lowest_above_base: f64::NAN,
        lowest_where: String::new(),
        lowest_over_source: f64::INFINITY,
        source_where: String::new(),
        mass_error: 0.0,
        wall_seconds: wall.elapsed().as_secs_f64(),
        stopped: None,
        failures: Vec::new(),
    };
    let message = match outcome {
        Ok(summary) => {
            r.failures.push(format!("it ran {} steps to t = {:.4} without stopping", summary.steps, summary.time));
            return Ok(r);
        }
        Err(e) => format!("{e:#}"),
    };
    r.stopped = Some(message.lines().next().unwrap_or("").to_string());
    if !message.contains("density") {
        r.failures.push(format!("the message does not name the density: {message}"));
    }
    let report_path = dir.join(crate::run::BLOW_UP_REPORT);
    let report: toml::Table = match std::fs::read_to_string(&report_path).map(|t| toml::from_str(&t)) {
        Ok(Ok(t)) => t,
        _ => {
            r.failures.push(format!("no readable {}", report_path.display()));
            return Ok(r);
        }
    };
    r.steps = report.get("step").and_then(Value::as_integer).unwrap_or(0) as u64;
    r.time = report.get("time").and_then(Value::as_float).unwrap_or(f64::NAN);
    if report.get("quantity").and_then(Value::as_str) != Some("density") {
        r.failures.push(format!("the report names {:?}, not the density", report.get("quantity")));
    }
    match report.get("last_good_snapshot").and_then(Value::as_str) {
        None => r.failures.push("the report names no last good snapshot".into()),
        Some(kept) => match crate::output::snapshot::read_snapshot(Path::new(kept)) {
            Err(e) => r.failures.push(format!("the last good snapshot {kept} does not read: {e:#}")),
            Ok(snap) => {
                let s = sample(&sc.case, &snap);
                r.max_density_deviation = s.max_deviation;
                r.kinetic_final = s.kinetic;
                r.lowest_above_base = s.lowest[0].height;
                r.lowest_where = lowest_where(&s.lowest[0], r.time);
                r.lowest_over_source = s.lowest[1].height;
                r.source_where = lowest_where(&s.lowest[1], r.time);
                if !s.finite || s.max_deviation > crate::step::MAX_DENSITY_DEVIATION {
                    r.failures.push(format!("the kept snapshot is itself bad (deviation {:.3})", s.max_deviation));
                }
            }
        },
    }
    Ok(r)
}

/// The results as a markdown table.
pub fn markdown(results: &[StressResult]) -> String {
    let mut t = String::from(
        "| case | backend | particles | steps | t | max dev rho | bound | KE0 | KE max | KE end | energy growth | lowest (dx above base; over the source) | mass error | ms/step | result |\n",
    );
    t.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in results {
        let backend = match r.fallback {
            Some(_) => format!("{} (gpu: unsupported)", r.backend.name()),
            None => r.backend.name().to_string(),
        };
        let result = if r.passed() {
            match &r.stopped {
                Some(s) => format!("pass (stopped as it must: {s})"),
                None => "pass".to_string(),
            }
        } else {
            format!("FAIL: {}", r.failures.join("; "))
        };
        let _ = writeln!(
            t,
            "| {} | {backend} | {} | {} | {:.4} | {:.4} | {:.4} | {:.3e} | {:.3e} | {:.3e} | {} | {:.2}; {} | {:.1e} | {:.2} | {result} |",
            r.name,
            r.particles,
            r.steps,
            r.time,
            r.max_density_deviation,
            r.density_bound,
            r.kinetic_initial,
            r.kinetic_max,
            r.kinetic_final,
            r.energy_growth.map_or("forced".to_string(), |g| format!("{g:.2e}")),
            r.lowest_above_base,
            if r.lowest_over_source.is_finite() { format!("{:.2}", r.lowest_over_source) } else { "-".to_string() },
            r.mass_error,
            1e3 * r.wall_seconds / r.steps.max(1) as f64,
        );
    }
    t
}

/// Options of `plumesph stress`.
#[derive(Clone, Debug)]
pub struct StressOptions {
    pub cases: PathBuf,
    pub out: PathBuf,
    pub long: bool,
    pub backend: StressBackend,
    pub adapter: Option<String>,
    /// Run only these cases (all when empty).
    pub only: Vec<String>,
    /// Keys set (Some) or removed (None) in every case, e.g. a remedy switched on or off.
    pub overrides: Vec<(String, Option<Value>)>,
}

/// Parses `KEY=VALUE` (VALUE in TOML: 0.1, true, "text", {delta = 0.1}) for `--set`.
pub fn parse_set(text: &str) -> Result<(String, Value), String> {
    let (key, value) = text.split_once('=').ok_or_else(|| format!("`{text}`: give KEY=VALUE"))?;
    let table: toml::Table =
        toml::from_str(&format!("v = {}", value.trim())).map_err(|e| format!("`{value}` is not a TOML value: {e}"))?;
    Ok((key.trim().to_string(), table["v"].clone()))
}

/// Runs the suite, printing each result as it comes; returns all of them.
pub fn run(opts: &StressOptions, log: &mut dyn std::io::Write) -> Result<Vec<StressResult>> {
    let gpu = match opts.backend {
        StressBackend::Gpu => Some(Arc::new(GpuContext::new(opts.adapter.as_deref())?)),
        StressBackend::Cpu => None,
    };
    if let Some(g) = &gpu {
        let _ = writeln!(log, "GPU: {}", g.describe());
    }
    std::fs::create_dir_all(&opts.out).with_context(|| format!("cannot create {}", opts.out.display()))?;
    let names: Vec<&str> = if opts.only.is_empty() {
        CASES.to_vec()
    } else {
        for n in &opts.only {
            anyhow::ensure!(CASES.contains(&n.as_str()), "no stress case `{n}`; the cases are {}", CASES.join(", "));
        }
        CASES.iter().copied().filter(|c| opts.only.iter().any(|o| o == c)).collect()
    };
    let mut results = Vec::new();
    for name in names {
        let sc = case_with(&opts.cases, name, opts.long, &opts.overrides)?;
        let _ = writeln!(log, "{name}: {} ({} steps)...", sc.what, sc.steps);
        let r = run_case(&sc, opts.backend, gpu.as_ref(), &opts.out)?;
        let _ = writeln!(
            log,
            "  {} on {}: {} steps in {:.1} s, max |rho/rho0 - 1| {:.4} (bound {:.4}){}",
            if r.passed() { "pass" } else { "FAIL" },
            r.backend.name(),
            r.steps,
            r.wall_seconds,
            r.max_density_deviation,
            r.density_bound,
            if r.passed() { String::new() } else { format!(": {}", r.failures.join("; ")) }
        );
        results.push(r);
    }
    Ok(results)
}
