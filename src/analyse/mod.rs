//! `plumesph analyse RUN_DIR`: time-averaged, horizontally integrated profiles of a jet or plume run
//! (volume, momentum and buoyancy fluxes, centreline velocity, widths), the entrainment coefficient and
//! spreading rate fitted over the self-similar range, the rise and spreading heights of a plume in a
//! stratified ambient, and CSV, HDF5 and PNG output. Definitions: docs/validation.md.
//!
//! The run is read one snapshot at a time (a 3-D run does not fit in memory whole): each snapshot adds
//! its fluid particles to the (height, radius) bins when it lies in the averaging window, and gives a
//! few per-snapshot numbers (the top of the tracer, the intrusion's extent) for the time series. The
//! window's snapshots are read a second time for the jet-centred profiles (`meander`), whose centring
//! region is the first pass's mean jet region.

mod budget;
mod fits;
mod forces;
mod meander;
mod output;
mod pictures;
mod plots;
pub(crate) use plots::{FONT_NAME as PLOT_FONT, register_font as register_plot_font};
mod profiles;
mod run_dir;
mod series;
mod stratified;
pub mod theory;

pub use profiles::{Profiles, Radial};
pub use stratified::FrameStats;

use crate::scene::Case;
use anyhow::{Context, Result, bail, ensure};
use profiles::{Bins, Geometry, edge_bins};
use std::fmt;
use std::path::{Path, PathBuf};

/// What to analyse and where to write it.
#[derive(Clone, Debug)]
pub struct AnalyseOptions {
    /// Start of the averaging window [default: half the time of the last snapshot].
    pub from: Option<f64>,
    /// End of the averaging window [default: the last snapshot].
    pub to: Option<f64>,
    /// Output directory [default: RUN_DIR/analysis].
    pub out_dir: Option<PathBuf>,
    /// Times of the particle pictures (the nearest snapshot to each) [default: the middle and the last].
    pub pictures: Option<Vec<f64>>,
    /// Heights above the source (z0, z1) of the self-similar range the fits use [default: 5 source
    /// widths to 80 % of the height, or of z_max in a stratified scene].
    pub fit_range: Option<(f64, f64)>,
    /// The alpha of a stratified scene's MTT heights [default: the fitted alpha where positive, else
    /// the scene's]: `validate` gives the uniform plume's alpha_gauss.
    pub mtt_alpha: Option<f64>,
    /// Draw the PNG plots and pictures (tests switch them off for speed).
    pub plots: bool,
    /// Thickness of the height bands, in particle spacings.
    pub band: f64,
    /// Width of the radial bins, in particle spacings.
    pub radial_bin: f64,
    /// Evaluate the solver's own forces on the jet region, term by term (`analyse::forces`: the CPU
    /// rates of every snapshot in the window, two or three times over).
    pub forces: bool,
}

impl Default for AnalyseOptions {
    fn default() -> Self {
        // Bands of 2 dx hold two lattice rows: thin enough to resolve the growth of b over the fit range
        // (b changes by 4 alpha 2 dx = 0.8 dx per band in a planar jet), thick enough that each bin
        // averages a few particles per snapshot. Radial bins of dx resolve a half-width of a few dx.
        AnalyseOptions {
            from: None,
            to: None,
            out_dir: None,
            pictures: None,
            fit_range: None,
            mtt_alpha: None,
            plots: true,
            band: 2.0,
            radial_bin: 1.0,
            forces: false,
        }
    }
}

/// The flow a scene makes, from its source and ambient.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowKind {
    /// No source buoyancy: a pure (momentum-driven) jet.
    Jet,
    /// Source buoyancy in a uniform ambient: a (forced) plume.
    Plume,
    /// Source buoyancy in a linearly stratified ambient (N > 0).
    StratifiedPlume,
}

impl FlowKind {
    pub fn of(case: &Case) -> Option<FlowKind> {
        let src = case.source.as_ref()?;
        let n = case.effects.buoyancy.as_ref().map_or(0.0, |b| b.stratification);
        Some(if src.buoyancy == 0.0 {
            FlowKind::Jet
        } else if n > 0.0 {
            FlowKind::StratifiedPlume
        } else {
            FlowKind::Plume
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            FlowKind::Jet => "jet",
            FlowKind::Plume => "plume",
            FlowKind::StratifiedPlume => "stratified plume",
        }
    }
}

/// The numbers `analyse` measures. A value that could not be measured (too few points in the fit
/// range, no tracer field, ...) is NaN; [`Summary::rows`] says what each one is.
#[derive(Clone, Debug)]
pub struct Summary {
    pub kind: FlowKind,
    pub dimension: usize,
    /// The scene the run was made from (its text is in every snapshot).
    pub case: Case,
    pub snapshots: usize,
    /// The averaging window actually used: first and last snapshot time in it, and their count.
    pub window: (f64, f64),
    pub window_snapshots: usize,
    /// Source scales (top-hat, no pi): area A, Q0 = A w0, M0 = A w0^2, F0 = A w0 b0.
    pub source_width: f64,
    pub q0: f64,
    pub m0: f64,
    pub f0: f64,
    /// Buoyancy frequency N of the ambient (0 uniform).
    pub stratification: f64,
    /// The alpha the scene's eddy viscosity was derived from.
    pub alpha_scene: f64,
    /// Heights above the source of the fit range, and the number of height bands in it.
    pub fit_range: (f64, f64),
    pub fit_points: usize,
    /// Top-hat entrainment coefficient: round dQ/dz = 2 alpha M^(1/2), planar dQ/dz = 2 alpha M/Q.
    pub alpha: f64,
    /// The same from the Gaussian definition's fluxes (the core, without a co-flow around it).
    pub alpha_gauss: f64,
    /// What the similarity solution of the scene's eddy viscosity shows in the same definitions:
    /// alpha_gauss and d b_1/2/dz of the model flow of alpha_scene (NaN without one:
    /// `theory::model_similarity`). A run that matches them solves its model; the literature's values
    /// judge the model.
    pub alpha_gauss_model: f64,
    pub spreading_half_model: f64,
    /// d b/dz of the top-hat width (round b = Q/M^(1/2), planar b = Q^2/M).
    pub spreading_top_hat: f64,
    /// d b_1/2/dz of the velocity half-width.
    pub spreading_half: f64,
    /// d b_1/2/dz of the profile averaged about each snapshot's own centre (the jet's spreading
    /// without its sway), and the mean over the fit range of the sway's rms over that half-width.
    pub spreading_half_centred: f64,
    pub sway_over_b_half: f64,
    /// Height above the source where the fitted top-hat width is zero (the virtual origin).
    pub virtual_origin: f64,
    /// Exponents of power laws z^n fitted to Q, M, F and w_c over the fit range (origin at the source).
    pub exponent_q: f64,
    pub exponent_m: f64,
    pub exponent_q_virtual: f64,
    pub exponent_m_virtual: f64,
    pub exponent_wc_virtual: f64,
    /// Where the fitted b_1/2 line is zero, and n in w_c ~ (z - that)^n (the round plume's check).
    pub virtual_origin_half: f64,
    pub exponent_wc_half_origin: f64,
    pub exponent_f: f64,
    pub exponent_wc: f64,
    /// Mean of M over the fit range and the largest |M/mean - 1| there; the same for F and for the
    /// tracer flux C = integral of w c dA (Q0 where the tracer is conserved).
    pub m_mean: f64,
    pub m_deviation: f64,
    /// The largest |(M + M_pressure)/mean - 1| over the fit range (the flow force, which a
    /// boundary-layer jet conserves where its pressure departs from the ambient's), and the means of
    /// M_pressure/M and lateral_stress/M there: a jet whose pressure deficit is its resolved
    /// turbulence's has the two shares equal and opposite (`Profiles::lateral_stress`).
    pub flow_force_deviation: f64,
    pub pressure_share: f64,
    pub lateral_stress_share: f64,
    pub f_mean: f64,
    pub f_deviation: f64,
    pub c_mean: f64,
    pub c_deviation: f64,
    /// Q at the top of the fit range over Q at its bottom.
    pub q_ratio: f64,
    /// w_c at the top of the fit range over w_c at its bottom.
    pub wc_ratio: f64,
    /// The jet's centreline decay constant over the fit range: round B in w_c/w0 = B d/(z - z0), planar
    /// K in w_c/w0 = K ((z - z0)/W)^(-1/2) (REFERENCE.md; Hussein, Capp & George 1994 B = 5.8,
    /// Panchapakesan & Lumley 1993 6.06), with w0 the source velocity and d = 2 A^(1/2) the diameter of
    /// the disc's resolved area (W = A per unit length planar), so that M0 = A w0^2 is the injected one.
    pub decay_constant: f64,
    /// Time the marked fluid's top first reached the top of the fit range: a window starting earlier
    /// averages the starting jet or plume, not the established one.
    pub front_arrival: f64,
    /// The largest |Q/Q_mtt - 1| and |M/M_mtt - 1| over the fit range, against the top-hat MTT
    /// equations integrated from the source's own fluxes with the scene's alpha (profiles.csv's
    /// Q_mtt, M_mtt): how far the run is from its model's theory where no self-similar range is.
    pub q_mtt_deviation: f64,
    pub m_mtt_deviation: f64,
    /// How far the window is from a steady flow: the largest change of M between the window's first
    /// and second halves (by time) over the fit range, relative to the window's mean M there. NaN with
    /// fewer than two snapshots in either half.
    pub m_drift: f64,
    /// The jet region's momentum budget over the fit range (analyse::budget), as shares of M_mean: the
    /// momentum the eddy-viscous shear at the jet's edge takes from it (the box's return flow drags
    /// it), the momentum the radial flow carries out through the edge (resolved u_r'w'), and the
    /// change of M that the buoyancy force, the pressure force and these two leave unexplained.
    pub m_edge_shear_loss: f64,
    pub m_edge_advection_loss: f64,
    pub m_budget_residual: f64,
    /// What the ambient's pressure gradient takes from the jet region (analyse::budget): the
    /// integral of A dh_a/dz over the fit range over M_mean, h_a the ambient head (a part of the
    /// pressure force's).
    pub m_ambient_gradient_loss: f64,
    /// What the whole pressure force on the jet region takes from it over the fit range, over M_mean
    /// (minus the integral of `pressure_force`: the change of M_pressure, the ambient gradient and
    /// the flanks' pressure together).
    pub m_pressure_force_loss: f64,
    /// The integral over the fit range of d/dt (integral of w dA over the jet), the vertical momentum
    /// the jet region gains per unit time, from the window's halves, over M_mean: the budget's steady
    /// residual is this where the flow still accelerates. NaN with under two snapshots in a half.
    pub m_unsteady: f64,
    /// The solver's own forces on the jet region over the fit range (`--forces`, analyse::forces), as
    /// shares of M_mean: what the eddy viscosity and the artificial viscosity take from it, and what
    /// the other terms (pressure, body force, buoyancy) take beyond the continuum's buoyancy force and
    /// pressure force (from the mean fields). Against M_edge_shear_loss: how far Morris's operator on the run's
    /// particles is from nu dw/dr on the mean profile. NaN without `--forces`.
    pub m_viscous_force_loss: f64,
    pub m_artificial_force_loss: f64,
    pub m_other_force_loss: f64,
    /// The change of M over the fit range less the solver's forces and the edge's advection, over
    /// M_mean: zero for a steady flow whose momentum flux the bins measure, M_unsteady for one still
    /// accelerating. NaN without `--forces`.
    pub m_force_residual: f64,
    /// Its standard error over the window's snapshots (each snapshot's residual from its own forces and
    /// M, the edge's advection the window's mean; their spread is the instantaneous forces' sound and
    /// turbulence), with their autocorrelation (series::standard_error_of_mean). NaN without `--forces`
    /// or with one snapshot.
    pub m_force_residual_error: f64,
    /// Stratified scenes: the highest rise of the tracer over the run (the 5th-highest marked particle
    /// of each snapshot), its mean over the window, the rise height of the time-averaged momentum flux
    /// (where M first falls below 5 % of its largest value, above it), the spreading height, and MTT
    /// theory with `alpha_theory` (the measured alpha where it is positive, else the scene's) and F0.
    pub z_max: f64,
    pub z_top_window: f64,
    pub z_m: f64,
    /// Where the mean buoyancy flux changes sign: MTT's z_n on the time-averaged plume.
    pub z_f: f64,
    pub z_n: f64,
    pub alpha_theory: f64,
    pub z_max_theory: f64,
    pub z_n_theory: f64,
    /// The same MTT heights integrated from the source's own Q0, M0, F0 instead of a point source.
    pub z_max_source: f64,
    pub z_n_source: f64,
    /// Files written (CSV, HDF5, PNG).
    pub files: Vec<PathBuf>,
}

/// One line of the summary: name, value, unit, meaning.
pub struct Row {
    pub name: &'static str,
    pub value: f64,
    pub unit: &'static str,
    pub meaning: &'static str,
}

impl Summary {
    /// The summary as named rows (summary.csv, analysis.h5 attributes and the printed report).
    pub fn rows(&self) -> Vec<Row> {
        let row = |name, value, unit, meaning| Row { name, value, unit, meaning };
        let (flux, length) = if self.dimension == 2 { ("m^2/s", "m") } else { ("m^3/s", "m") };
        let mut rows = vec![
            row("window_start", self.window.0, "s", "time of the first snapshot averaged"),
            row("window_end", self.window.1, "s", "time of the last snapshot averaged"),
            row("window_snapshots", self.window_snapshots as f64, "", "snapshots averaged"),
            row("source_width", self.source_width, length, "slot width or disc diameter W"),
            row("Q0", self.q0, flux, "source volume flux A w0 (top-hat, no pi)"),
            row("M0", self.m0, "", "source momentum flux A w0^2"),
            row("F0", self.f0, "", "source buoyancy flux A w0 b0"),
            row("N", self.stratification, "1/s", "buoyancy frequency of the ambient"),
            row("alpha_scene", self.alpha_scene, "", "alpha the eddy viscosity was derived from"),
            row("fit_z0", self.fit_range.0, length, "bottom of the fit range (height above the source)"),
            row("fit_z1", self.fit_range.1, length, "top of the fit range"),
            row("fit_points", self.fit_points as f64, "", "height bands in the fit range"),
            row("alpha", self.alpha, "", "top-hat entrainment coefficient fitted over the range"),
            row("alpha_gauss", self.alpha_gauss, "", "the same from the Gaussian profile's fluxes (core only)"),
            row(
                "alpha_gauss_model",
                self.alpha_gauss_model,
                "",
                "alpha_gauss of the model's similarity solution for alpha_scene",
            ),
            row("db_dz", self.spreading_top_hat, "", "spreading rate of the top-hat width"),
            row("db_half_dz", self.spreading_half, "", "spreading rate of the velocity half-width"),
            row(
                "db_half_dz_model",
                self.spreading_half_model,
                "",
                "the same of the model's similarity solution for alpha_scene",
            ),
            row(
                "db_half_centred_dz",
                self.spreading_half_centred,
                "",
                "the same about each snapshot's own centre (sway left out)",
            ),
            row("sway_over_b_half", self.sway_over_b_half, "", "rms sway of the centre over the centred b_1/2"),
            row("virtual_origin", self.virtual_origin, length, "height where the fitted top-hat width is 0"),
            row("exponent_Q", self.exponent_q, "", "fitted n in Q ~ z^n"),
            row("exponent_M", self.exponent_m, "", "fitted n in M ~ z^n"),
            row(
                "exponent_Q_virtual",
                self.exponent_q_virtual,
                "",
                "fitted n in Q ~ (z - z_v)^n, z_v the virtual origin",
            ),
            row(
                "exponent_M_virtual",
                self.exponent_m_virtual,
                "",
                "fitted n in M ~ (z - z_v)^n, z_v the virtual origin",
            ),
            row(
                "exponent_wc_virtual",
                self.exponent_wc_virtual,
                "",
                "fitted n in w_c ~ (z - z_v)^n, z_v the virtual origin",
            ),
            row("virtual_origin_half", self.virtual_origin_half, length, "height where the fitted b_1/2 is 0"),
            row(
                "exponent_wc_half_origin",
                self.exponent_wc_half_origin,
                "",
                "fitted n in w_c ~ (z - z_h)^n, z_h where the fitted b_1/2 is 0",
            ),
            row("exponent_F", self.exponent_f, "", "fitted n in F ~ z^n"),
            row("exponent_wc", self.exponent_wc, "", "fitted n in w_c ~ z^n"),
            row("M_mean", self.m_mean, "", "mean momentum flux over the fit range"),
            row("M_deviation", self.m_deviation, "", "max |M/mean - 1| over the fit range"),
            row(
                "flow_force_deviation",
                self.flow_force_deviation,
                "",
                "max |(M + M_pressure)/mean - 1| over the fit range: the flow force, momentum flux and pressure excess",
            ),
            row(
                "pressure_share",
                self.pressure_share,
                "",
                "mean M_pressure/M over the fit range: the jet's pressure excess",
            ),
            row(
                "lateral_stress_share",
                self.lateral_stress_share,
                "",
                "mean lateral_stress/M over the fit range: the resolved fluctuations' <u_r'^2>, which a jet's own pressure deficit equals",
            ),
            row("F_mean", self.f_mean, "", "mean buoyancy flux over the fit range"),
            row("F_deviation", self.f_deviation, "", "max |F/mean - 1| over the fit range"),
            row("C_mean", self.c_mean, flux, "mean tracer flux over the fit range (Q0 if conserved)"),
            row("C_deviation", self.c_deviation, "", "max |C/mean - 1| over the fit range"),
            row(
                "Q_mtt_deviation",
                self.q_mtt_deviation,
                "",
                "max |Q/Q_mtt - 1| over the fit range, Q_mtt: MTT from the source's Q0, M0, F0 with alpha_scene",
            ),
            row("M_mtt_deviation", self.m_mtt_deviation, "", "the same for M"),
            row("Q_ratio", self.q_ratio, "", "Q(top of range)/Q(bottom)"),
            row("wc_ratio", self.wc_ratio, "", "w_c(top of range)/w_c(bottom)"),
            row(
                "decay_constant",
                self.decay_constant,
                "",
                "centreline decay: round B in w_c/w0 = B d/(z - z0), planar K in w_c/w0 = K ((z - z0)/W)^(-1/2)",
            ),
            row("front_arrival", self.front_arrival, "s", "time the marked fluid first reached the fit range's top"),
            row("M_drift", self.m_drift, "", "max |M(second half) - M(first half)| / mean M over the fit range"),
            row(
                "M_edge_shear_loss",
                self.m_edge_shear_loss,
                "",
                "momentum the shear at the jet's edge takes over the fit range, over M_mean",
            ),
            row(
                "M_edge_advection_loss",
                self.m_edge_advection_loss,
                "",
                "momentum the radial flow carries out through the jet's edge over the fit range, over M_mean",
            ),
            row(
                "M_budget_residual",
                self.m_budget_residual,
                "",
                "change of M over the fit range less the buoyancy force, the pressure force and both edge terms, over M_mean",
            ),
            row(
                "M_ambient_gradient_loss",
                self.m_ambient_gradient_loss,
                "",
                "momentum the ambient's rising pressure head takes from the jet region over the fit range, over M_mean",
            ),
            row(
                "M_pressure_force_loss",
                self.m_pressure_force_loss,
                "",
                "momentum the pressure force (minus the integral of dh/dz over the jet) takes over the fit range, over M_mean",
            ),
            row(
                "M_unsteady",
                self.m_unsteady,
                "",
                "minus the jet's momentum gain per time over the fit range (window halves), over M_mean",
            ),
            row(
                "M_viscous_force_loss",
                self.m_viscous_force_loss,
                "",
                "momentum the solver's eddy-viscous forces take from the jet region over the fit range, over M_mean (--forces)",
            ),
            row(
                "M_artificial_force_loss",
                self.m_artificial_force_loss,
                "",
                "the same for the artificial viscosity (--forces)",
            ),
            row(
                "M_other_force_loss",
                self.m_other_force_loss,
                "",
                "what pressure, body force and buoyancy take beyond buoyancy_force + pressure_force, over M_mean (--forces)",
            ),
            row(
                "M_force_residual",
                self.m_force_residual,
                "",
                "change of M over the fit range less the solver's forces and the edge's advection, over M_mean (--forces; M_unsteady if unsteady)",
            ),
            row(
                "M_force_residual_error",
                self.m_force_residual_error,
                "",
                "standard error of M_force_residual: the spread of each snapshot's residual (its own forces and M) over sqrt(n/tau), tau their autocorrelation time in snapshots (--forces)",
            ),
        ];
        if self.kind == FlowKind::StratifiedPlume {
            rows.extend([
                row("z_max", self.z_max, length, "highest rise of the tracer over the run"),
                row("z_top_window", self.z_top_window, length, "mean top of the tracer over the window"),
                row("z_M", self.z_m, length, "rise height of the mean momentum flux (5 % of its peak)"),
                row("z_F", self.z_f, length, "height where the mean buoyancy flux changes sign"),
                row("z_n", self.z_n, length, "tracer centroid height of the intrusion over the window"),
                row("z_n_over_z_max", self.z_n / self.z_max, "", "spreading over rise height"),
                row(
                    "alpha_theory",
                    self.alpha_theory,
                    "",
                    "alpha of the MTT heights (measured if > 0, else the scene's)",
                ),
                row("z_max_theory", self.z_max_theory, length, "MTT z_max for alpha_theory and F0"),
                row("z_n_theory", self.z_n_theory, length, "MTT z_n for alpha_theory and F0"),
                row("z_max_source", self.z_max_source, length, "MTT z_max from the source's Q0, M0, F0"),
                row("z_n_source", self.z_n_source, length, "MTT z_n from the source's Q0, M0, F0"),
            ]);
        }
        rows
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}-D {} ({}), {} snapshots, averaged over t = {:.3}..{:.3} ({} snapshots)",
            self.dimension,
            self.kind.name(),
            self.case.path.display(),
            self.snapshots,
            self.window.0,
            self.window.1,
            self.window_snapshots
        )?;
        for r in self.rows().iter().skip(3) {
            writeln!(f, "  {:<16} {:>12.5} {:<6} {}", r.name, r.value, r.unit, r.meaning)?;
        }
        Ok(())
    }
}

/// Analyses the run in `run_dir` and writes profiles.csv, summary.csv, timeseries.csv, analysis.h5 and
/// (with `options.plots`) PNG plots and pictures to the output directory.
pub fn analyse(run_dir: &Path, options: &AnalyseOptions) -> Result<Summary> {
    ensure!(options.band > 0.0 && options.radial_bin > 0.0, "the band and radial bin widths must be > 0");
    let run = run_dir::RunDir::open(run_dir)?;
    let case = &run.case;
    let kind = FlowKind::of(case).expect("RunDir::open refuses a scene without a source");
    let last = run.entries.last().expect("RunDir::open refuses an empty directory").time;
    // A run the guard stopped: its snapshots end early, at its last good state, which the fits below
    // would otherwise present as the flow's.
    if let Ok(report) = std::fs::read_to_string(run_dir.join(crate::run::BLOW_UP_REPORT)) {
        let stop = toml::from_str::<toml::Table>(&report).ok();
        let field = |k: &str| stop.as_ref().and_then(|t| t.get(k)).map(|v| v.to_string()).unwrap_or("?".into());
        eprintln!(
            "warning: {} stopped at t = {} ({}: {}), so its snapshots end at t = {last}; the analysis covers only what ran",
            run_dir.display(),
            field("time"),
            crate::run::BLOW_UP_REPORT,
            field("detail").trim_matches('"')
        );
    }
    let from = options.from.unwrap_or(0.5 * last);
    let to = options.to.unwrap_or(f64::INFINITY);
    ensure!(!from.is_nan() && !to.is_nan(), "--from/--to: give times, not NaN");
    ensure!(from <= to, "--from {from} is after --to {to}");
    if let Some(a) = options.mtt_alpha {
        ensure!(a.is_finite() && a > 0.0, "--mtt-alpha {a}: give an entrainment coefficient > 0 (about 0.1)");
    }
    if let Some(times) = &options.pictures {
        ensure!(
            times.iter().all(|t| t.is_finite() && *t >= 0.0),
            "--pictures {times:?}: give finite times >= 0 (each picks the nearest snapshot)"
        );
        let slack = case.snapshot_interval;
        for t in times.iter().filter(|&&t| t > last + slack) {
            eprintln!("warning: --pictures {t}: the run's snapshots end at t = {last}; drawing the last one");
        }
    }

    let out_dir = options.out_dir.clone().unwrap_or_else(|| run_dir.join("analysis"));
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create the analysis directory {}", out_dir.display()))?;
    let mut files = Vec::new();

    let geometry = Geometry::new(case, options.band, options.radial_bin);
    let mut bins = Bins::new(&geometry);
    // The window's halves by time, to tell a steady flow from one still settling (`m_drift`).
    let middle = 0.5 * (from + to.min(last));
    let mut halves = [Bins::new(&geometry), Bins::new(&geometry)];
    let mut half_snapshots = [0usize; 2];
    let mut half_times = [0.0f64; 2];
    let picture_steps = pictures::choose(&run.entries, options.pictures.as_deref());
    let mut frames = Vec::with_capacity(run.entries.len());
    let mut window = (f64::INFINITY, f64::NEG_INFINITY);
    let mut window_snapshots = 0;
    let mut in_window = Vec::new();
    for entry in &run.entries {
        let snap = run.read(entry)?;
        let frame = geometry.frame(&snap).with_context(|| format!("{}", run.path(entry).display()))?;
        frames.push(stratified::frame_stats(&frame));
        let t = snap.time;
        if t >= from - 1e-9 && t <= to + 1e-9 {
            bins.add(&frame);
            let half = usize::from(t > middle + 1e-9);
            halves[half].add(&frame);
            half_snapshots[half] += 1;
            half_times[half] += t;
            in_window.push(entry);
            window = (window.0.min(t), window.1.max(t));
            window_snapshots += 1;
        }
        if options.plots && picture_steps.contains(&entry.step) {
            files.extend(pictures::draw(&out_dir, &geometry, case, &frame)?);
        }
    }
    if window_snapshots == 0 {
        bail!(
            "{}: no snapshot lies in the averaging window t = {from}..{to} (the run's snapshots span t = {}..{last}); choose --from/--to within it",
            run_dir.display(),
            run.entries[0].time
        );
    }

    let mut profiles = bins.profiles();
    // Second pass over the window: the profiles about each snapshot's own centre (analyse::meander).
    let mut meander = meander::Meander::new(&geometry);
    for &entry in &in_window {
        let snap = run.read(entry)?;
        let frame = geometry.frame(&snap).with_context(|| format!("{}", run.path(entry).display()))?;
        meander.add(&frame, &profiles.edge);
    }
    // Third pass, on request: the solver's own forces on the jet region (analyse::forces).
    let mut forces = forces::ForceSums::new(&geometry);
    if options.forces {
        let edge: Vec<usize> = profiles.edge.iter().map(|&e| edge_bins(e, geometry.dr).unwrap_or(0)).collect();
        for &entry in &in_window {
            let snap = run.read(entry)?;
            forces.add(case, &snap, &geometry, &edge).with_context(|| format!("{}", run.path(entry).display()))?;
        }
    }
    forces.into_profiles(&geometry, &mut profiles);
    let radial = Radial::new(&bins, &meander.centred);
    let centred = meander.centred.profiles();
    profiles.b_half_centred = centred.b_half;
    profiles.w_c_centred = centred.w_c;
    profiles.sway = meander.sway();
    let summary = summarise(case, kind, &run, &profiles, &bins, &frames, window, window_snapshots, options);
    let mut summary = summary?;
    let mtt = theory::mtt_from_source(
        summary.dimension,
        summary.alpha_scene,
        summary.q0,
        summary.m0,
        summary.f0,
        summary.stratification,
        &profiles.z,
    );
    (profiles.q_mtt, profiles.m_mtt, profiles.f_mtt) =
        (mtt.iter().map(|r| r[0]).collect(), mtt.iter().map(|r| r[1]).collect(), mtt.iter().map(|r| r[2]).collect());
    (summary.q_mtt_deviation, summary.m_mtt_deviation) = mtt_deviations(&profiles, summary.fit_range);
    let nu = |z: f64| {
        let profile = case.effects.eddy_profile.map_or(1.0, |p| p.factor(z + geometry.z_source));
        case.effects.viscosity.map_or(0.0, |nu| nu * profile)
    };
    (profiles.edge_shear, profiles.edge_advection) = budget::edge_terms(&bins, &profiles.edge, geometry.dimension, nu);
    let budget = budget::over_range(&profiles, summary.fit_range, summary.m_mean, geometry.dimension);
    summary.m_edge_shear_loss = budget.shear_loss;
    summary.m_edge_advection_loss = budget.advection_loss;
    summary.m_budget_residual = budget.residual;
    summary.m_ambient_gradient_loss = budget.ambient_gradient_loss;
    summary.m_pressure_force_loss = budget.pressure_force_loss;
    let force_losses = budget::forces_over_range(&profiles, summary.fit_range, summary.m_mean);
    summary.m_viscous_force_loss = force_losses.viscous;
    summary.m_artificial_force_loss = force_losses.artificial;
    summary.m_other_force_loss = force_losses.other;
    summary.m_force_residual = force_losses.residual;
    summary.m_force_residual_error = force_losses.residual_error;
    if half_snapshots.iter().all(|&n| n >= 2) {
        let (early, late) = (halves[0].profiles(), halves[1].profiles());
        summary.m_drift = m_drift(&profiles, &early, &late, summary.fit_range);
        let span = half_times[1] / half_snapshots[1] as f64 - half_times[0] / half_snapshots[0] as f64;
        summary.m_unsteady = budget::unsteady(&profiles, &early, &late, span, summary.fit_range, summary.m_mean);
    }
    if summary.m_drift > STEADY_DRIFT {
        eprintln!(
            "warning: {}: the momentum flux over the fit range changes by {:.1} % of its mean between the window's halves (t = {:.3}..{middle:.3} and after): the flow is still settling; run longer and pass a later --from",
            run_dir.display(),
            100.0 * summary.m_drift,
            window.0
        );
    }
    // An empty default range has had its own warning.
    if summary.fit_points < 2 && summary.fit_range.0 < summary.fit_range.1 {
        eprintln!(
            "warning: {}: only {} height bands of the fit range z = {:.3}..{:.3} hold flow in the window t = {:.3}..{:.3}: no fit, so alpha, the spreading rates and the exponents are NaN; run longer, or lower --fit-range",
            run_dir.display(),
            summary.fit_points,
            summary.fit_range.0,
            summary.fit_range.1,
            window.0,
            window.1
        );
    }
    let has_tracer = frames.iter().any(|f| f.top.is_finite());
    if has_tracer && summary.front_arrival.is_nan() {
        eprintln!(
            "warning: {}: the marked fluid never reached the top of the fit range (z = {:.3}): the flow there is not established; run longer or lower --fit-range",
            run_dir.display(),
            summary.fit_range.1
        );
    } else if summary.front_arrival > window.0 {
        eprintln!(
            "warning: {}: the marked fluid first reached the top of the fit range (z = {:.3}) at t = {:.3}, after the window starts (t = {:.3}): the average includes the starting flow; run longer or pass --from {:.3} or later",
            run_dir.display(),
            summary.fit_range.1,
            summary.front_arrival,
            window.0,
            summary.front_arrival
        );
    }
    files.extend(output::write_all(&out_dir, &profiles, &radial, &frames, &summary)?);
    if options.plots {
        files.extend(plots::profile_plots(&out_dir, &profiles, &summary)?);
        files.extend(plots::similarity_plot(&out_dir, &profiles, &radial, &summary)?);
        files.extend(plots::timeseries_plot(&out_dir, &frames, &summary)?);
    }
    summary.files = files;
    Ok(summary)
}

/// The largest |Q/Q_mtt - 1| and |M/M_mtt - 1| over the bands of the fit range where both are
/// defined (NaN where none is).
fn mtt_deviations(p: &Profiles, (z0, z1): (f64, f64)) -> (f64, f64) {
    let bands = || (0..p.z.len()).filter(|&j| p.z[j] >= z0 && p.z[j] <= z1);
    let worst = |got: &[f64], model: &[f64]| {
        let devs: Vec<f64> = bands().map(|j| (got[j] / model[j] - 1.0).abs()).filter(|d| d.is_finite()).collect();
        if devs.is_empty() { f64::NAN } else { devs.into_iter().fold(0.0, f64::max) }
    };
    (worst(&p.q, &p.q_mtt), worst(&p.m, &p.m_mtt))
}

/// The drift of M between the window's halves above which `analyse` warns that the flow is still
/// settling: the round set's M tolerance (5 %), since a drift that large hides an error that large.
/// The 3-D jet at 4 across (docs/validation.md, "Settling") drifts by more until 1.5-1.7 times the
/// front's arrival at a height.
pub const STEADY_DRIFT: f64 = 0.05;

/// Largest |M_late - M_early| over the bands of the fit range that hold a jet in the whole window's
/// profiles, over their mean M.
fn m_drift(all: &Profiles, early: &Profiles, late: &Profiles, (z0, z1): (f64, f64)) -> f64 {
    let bands: Vec<usize> =
        (0..all.z.len()).filter(|&j| all.z[j] >= z0 && all.z[j] <= z1 && all.q[j] > 0.0 && all.m[j] > 0.0).collect();
    if bands.is_empty() {
        return f64::NAN;
    }
    let mean = bands.iter().map(|&j| all.m[j]).sum::<f64>() / bands.len() as f64;
    // A band one half never sampled makes the drift unknown (NaN, which fails the check), not smaller.
    bands
        .iter()
        .map(|&j| (late.m[j] - early.m[j]).abs())
        .fold(0.0f64, |a, d| if d.is_nan() || a.is_nan() { f64::NAN } else { a.max(d) })
        / mean
}

#[allow(clippy::too_many_arguments)]
fn summarise(
    case: &Case,
    kind: FlowKind,
    run: &run_dir::RunDir,
    profiles: &Profiles,
    bins: &Bins,
    frames: &[FrameStats],
    window: (f64, f64),
    window_snapshots: usize,
    options: &AnalyseOptions,
) -> Result<Summary> {
    let d = case.dimension;
    let src = case.source.as_ref().expect("checked by RunDir::open");
    let area = src.area();
    let n = case.effects.buoyancy.as_ref().map_or(0.0, |b| b.stratification);
    let height = case.hi[d - 1] - case.lo[d - 1];

    let nan = f64::NAN;
    let (z_max, z_top_window, z_m, z_n, z_f) = if kind == FlowKind::StratifiedPlume {
        let z_max = stratified::z_max(frames);
        let z_top = stratified::mean_top(frames, window);
        (z_max, z_top, stratified::z_m(profiles), stratified::z_n(bins, z_max), stratified::z_f(profiles))
    } else {
        (nan, nan, nan, nan, nan)
    };
    // The self-similar range: far enough from the source for its width to be forgotten (5 W), and
    // below the top (the open top removes fluid; the flow feels it within a few widths) or below the
    // rise height, where the plume stops being a plume (the lower of the two rise heights: the
    // tracer's keeps growing where the box fills, docs/validation.md).
    let fit_range = match options.fit_range {
        Some(r) => r,
        None => {
            let rise = z_max.min(z_m);
            // Below the sponge or the outlet under the top, where there is one.
            let layer =
                case.effects.sponge.map_or(0.0, |s| s.thickness).max(case.effects.outlet.map_or(0.0, |o| o.depth));
            let free = height - layer;
            let top = if rise.is_finite() { rise.min(free) } else { free };
            let range = (5.0 * src.width, 0.8 * top);
            if range.0 >= range.1 {
                // A small box (the quick 3-D stratified plume) leaves no self-similar range; the
                // heights of a stratified plume need no fit, so the analysis goes on without one.
                eprintln!(
                    "warning: {}: no self-similar range: 5 source widths above the source (z = {:.3}) lie above 80 % of {} (z = {:.3}), so there is no fit: alpha, the spreading rates and the exponents are NaN{}; give --fit-range z0,z1 to fit nearer the source",
                    run.dir.display(),
                    range.0,
                    if rise.is_finite() && rise < free { "the rise height" } else { "the free height under the top" },
                    range.1,
                    if kind == FlowKind::StratifiedPlume { " and the MTT heights use the scene's alpha" } else { "" }
                );
            }
            range
        }
    };
    ensure!(
        options.fit_range.is_none() || fit_range.0 < fit_range.1,
        "{}: the fit range z = {}..{} is empty; give --fit-range z0,z1 with z0 < z1",
        run.dir.display(),
        fit_range.0,
        fit_range.1
    );
    // Heights are above the source, which sits on the domain's floor.
    ensure!(
        fit_range.0 >= 0.0 && fit_range.1 <= height,
        "{}: the fit range z = {}..{} reaches outside the domain (heights above the source run 0..{height}); give --fit-range z0,z1 within it",
        run.dir.display(),
        fit_range.0,
        fit_range.1
    );
    let fit = fits::fit(profiles, d, fit_range);

    let f0 = area * src.velocity * src.buoyancy;
    let q0 = area * src.velocity;
    // MTT with the measured alpha where the fit found one, else the scene's.
    let alpha_theory = options.mtt_alpha.unwrap_or(if fit.alpha.is_finite() && fit.alpha > 0.0 {
        fit.alpha
    } else {
        case.entrainment.unwrap_or(nan)
    });
    let front_arrival = frames.iter().find(|f| f.top >= fit_range.1).map_or(nan, |f| f.time);
    // The stratified plume is the uniform one only below its neutral height: no model values.
    let model = theory::model_similarity(case).filter(|_| kind != FlowKind::StratifiedPlume);
    let alpha_scene = case.entrainment.unwrap_or(nan);
    Ok(Summary {
        kind,
        dimension: d,
        case: case.clone(),
        snapshots: run.entries.len(),
        window,
        window_snapshots,
        source_width: src.width,
        q0,
        m0: q0 * src.velocity,
        f0,
        stratification: n,
        alpha_scene,
        fit_range,
        fit_points: fit.points,
        alpha: fit.alpha,
        alpha_gauss: fit.alpha_gauss,
        alpha_gauss_model: model.map_or(nan, |m| m.gaussian_alpha * alpha_scene),
        spreading_half_model: model.map_or(nan, |m| m.half_width_spreading * alpha_scene),
        spreading_top_hat: fit.spreading_top_hat,
        spreading_half: fit.spreading_half,
        spreading_half_centred: fit.spreading_half_centred,
        sway_over_b_half: fit.sway_over_b_half,
        virtual_origin: fit.virtual_origin,
        exponent_q: fit.exponent_q,
        exponent_m: fit.exponent_m,
        exponent_q_virtual: fit.exponent_q_virtual,
        exponent_m_virtual: fit.exponent_m_virtual,
        exponent_wc_virtual: fit.exponent_wc_virtual,
        virtual_origin_half: fit.virtual_origin_half,
        exponent_wc_half_origin: fit.exponent_wc_half_origin,
        exponent_f: fit.exponent_f,
        exponent_wc: fit.exponent_wc,
        m_mean: fit.m.0,
        m_deviation: fit.m.1,
        flow_force_deviation: fit.flow_force.1,
        pressure_share: fit.pressure_share,
        lateral_stress_share: fit.lateral_stress_share,
        f_mean: fit.f.0,
        f_deviation: fit.f.1,
        c_mean: fit.c.0,
        c_deviation: fit.c.1,
        q_ratio: fit.q_ratio,
        wc_ratio: fit.wc_ratio,
        // A jet's constant only: a plume's w_c does not decay as a jet's.
        decay_constant: if kind == FlowKind::Jet {
            decay_constant(d, area, src.velocity, fit.decay_slope)
        } else {
            nan
        },
        front_arrival,
        q_mtt_deviation: nan,
        m_edge_shear_loss: nan,
        m_edge_advection_loss: nan,
        m_budget_residual: nan,
        m_unsteady: nan,
        m_viscous_force_loss: nan,
        m_artificial_force_loss: nan,
        m_other_force_loss: nan,
        m_force_residual: nan,
        m_force_residual_error: nan,
        m_ambient_gradient_loss: nan,
        m_pressure_force_loss: nan,
        m_mtt_deviation: nan,
        m_drift: nan,
        z_max,
        z_top_window,
        z_m,
        z_f,
        z_n,
        alpha_theory: nan,
        z_max_theory: nan,
        z_n_theory: nan,
        z_max_source: nan,
        z_n_source: nan,
        files: Vec::new(),
    }
    .with_mtt_alpha(alpha_theory))
}

impl Summary {
    /// The MTT heights of a stratified scene (point source of F0, and from the source's Q0, M0, F0)
    /// for this alpha; NaN for the other flows. `validate` gives the alpha the uniform-ambient plume
    /// of its set measures where the stratified run's own fit is not a plume's (docs/validation.md).
    pub fn with_mtt_alpha(mut self, alpha: f64) -> Summary {
        if self.kind != FlowKind::StratifiedPlume {
            return self;
        }
        let (d, f0, n) = (self.dimension, self.f0, self.stratification);
        self.alpha_theory = alpha;
        self.z_max_theory = theory::stratified_z_max(d, alpha, f0, n);
        self.z_n_theory = theory::stratified_zn_ratio(d) * self.z_max_theory;
        (self.z_max_source, self.z_n_source) =
            theory::stratified_heights_from_source(d, alpha, self.q0, self.m0, f0, n);
        self
    }
}

/// The centreline decay constant from the slope s of 1/w_c (round) or 1/w_c^2 (planar) against z:
/// round w0/w_c = (z - z0)/(B d) gives B = 1/(s w0 d), d = 2 A^(1/2); planar (w0/w_c)^2 = (z - z0)/(K^2 W)
/// gives K = (s w0^2 W)^(-1/2), W = A.
fn decay_constant(dimension: usize, area: f64, w0: f64, slope: f64) -> f64 {
    if !(slope > 0.0 && w0 > 0.0) {
        return f64::NAN;
    }
    if dimension == 2 { 1.0 / (slope * w0 * w0 * area).sqrt() } else { 1.0 / (slope * w0 * 2.0 * area.sqrt()) }
}

#[cfg(test)]
mod tests {
    use super::decay_constant;

    #[test]
    fn decay_constant_of_exact_similarity_jets() {
        // w_c/w0 = B d/(z - z0) (round) and K ((z - z0)/W)^(-1/2) (planar), sampled over a range,
        // fitted as the analysis does (a line through 1/w_c^k), give back B and K to round-off.
        let (w0, z0) = (1.5, -0.07);
        let z: Vec<f64> = (0..30).map(|i| 0.4 + 0.03 * i as f64).collect();
        let (b, area) = (5.8, 0.0036);
        let d = 2.0 * f64::sqrt(area);
        let inverse: Vec<f64> = z.iter().map(|z| (z - z0) / (w0 * b * d)).collect();
        let (_, s) = super::fits::linear(&z, &inverse).unwrap();
        assert!((decay_constant(3, area, w0, s) / b - 1.0).abs() < 1e-12);
        let (k, width) = (2.5, 0.05);
        let inverse: Vec<f64> = z.iter().map(|z| ((z - z0) / width) / (w0 * k).powi(2)).collect();
        let (_, s) = super::fits::linear(&z, &inverse).unwrap();
        assert!((decay_constant(2, width, w0, s) / k - 1.0).abs() < 1e-12);
        assert!(decay_constant(3, area, w0, -s).is_nan(), "a centreline speed that grows has no decay constant");
    }
}
