//! `plumesph validate`: runs the three quick 2-D free-shear-flow scenes (or, with `--3d`, the three
//! round ones), analyses them and checks the results against similarity theory and the literature
//! (../shared/REFERENCE.md; the checks of issues 4 and 27). docs/validation.md explains each check and
//! shows a measured table.

use crate::analyse::theory::{
    self, LINE_PLUME_ALPHA, LINE_PLUME_ALPHA_TOLERANCE, PLANAR_JET_SPREADING, ROUND_JET_DECAY,
    ROUND_JET_SPREADING_HCG_PL, ROUND_PLUME_ALPHA,
};
use crate::analyse::{AnalyseOptions, FlowKind, STEADY_DRIFT, Summary, analyse};
use crate::output::significant;
use crate::output::snapshot::read_snapshot;
use crate::output::xdmf::scan_series;
use crate::run::{RunOptions, run};
use crate::scene::Case;
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The scenes validated, in order (cases/<name>.toml).
pub const SCENES: [&str; 3] = ["jet_2d_quick", "plume_2d_quick", "stratified_plume_2d_quick"];

/// The round scenes of `--3d` (issue 27): sized for a GPU (docs/validation.md, "3-D"), hours on 2 cores.
pub const SCENES_3D: [&str; 3] = ["jet_3d", "plume_3d", "stratified_plume_3d"];

/// The jet is also run at twice its spacing (written to OUT/<this>.toml): its spreading rate carries
/// a discretisation error that the pair removes by Richardson extrapolation, and the converged rate is
/// what the literature's is compared with.
pub const COARSE_JET: &str = "jet_2d_quick_2dx";

/// Observed order of convergence of the jet's spreading rate in dx, from 2, 4 and 8 particles across
/// the slot (d b_1/2/dz = 0.1438, 0.1273, 0.1217, session 13, docs/validation.md):
/// p = log2((0.1438 - 0.1273)/(0.1273 - 0.1217)) = 1.56. The error behaves as an extra viscosity of
/// the discretisation that falls with h.
pub const JET_SPREADING_ORDER: f64 = 1.56;

/// Tolerances of issue 4: fluxes theory holds constant within 10 %; rise and spreading heights within
/// 20 % of MTT; the jet's spreading rate within 10 % of the literature band; the plume's exponent of M
/// within 0.2, fitted about its virtual origin z_v (about the source, z_v shifts the apparent exponent
/// by about z_v/z: 0.3 for the quick plume, whose pure source puts z_v 4.6 slot widths below it).
const FLUX_TOLERANCE: f64 = 0.10;
const HEIGHT_TOLERANCE: f64 = 0.20;
const SPREADING_TOLERANCE: f64 = 0.10;
const EXPONENT_TOLERANCE: f64 = 0.2;
/// Issue 27's tolerances for the round flows: fluxes constant within 5 %, the plume's alpha within 15 %
/// of 0.12, the stratified heights and their ratio within 10 % of MTT from the source's own fluxes; the
/// jet's spreading rate and decay constant within 10 % of the band the two experiments span; the
/// plume's w_c exponent within 0.1 of -1/3 (a third of the way to a line plume's 0, far from a jet's -1).
const ROUND_FLUX_TOLERANCE: f64 = 0.05;
const ROUND_HEIGHT_TOLERANCE: f64 = 0.10;
const ROUND_PLUME_ALPHA_TOLERANCE: f64 = 0.15;
const ROUND_WC_EXPONENT_TOLERANCE: f64 = 0.1;
/// The jet's alpha against the alpha its eddy viscosity was derived from (docs/physics.md): the model
/// is consistent if the flow entrains at its design rate; 15 % as for the line plume's alpha.
const DESIGN_ALPHA_TOLERANCE: f64 = 0.15;

#[derive(Clone, Debug)]
pub struct ValidateOptions {
    /// Directory holding the scenes.
    pub cases: PathBuf,
    /// Runs go to OUT/<scene>, the table to OUT/validation.md.
    pub out: PathBuf,
    /// End time overriding the scenes' (shorter, less converged runs).
    pub until: Option<f64>,
    /// Analyse a finished run already in OUT/<scene> (same scene text, reaching the end time) instead
    /// of running it again.
    pub reuse: bool,
    pub progress: bool,
    /// The round (3-D) set instead of the planar one.
    pub round: bool,
    /// Run on this GPU device instead of the CPU (the GPU runs f32).
    pub gpu: Option<std::sync::Arc<crate::gpu::GpuContext>>,
    /// Precision of the CPU runs.
    pub precision: crate::run::Precision,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Pass,
    Fail,
    /// Reported for information, not a check.
    Info,
}

#[derive(Clone, Debug)]
pub struct Check {
    pub scene: &'static str,
    pub quantity: String,
    pub measured: f64,
    pub reference: String,
    pub tolerance: String,
    pub outcome: Outcome,
}

pub struct Report {
    pub checks: Vec<Check>,
    /// Per scene: the commands that reproduce its run and analysis.
    pub commands: Vec<(&'static str, String)>,
    pub summaries: Vec<Summary>,
}

impl Report {
    pub fn failed(&self) -> Vec<&Check> {
        self.checks.iter().filter(|c| c.outcome == Outcome::Fail).collect()
    }

    pub fn command(&self, scene: &str) -> Option<&str> {
        self.commands.iter().find(|(s, _)| *s == scene).map(|(_, c)| c.as_str())
    }

    /// The table as markdown (printed, and written to OUT/validation.md).
    pub fn markdown(&self) -> String {
        let mut t = String::from("| scene | quantity | measured | theory / reference | tolerance | result |\n");
        t.push_str("|---|---|---|---|---|---|\n");
        for c in &self.checks {
            let result = match c.outcome {
                Outcome::Pass => "pass",
                Outcome::Fail => "**FAIL**",
                Outcome::Info => "info",
            };
            let _ = writeln!(
                t,
                "| {} | {} | {} | {} | {} | {} |",
                c.scene,
                c.quantity,
                significant(c.measured, 4),
                c.reference,
                c.tolerance,
                result
            );
        }
        t
    }
}

/// Runs (or reuses) and analyses every scene, and checks the results.
pub fn validate(opts: &ValidateOptions) -> Result<Report> {
    let mut report = Report { checks: Vec::new(), commands: Vec::new(), summaries: Vec::new() };
    std::fs::create_dir_all(&opts.out).with_context(|| format!("cannot create {}", opts.out.display()))?;
    let scenes = if opts.round { SCENES_3D } else { SCENES };
    // Every scene is read before any runs: a bad one is refused before hours of the others.
    let mut runs = Vec::new();
    for scene in scenes {
        let path = opts.cases.join(format!("{scene}.toml"));
        runs.push((scene, Case::load(&path)?, path));
    }
    if !opts.round {
        let path = write_coarse_jet(&runs[0].1, &opts.out)?;
        runs.push((COARSE_JET, Case::load(&path)?, path));
    }
    let backend = match (&opts.gpu, opts.precision) {
        (Some(_), _) => " --backend gpu".to_string(),
        (None, crate::run::Precision::F64) => " --backend cpu".to_string(),
        (None, crate::run::Precision::F32) => " --backend cpu --precision f32".to_string(),
    };
    let mut plume_alpha = None;
    for (scene, case, path) in runs {
        let out = opts.out.join(scene);
        let until = opts.until.map(|t| format!(" --until {t}")).unwrap_or_default();
        let command = format!(
            "plumesph run {}{backend} --out {}{until} && plumesph analyse {}",
            path.display(),
            out.display(),
            out.display()
        );
        report.commands.push((scene, command));
        let t_end = opts.until.unwrap_or(case.t_end);
        if opts.reuse && finished(&out, &case, t_end) {
            eprintln!("{scene}: reusing the finished run in {}", out.display());
        } else {
            let on = opts.gpu.as_ref().map_or("the CPU".to_string(), |g| g.describe());
            eprintln!("{scene}: running {} to t = {t_end} on {on} into {}", path.display(), out.display());
            clear_snapshots(&out)?;
            let mut ro = RunOptions::new(&out);
            ro.until = opts.until;
            ro.progress = opts.progress;
            ro.gpu = opts.gpu.clone();
            ro.precision = opts.precision;
            let summary = run(&case, &ro)?;
            eprintln!("{scene}: {summary}");
        }
        let summary = analyse(&out, &AnalyseOptions::default())
            .with_context(|| format!("cannot analyse {scene} in {}", out.display()))?;
        // The stratified plume's heights against MTT with the entrainment the same model shows in a
        // uniform ambient: its own fit below z_max mixes the plume with the intrusion and the return
        // flow (the quick 2-D scene's gave -0.127 and 0.002 for plumes that entrain at 0.12 and 0.115).
        let summary = match plume_alpha {
            Some(a) if summary.kind == FlowKind::StratifiedPlume => summary.with_mtt_alpha(a),
            _ => summary,
        };
        if summary.kind == FlowKind::Plume && summary.alpha_gauss > 0.0 {
            plume_alpha = Some(summary.alpha_gauss);
        }
        if scene == COARSE_JET {
            report.checks.extend(jet_convergence(&report.summaries[0], &summary));
        } else if opts.round {
            report.checks.extend(round_checks(scene, &summary));
        } else {
            report.checks.extend(checks(scene, &summary));
        }
        report.summaries.push(summary);
    }
    let md = opts.out.join("validation.md");
    let text = report.markdown();
    crate::output::snapshot::write_atomic(&md, |tmp| Ok(std::fs::write(tmp, &text)?))
        .with_context(|| format!("cannot write {}", md.display()))?;
    Ok(report)
}

/// The jet scene at twice its spacing, written beside the runs (its own file, so that its runs are its
/// own and the printed command reproduces it). Returns its path.
fn write_coarse_jet(case: &Case, out: &Path) -> Result<PathBuf> {
    let jet = &case.path;
    let text = crate::scene::override_key(&case.text, "particles.spacing", toml::Value::Float(2.0 * case.dx))
        .map_err(|e| anyhow::anyhow!("{}: {e}", jet.display()))?;
    let text = format!("# {} at twice its spacing, written by plumesph validate.\n{text}", jet.display());
    let path = out.join(format!("{COARSE_JET}.toml"));
    Case::from_text(&path, &text)?;
    crate::output::snapshot::write_atomic(&path, |tmp| Ok(std::fs::write(tmp, &text)?))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

/// The jet's spreading rate at 2 dx, and its Richardson extrapolation to dx -> 0 with the observed
/// order, b' + (b'(dx) - b'(2 dx))/(2^p - 1), against the literature.
pub fn jet_convergence(fine: &Summary, coarse: &Summary) -> Vec<Check> {
    let (a, b) = PLANAR_JET_SPREADING;
    let (lo, hi) = (a * (1.0 - SPREADING_TOLERANCE), b * (1.0 + SPREADING_TOLERANCE));
    let converged = richardson(fine.spreading_half, coarse.spreading_half, JET_SPREADING_ORDER);
    let check = |quantity: &str, measured: f64, tolerance: String, outcome: Outcome| Check {
        scene: COARSE_JET,
        quantity: quantity.to_string(),
        measured,
        reference: format!("{a}-{b} (planar jet)"),
        tolerance,
        outcome,
    };
    vec![
        check("spreading rate d b_1/2/dz at 2 dx", coarse.spreading_half, "-".into(), Outcome::Info),
        check(
            &format!("spreading rate extrapolated to dx -> 0 (Richardson, order {JET_SPREADING_ORDER})"),
            converged,
            format!("{lo:.3}-{hi:.3} (±10 %)"),
            pass_if(converged >= lo && converged <= hi),
        ),
    ]
}

/// Richardson extrapolation to h -> 0 of a quantity measured at h (`fine`) and 2h (`coarse`) whose
/// error goes as h^order.
pub fn richardson(fine: f64, coarse: f64, order: f64) -> f64 {
    fine + (fine - coarse) / (2f64.powf(order) - 1.0)
}

/// A finished run of this scene text in `dir`: its last snapshot reaches `t_end`.
fn finished(dir: &Path, case: &Case, t_end: f64) -> bool {
    let Ok(entries) = scan_series(dir, None) else { return false };
    let Some(last) = entries.last() else { return false };
    last.time >= t_end - 1e-9 * t_end.max(1.0)
        && read_snapshot(&dir.join(&last.file)).is_ok_and(|s| s.scene == case.text)
}

/// Removes an earlier run's snapshots (snap_*.h5, series.xdmf) so that a shorter rerun does not mix
/// with its later snapshots; nothing else in the directory is touched.
fn clear_snapshots(dir: &Path) -> Result<()> {
    let Ok(items) = std::fs::read_dir(dir) else { return Ok(()) };
    for item in items {
        let item = item?;
        let name = item.file_name().to_string_lossy().into_owned();
        if (name.starts_with("snap_") && name.ends_with(".h5")) || name == "series.xdmf" {
            std::fs::remove_file(item.path()).with_context(|| format!("cannot remove {}", item.path().display()))?;
        }
    }
    Ok(())
}

fn within(measured: f64, reference: f64, tolerance: f64) -> Outcome {
    if (measured / reference - 1.0).abs() <= tolerance { Outcome::Pass } else { Outcome::Fail }
}

fn pass_if(ok: bool) -> Outcome {
    if ok { Outcome::Pass } else { Outcome::Fail }
}

/// The checks of one scene (issue 4).
pub fn checks(scene: &'static str, s: &Summary) -> Vec<Check> {
    let check = |quantity: &str, measured: f64, reference: String, tolerance: String, outcome: Outcome| Check {
        scene,
        quantity: quantity.to_string(),
        measured,
        reference,
        tolerance,
        outcome,
    };
    let pct = |t: f64| format!("±{:.0} %", 100.0 * t);
    // The alpha of the Gaussian definition's fluxes: the core without the co-flow of the box's
    // circulation (docs/validation.md), reported beside the integral one.
    let gaussian_alpha =
        || check("alpha (Gaussian core, co-flow left out)", s.alpha_gauss, "-".into(), "-".into(), Outcome::Info);
    // Whether a sway of the flow, not its spreading, widens the mean profile (analyse::meander).
    let sway = |reference: String| {
        [
            check(
                "spreading rate about each snapshot's centre",
                s.spreading_half_centred,
                reference,
                "-".into(),
                Outcome::Info,
            ),
            check("rms sway / b_1/2", s.sway_over_b_half, "-".into(), "-".into(), Outcome::Info),
        ]
    };
    let (eq, em, ew) = theory::exponents(s.dimension, s.kind != FlowKind::Jet);
    let mut c = Vec::new();
    match s.kind {
        FlowKind::Jet => {
            c.push(check(
                "M(z) constant: max abs(M/mean - 1)",
                s.m_deviation,
                "0".into(),
                format!("≤ {FLUX_TOLERANCE}"),
                pass_if(s.m_deviation <= FLUX_TOLERANCE),
            ));
            c.push(check("mean M / M0", s.m_mean / s.m0, "1".into(), "-".into(), Outcome::Info));
            c.push(check(
                "Q(z) grows: exponent of Q",
                s.exponent_q,
                format!("{eq}"),
                "> 0".into(),
                pass_if(s.exponent_q > 0.0),
            ));
            c.push(check(
                "w_c decays: exponent of w_c",
                s.exponent_wc,
                format!("{ew}"),
                "< 0".into(),
                pass_if(s.exponent_wc < 0.0),
            ));
            let (a, b) = PLANAR_JET_SPREADING;
            let (lo, hi) = (a * (1.0 - SPREADING_TOLERANCE), b * (1.0 + SPREADING_TOLERANCE));
            // At a finite spacing the rate carries the discretisation's excess (order 1.56 in dx); the
            // check is on its extrapolation to dx -> 0 (jet_convergence).
            c.push(check(
                "spreading rate d b_1/2/dz (at dx; checked extrapolated, below)",
                s.spreading_half,
                format!("{a}-{b} (planar jet)"),
                format!("{lo:.3}-{hi:.3} (±10 %)"),
                Outcome::Info,
            ));
            c.extend(sway(format!("{a}-{b}")));
            c.push(check(
                "alpha (top-hat)",
                s.alpha,
                format!("{} (the scene's design alpha)", s.alpha_scene),
                pct(DESIGN_ALPHA_TOLERANCE),
                within(s.alpha, s.alpha_scene, DESIGN_ALPHA_TOLERANCE),
            ));
            c.push(check(
                "alpha (top-hat), literature",
                s.alpha,
                format!(
                    "{:.3}-{:.3} (from d b_1/2/dz = {a}-{b}, Gaussian profile)",
                    theory::planar_jet_alpha_from_spreading(a),
                    theory::planar_jet_alpha_from_spreading(b)
                ),
                "-".into(),
                Outcome::Info,
            ));
            c.push(gaussian_alpha());
        }
        FlowKind::Plume => {
            c.push(check(
                "F(z) constant: max abs(F/mean - 1)",
                s.f_deviation,
                "0".into(),
                format!("≤ {FLUX_TOLERANCE}"),
                pass_if(s.f_deviation <= FLUX_TOLERANCE),
            ));
            c.push(check("mean F / F0", s.f_mean / s.f0, "1".into(), "-".into(), Outcome::Info));
            // About the virtual origin: a finite source's plume is a point source's placed at z_v
            // (for the quick plume's pure source 4.6 slot widths below it), whose M ~ (z - z_v)^n.
            c.push(check(
                "M(z) grows as (z - z_v)^n: exponent n",
                s.exponent_m_virtual,
                format!("{em}"),
                format!("±{EXPONENT_TOLERANCE}"),
                pass_if((s.exponent_m_virtual - em).abs() <= EXPONENT_TOLERANCE),
            ));
            c.push(check("virtual origin z_v", s.virtual_origin, "below the source".into(), "-".into(), Outcome::Info));
            c.push(check("exponent of Q about z_v", s.exponent_q_virtual, format!("{eq}"), "-".into(), Outcome::Info));
            c.push(check(
                "exponent of M about the source (z^n)",
                s.exponent_m,
                format!("{em}"),
                "-".into(),
                Outcome::Info,
            ));
            c.push(check("exponent of Q", s.exponent_q, format!("{eq}"), "-".into(), Outcome::Info));
            c.push(check("exponent of w_c", s.exponent_wc, format!("{ew}"), "-".into(), Outcome::Info));
            // Judged on the core's Gaussian fluxes: the literature's alpha is that of a plume in a quiescent
            // ambient, while the integral fluxes of this periodic box also carry the co-flow of its
            // circulation (a box with a sponge under its top fills with eddies), which is not entrainment
            // (docs/validation.md).
            c.push(check(
                "alpha (Gaussian core, top-hat convention)",
                s.alpha_gauss,
                format!("{LINE_PLUME_ALPHA} (line plume, Richardson & Hunt 2022)"),
                pct(LINE_PLUME_ALPHA_TOLERANCE),
                within(s.alpha_gauss, LINE_PLUME_ALPHA, LINE_PLUME_ALPHA_TOLERANCE),
            ));
            c.push(check("alpha (integral fluxes, co-flow included)", s.alpha, "-".into(), "-".into(), Outcome::Info));
            c.push(check("spreading rate d b_1/2/dz", s.spreading_half, "-".into(), "-".into(), Outcome::Info));
            c.extend(sway("-".into()));
        }
        FlowKind::StratifiedPlume => {
            c.push(check(
                "overshoot: z_max - z_n",
                s.z_max - s.z_n,
                "> 0".into(),
                "> 0".into(),
                pass_if(s.z_max > s.z_n),
            ));
            let theory_alpha =
                format!("MTT, alpha = {:.3}, F0 = {:.4}, N = {}", s.alpha_theory, s.f0, s.stratification);
            c.push(check(
                "z_max (highest rise)",
                s.z_max,
                format!("{:.3} ({theory_alpha})", s.z_max_theory),
                pct(HEIGHT_TOLERANCE),
                within(s.z_max, s.z_max_theory, HEIGHT_TOLERANCE),
            ));
            c.push(check(
                "z_top (mean over the window)",
                s.z_top_window,
                format!("{:.3}", s.z_max_theory),
                "-".into(),
                Outcome::Info,
            ));
            c.push(check(
                "z_M (mean momentum flux at 5 % of its peak)",
                s.z_m,
                format!("{:.3}", s.z_max_theory),
                "-".into(),
                Outcome::Info,
            ));
            c.push(check(
                "z_max, MTT from the source's Q0, M0, F0",
                s.z_max_source,
                format!("{:.3} (point source)", s.z_max_theory),
                "-".into(),
                Outcome::Info,
            ));
            c.push(check(
                "z_n (intrusion centroid)",
                s.z_n,
                format!("{:.3} ({theory_alpha})", s.z_n_theory),
                pct(HEIGHT_TOLERANCE),
                within(s.z_n, s.z_n_theory, HEIGHT_TOLERANCE),
            ));
            c.push(check(
                "z_n, MTT from the source's Q0, M0, F0",
                s.z_n_source,
                format!("{:.3} (point source)", s.z_n_theory),
                "-".into(),
                Outcome::Info,
            ));
            let ratio = theory::stratified_zn_ratio(s.dimension);
            c.push(check(
                "z_n / z_max",
                s.z_n / s.z_max,
                format!("{ratio} (MTT)"),
                pct(HEIGHT_TOLERANCE),
                within(s.z_n / s.z_max, ratio, HEIGHT_TOLERANCE),
            ));
            c.push(check(
                "alpha (top-hat, below z_max)",
                s.alpha,
                format!("{LINE_PLUME_ALPHA}"),
                "-".into(),
                Outcome::Info,
            ));
            c.push(check(
                "alpha of the MTT heights (the uniform plume's Gaussian core where validate ran it)",
                s.alpha_theory,
                format!("{LINE_PLUME_ALPHA}"),
                "-".into(),
                Outcome::Info,
            ));
        }
    }
    c.push(check("tracer flux C / Q0", s.c_mean / s.q0, "1 (tracer conserved)".into(), "-".into(), Outcome::Info));
    if s.kind != FlowKind::StratifiedPlume {
        c.push(check(
            "front reaches the fit range's top at t",
            s.front_arrival,
            format!("before the window, t = {}", significant(s.window.0, 4)),
            "-".into(),
            Outcome::Info,
        ));
    }
    c
}

/// The checks of one round (3-D) scene (issue 27).
pub fn round_checks(scene: &'static str, s: &Summary) -> Vec<Check> {
    let check = |quantity: &str, measured: f64, reference: String, tolerance: String, outcome: Outcome| Check {
        scene,
        quantity: quantity.to_string(),
        measured,
        reference,
        tolerance,
        outcome,
    };
    let info = |quantity: &str, measured: f64, reference: String| {
        check(quantity, measured, reference, "-".into(), Outcome::Info)
    };
    let pct = |t: f64| format!("±{:.0} %", 100.0 * t);
    let band = |(a, b): (f64, f64), t: f64| (a * (1.0 - t), b * (1.0 + t));
    let (eq, em, ew) = theory::exponents(3, s.kind != FlowKind::Jet);
    let mut c = Vec::new();
    match s.kind {
        FlowKind::Jet => {
            c.push(check(
                "M(z) constant: max abs(M/mean - 1)",
                s.m_deviation,
                "0".into(),
                format!("≤ {ROUND_FLUX_TOLERANCE}"),
                pass_if(s.m_deviation <= ROUND_FLUX_TOLERANCE),
            ));
            c.push(info("mean M / M0", s.m_mean / s.m0, "1".into()));
            let (a, b) = ROUND_JET_SPREADING_HCG_PL;
            let (lo, hi) = band(ROUND_JET_SPREADING_HCG_PL, SPREADING_TOLERANCE);
            c.push(check(
                "spreading rate d b_1/2/dz",
                s.spreading_half,
                format!("{a} (Hussein et al. 1994), {b} (Panchapakesan & Lumley 1993)"),
                format!("{lo:.4}-{hi:.4} (±10 %)"),
                pass_if(s.spreading_half >= lo && s.spreading_half <= hi),
            ));
            let (a, b) = ROUND_JET_DECAY;
            let (lo, hi) = band(ROUND_JET_DECAY, SPREADING_TOLERANCE);
            c.push(check(
                "centreline decay constant B (w_c/w0 = B d/(z - z0))",
                s.decay_constant,
                format!("{a} (Hussein et al. 1994), {b} (Panchapakesan & Lumley 1993)"),
                format!("{lo:.2}-{hi:.2} (±10 %)"),
                pass_if(s.decay_constant >= lo && s.decay_constant <= hi),
            ));
            c.push(info(
                "the model's spreading rate and B (Schlichting jet of the design alpha)",
                theory::round_jet_model_spreading(s.alpha_scene),
                format!("B = {:.2}", theory::round_jet_model_decay(s.alpha_scene)),
            ));
            c.push(check(
                "alpha (top-hat)",
                s.alpha,
                format!("{} (the scene's design alpha)", s.alpha_scene),
                pct(DESIGN_ALPHA_TOLERANCE),
                within(s.alpha, s.alpha_scene, DESIGN_ALPHA_TOLERANCE),
            ));
            c.push(info("exponent of Q", s.exponent_q, format!("{eq}")));
            c.push(info("exponent of w_c", s.exponent_wc, format!("{ew}")));
            c.push(info("alpha (Gaussian core)", s.alpha_gauss, "-".into()));
        }
        FlowKind::Plume => {
            c.push(check(
                "F(z) constant: max abs(F/mean - 1)",
                s.f_deviation,
                "0".into(),
                format!("≤ {ROUND_FLUX_TOLERANCE}"),
                pass_if(s.f_deviation <= ROUND_FLUX_TOLERANCE),
            ));
            c.push(info("mean F / F0", s.f_mean / s.f0, "1".into()));
            // The Gaussian core's fluxes, as for the line plume: the literature's 0.12 is Fischer et
            // al.'s Gaussian 0.083 in the top-hat convention; the integral fluxes also carry the box's
            // co-flow (docs/validation.md).
            c.push(check(
                "alpha (Gaussian core, top-hat convention)",
                s.alpha_gauss,
                format!("{ROUND_PLUME_ALPHA} (round plume, Fischer et al. 1979)"),
                pct(ROUND_PLUME_ALPHA_TOLERANCE),
                within(s.alpha_gauss, ROUND_PLUME_ALPHA, ROUND_PLUME_ALPHA_TOLERANCE),
            ));
            c.push(info("alpha (integral fluxes, co-flow included)", s.alpha, "-".into()));
            // About the half-width's origin: the top-hat width Q/M^(1/2) of the jet region carries the
            // truncation of the model's tails, and its line's origin with it (docs/validation.md).
            c.push(check(
                "w_c ~ (z - z_h)^n: exponent n, z_h where the fitted b_1/2 is 0",
                s.exponent_wc_half_origin,
                format!("{ew:.4}"),
                format!("±{ROUND_WC_EXPONENT_TOLERANCE}"),
                pass_if((s.exponent_wc_half_origin - ew).abs() <= ROUND_WC_EXPONENT_TOLERANCE),
            ));
            c.push(info("virtual origin of b_1/2, z_h", s.virtual_origin_half, "below the source".into()));
            c.push(info(
                "w_c ~ (z - z_v)^n about the top-hat width's origin z_v",
                s.exponent_wc_virtual,
                format!("{ew:.4}"),
            ));
            c.push(info("virtual origin z_v", s.virtual_origin, "below the source".into()));
            c.push(info("exponent of M about z_v", s.exponent_m_virtual, format!("{em:.4}")));
            c.push(info("exponent of Q about z_v", s.exponent_q_virtual, format!("{eq:.4}")));
            c.push(info("exponent of w_c about the source", s.exponent_wc, format!("{ew:.4}")));
            c.push(info(
                "spreading rate d b_1/2/dz",
                s.spreading_half,
                format!("{:.4} (the model)", s.spreading_half_model),
            ));
            // What the run's own model gives in the Gaussian definition (scene::similarity): the alpha
            // check judges the model against the literature; this line is the model to judge the run by.
            c.push(info(
                "the model's alpha (Gaussian core; similarity solution of the design alpha)",
                s.alpha_gauss_model,
                format!("design alpha {}", s.alpha_scene),
            ));
        }
        FlowKind::StratifiedPlume => {
            // MTT from the source's own Q0, M0, F0 (the theory of this source, which for a pure source
            // far below z_max is the point source's) with the model's alpha (above). MTT's heights are
            // those of the time-averaged plume, z_max where its M reaches zero and z_n where its F
            // changes sign: they are measured so on the run's mean fluxes (z_M, z_F), which settle
            // where the tracer's top and the intrusion's centroid keep rising as the box fills
            // (docs/validation.md, "The stratified round plume in a wide box").
            let theory_alpha = format!("MTT from Q0, M0, F0 with alpha = {:.3}", s.alpha_theory);
            c.push(check("overshoot: z_M - z_F", s.z_m - s.z_f, "> 0".into(), "> 0".into(), pass_if(s.z_m > s.z_f)));
            c.push(check(
                "z_max: z_M (mean momentum flux at 5 % of its peak)",
                s.z_m,
                format!("{:.3} ({theory_alpha})", s.z_max_source),
                pct(ROUND_HEIGHT_TOLERANCE),
                within(s.z_m, s.z_max_source, ROUND_HEIGHT_TOLERANCE),
            ));
            c.push(check(
                "z_n: z_F (mean buoyancy flux changes sign)",
                s.z_f,
                format!("{:.3} ({theory_alpha})", s.z_n_source),
                pct(ROUND_HEIGHT_TOLERANCE),
                within(s.z_f, s.z_n_source, ROUND_HEIGHT_TOLERANCE),
            ));
            let ratio = s.z_n_source / s.z_max_source;
            c.push(check(
                "z_n / z_max: z_F / z_M",
                s.z_f / s.z_m,
                format!("{ratio:.3} (MTT from the source; point source {})", theory::stratified_zn_ratio(3)),
                pct(ROUND_HEIGHT_TOLERANCE),
                within(s.z_f / s.z_m, ratio, ROUND_HEIGHT_TOLERANCE),
            ));
            c.push(info("z_max, point source of F0", s.z_max_theory, format!("alpha = {:.3}", s.alpha_theory)));
            c.push(info("the tracer's highest rise over the run", s.z_max, format!("{:.3}", s.z_max_source)));
            c.push(info("the tracer's top (mean over the window)", s.z_top_window, format!("{:.3}", s.z_max_source)));
            c.push(info("the intrusion's tracer centroid", s.z_n, format!("{:.3}", s.z_n_source)));
            c.push(info("alpha (top-hat, below z_max)", s.alpha, format!("{ROUND_PLUME_ALPHA}")));
            c.push(info(
                "alpha of the MTT heights (the uniform plume's Gaussian core where validate ran it)",
                s.alpha_theory,
                format!("{ROUND_PLUME_ALPHA}"),
            ));
        }
    }
    c.push(info("tracer flux C / Q0", s.c_mean / s.q0, "1 (tracer conserved)".into()));
    if s.kind != FlowKind::StratifiedPlume {
        c.push(info(
            "front reaches the fit range's top at t",
            s.front_arrival,
            format!("before the window, t = {}", significant(s.window.0, 4)),
        ));
    }
    // A jet's or a plume's figures describe its steady state only if the window has one: the 3-D jet
    // settles late (docs/validation.md, "Settling"). The stratified plume's intrusion keeps filling
    // the box, so its drift is shown, not checked.
    let drift = "M drift between the window's halves: max abs(M_2 - M_1) / mean M";
    if s.kind == FlowKind::StratifiedPlume {
        c.push(info(drift, s.m_drift, "0 (steady)".into()));
    } else {
        c.push(check(
            drift,
            s.m_drift,
            "0 (steady)".into(),
            format!("≤ {STEADY_DRIFT} (NaN: under 2 snapshots in a half)"),
            pass_if(s.m_drift <= STEADY_DRIFT),
        ));
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn richardson_removes_the_leading_error_term() {
        // f(h) = L + C h^p is extrapolated exactly. With a term in h^2 besides, the first-order
        // extrapolation leaves -2 h^2 of it: 6 % of the error at h here.
        let (limit, c, p) = (0.119, 0.35, JET_SPREADING_ORDER);
        let f = |h: f64| limit + c * h.powf(p);
        assert!((richardson(f(0.0125), f(0.025), p) - limit).abs() < 1e-15);
        let g = |h: f64| limit + c * h + h * h;
        let (h, err) = (0.01, |v: f64| (v - limit).abs());
        assert!(err(richardson(g(h), g(2.0 * h), 1.0)) < 0.1 * err(g(h)));
    }
}
