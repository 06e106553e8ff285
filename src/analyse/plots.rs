//! PNG plots of the profiles against height, each with the similarity theory beside the measurement,
//! and of the time series (top and lateral extent of the marked fluid).

use super::{FlowKind, FrameStats, Profiles, Radial, Summary, theory};
use anyhow::{Result, anyhow, bail};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The embedded font (DejaVu Sans, assets/DejaVuSans.LICENSE): plotters' ab_glyph backend draws text
/// only with fonts registered at run time, and a font file on the machine cannot be relied on.
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
pub(crate) const FONT_NAME: &str = "sans-serif";

/// Registers the embedded font once per process.
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| plotters::style::register_font(FONT_NAME, FontStyle::Normal, FONT).is_ok());
    if !ok {
        bail!("the embedded font assets/DejaVuSans.ttf could not be loaded");
    }
    Ok(())
}

pub(crate) fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> anyhow::Error + '_ {
    move |e| anyhow!("cannot draw {}: {e}", path.display())
}

#[derive(Clone, Copy)]
enum Style {
    /// Solid line with markers.
    Measured,
    /// Dashed line.
    Theory,
}

struct Curve {
    label: String,
    points: Vec<(f64, f64)>,
    style: Style,
    colour: RGBColor,
}

const COLOURS: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];

fn measured(label: &str, z: &[f64], v: &[f64], colour: usize) -> Curve {
    let points = z.iter().zip(v).filter(|(_, v)| v.is_finite()).map(|(&z, &v)| (z, v)).collect();
    Curve { label: label.to_string(), points, style: Style::Measured, colour: COLOURS[colour] }
}

fn theory_curve(label: String, z: &[f64], f: impl Fn(f64) -> f64, colour: usize) -> Curve {
    let points = z.iter().filter(|&&z| z > 0.0).map(|&z| (z, f(z))).filter(|(_, v)| v.is_finite()).collect();
    Curve { label, points, style: Style::Theory, colour: COLOURS[colour] }
}

/// One profile plot per quantity: Q, M, F (buoyant flows), w_c and the widths.
pub(crate) fn profile_plots(dir: &Path, p: &Profiles, s: &Summary) -> Result<Vec<PathBuf>> {
    register_font()?;
    let d = s.dimension;
    let buoyant = s.kind != FlowKind::Jet;
    // Theory with the measured alpha and with the scene's design alpha; z from the source (virtual
    // origin at the source).
    let alphas: Vec<(String, f64)> = [("measured", s.alpha), ("scene", s.alpha_scene)]
        .into_iter()
        .filter(|(_, a)| a.is_finite() && *a > 0.0)
        .map(|(n, a)| (format!("alpha = {a:.3} ({n})"), a))
        .collect();
    let z = &p.z;
    let (m0, f0) = (s.m0, s.f0);
    let what = if buoyant { "MTT plume" } else { "MTT jet" };
    let strat = s.kind == FlowKind::StratifiedPlume;
    // In a stratified ambient the uniform-ambient laws hold near the source only; the integrated MTT
    // equations with N give the whole rise.
    let strat_profile = |a: f64| theory::stratified_profile(d, a, f0, s.stratification, z);
    let units = if d == 2 { "(planar, per unit length)" } else { "(round, no pi)" };
    let mut files = Vec::new();

    let mut q = vec![measured("Q measured", z, &p.q, 0)];
    let flow_force: Vec<f64> = p.m.iter().zip(&p.m_pressure).map(|(m, pe)| m + pe).collect();
    let mut m = vec![measured("M measured", z, &p.m, 0), measured("flow force M + pressure excess", z, &flow_force, 3)];
    let mut w = vec![measured("w_c measured", z, &p.w_c, 0), measured("top-hat M/Q measured", z, &p.w_top_hat, 2)];
    let mut b = vec![
        measured("b_1/2 measured", z, &p.b_half, 0),
        measured("top-hat b measured", z, &p.b_top_hat, 2),
        measured("b_1/2 about each snapshot's centre", z, &p.b_half_centred, 3),
        measured("sway (rms centre offset)", z, &p.sway, 1),
    ];
    for (i, (label, a)) in alphas.iter().enumerate() {
        let a = *a;
        let c = 1 + 2 * i;
        if strat {
            let prof = strat_profile(a);
            let col = |k: usize| -> Vec<(f64, f64)> { prof.iter().map(|r| (r[0], r[k])).collect() };
            q.push(Curve {
                label: format!("MTT stratified, {label}"),
                points: col(1),
                style: Style::Theory,
                colour: COLOURS[c],
            });
            m.push(Curve {
                label: format!("MTT stratified, {label}"),
                points: col(2),
                style: Style::Theory,
                colour: COLOURS[c],
            });
        } else if buoyant {
            q.push(theory_curve(format!("{what}, {label}"), z, |z| theory::plume_q(d, a, f0, z), c));
            m.push(theory_curve(format!("{what}, {label}"), z, |z| theory::plume_m(d, a, f0, z), c));
            w.push(theory_curve(
                format!("{what} top-hat w, {label}"),
                z,
                |z| theory::plume_m(d, a, f0, z) / theory::plume_q(d, a, f0, z),
                c,
            ));
            b.push(theory_curve(format!("{what} top-hat b, {label}"), z, |z| theory::plume_b(d, a, z), c));
        } else {
            q.push(theory_curve(format!("{what}, {label}"), z, |z| theory::jet_q(d, a, m0, z), c));
            w.push(theory_curve(format!("{what} top-hat w, {label}"), z, |z| m0 / theory::jet_q(d, a, m0, z), c));
            b.push(theory_curve(format!("{what} top-hat b, {label}"), z, |z| theory::jet_b(d, a, z), c));
        }
    }
    if !buoyant {
        m.push(theory_curve("M0 = A w0^2 (jet: constant)".into(), z, |_| m0, 1));
    }
    // MTT from the source's own fluxes with the scene's alpha (profiles.csv's Q_mtt, M_mtt): the
    // model's theory at every height, the near field of a finite source included.
    if p.q_mtt.len() == z.len() && s.alpha_scene > 0.0 {
        let label = format!("MTT from the source's Q0, M0, F0, alpha = {:.3} (scene)", s.alpha_scene);
        q.push(Curve { style: Style::Theory, ..measured(&label, z, &p.q_mtt, 2) });
        m.push(Curve { style: Style::Theory, ..measured(&label, z, &p.m_mtt, 2) });
    }
    let plots = [
        ("profile_Q.png", format!("volume flux Q {units}"), "Q", q),
        ("profile_M.png", format!("momentum flux M {units}"), "M", m),
        ("profile_wc.png", "centreline and top-hat velocity".to_string(), "w", w),
        ("profile_b.png", "half-width and top-hat width".to_string(), "b", b),
    ];
    for (name, title, y, curves) in plots {
        let path = dir.join(name);
        line_plot(&path, SeriesLabelPosition::UpperLeft, &title, "height above the source z", y, &curves, s.fit_range)?;
        files.push(path);
    }
    // Where the momentum goes: the full-width momentum flux, the pressure head relative to its value
    // in the top band, and their sum (constant in a steady jet in a periodic box; a buoyant flow adds
    // the integral of b).
    if let Some(top) = p.budget.iter().zip(&p.m_total).rev().find(|(b, _)| b.is_finite()).map(|(b, m)| b - m) {
        // The SPH pressure alternates from band to band (particle layers two bands apart): a running
        // mean over 5 bands shows the trend.
        let head: Vec<f64> =
            running_mean(&p.budget.iter().zip(&p.m_total).map(|(b, m)| b - m - top).collect::<Vec<_>>());
        let sum: Vec<f64> = running_mean(&p.budget.iter().map(|b| b - top).collect::<Vec<_>>());
        let curves = [
            measured("M_total: integral of w^2 dA, full width", z, &p.m_total, 0),
            measured("pressure head integral of (p/rho + g z) dA - top value (5-band mean)", z, &head, 1),
            measured("sum: vertical momentum budget (5-band mean)", z, &sum, 2),
        ];
        let path = dir.join("profile_budget.png");
        let title = format!("vertical momentum budget {units}");
        line_plot(
            &path,
            SeriesLabelPosition::UpperLeft,
            &title,
            "height above the source z",
            "momentum flux",
            &curves,
            s.fit_range,
        )?;
        files.push(path);
    }
    if buoyant {
        let mut f = vec![measured("F measured", z, &p.f, 0)];
        if strat {
            for (i, (label, a)) in alphas.iter().enumerate() {
                let prof = strat_profile(*a);
                let points = prof.iter().map(|r| (r[0], r[3])).collect();
                let label = format!("MTT stratified, {label}");
                f.push(Curve { label, points, style: Style::Theory, colour: COLOURS[1 + 2 * i] });
            }
        } else {
            f.push(theory_curve("F0 = A w0 b0 (plume: constant)".into(), z, |_| f0, 1));
        }
        let path = dir.join("profile_F.png");
        line_plot(
            &path,
            SeriesLabelPosition::UpperLeft,
            &format!("buoyancy flux F {units}"),
            "height above the source z",
            "F",
            &f,
            s.fit_range,
        )?;
        files.push(path);
    }
    Ok(files)
}

/// Self-similarity: w/w_c against r/b_1/2 at four heights spread over the fit range, with a Gaussian
/// and the constant-eddy-viscosity similarity profile of the same half-width (planar: sech^2,
/// Goertler; round: (1 + (2^(1/2) - 1) eta^2)^-2, Schlichting). Profiles of a self-similar flow fall
/// on one curve; a return flow around the jet shows as negative w beyond it.
pub(crate) fn similarity_plot(dir: &Path, p: &Profiles, radial: &Radial, s: &Summary) -> Result<Vec<PathBuf>> {
    let (z0, z1) = s.fit_range;
    let bands: Vec<usize> =
        (0..p.z.len()).filter(|&j| p.z[j] >= z0 && p.z[j] <= z1 && p.b_half[j] > 0.0 && p.w_c[j] > 0.0).collect();
    if bands.len() < 2 || radial.per_band == 0 {
        return Ok(Vec::new());
    }
    register_font()?;
    let mut curves = Vec::new();
    for i in 0..4 {
        let j = bands[(i * (bands.len() - 1)) / 3];
        if curves.iter().any(|c: &Curve| c.label.ends_with(&format!("z = {:.3}", p.z[j]))) {
            continue;
        }
        let rows = j * radial.per_band..(j + 1) * radial.per_band;
        let points: Vec<(f64, f64)> = rows
            .map(|k| (radial.r[k] / p.b_half[j], radial.w[k] / p.w_c[j]))
            .filter(|(x, y)| *x <= 4.0 && y.is_finite())
            .collect();
        let label = format!("measured, z = {:.3}", p.z[j]);
        curves.push(Curve { label, points, style: Style::Measured, colour: COLOURS[i] });
    }
    let eta: Vec<f64> = (0..=80).map(|i| 0.05 * i as f64).collect();
    let black = RGBColor(0, 0, 0);
    let grey = RGBColor(120, 120, 120);
    let gauss = |x: f64| (-std::f64::consts::LN_2 * x * x).exp();
    curves.push(Curve {
        label: "Gaussian exp(-ln 2 eta^2)".into(),
        points: eta.iter().map(|&x| (x, gauss(x))).collect(),
        style: Style::Theory,
        colour: black,
    });
    let (label, eddy): (&str, Box<dyn Fn(f64) -> f64>) = if s.dimension == 2 {
        ("sech^2 (0.881 eta): constant eddy viscosity", Box::new(|x: f64| (0.881_373_587 * x).cosh().powi(-2)))
    } else {
        (
            "(1 + 0.414 eta^2)^-2: constant eddy viscosity",
            Box::new(|x: f64| (1.0 + (std::f64::consts::SQRT_2 - 1.0) * x * x).powi(-2)),
        )
    };
    curves.push(Curve {
        label: label.into(),
        points: eta.iter().map(|&x| (x, eddy(x))).collect(),
        style: Style::Theory,
        colour: grey,
    });
    let path = dir.join("profile_similarity.png");
    line_plot(
        &path,
        SeriesLabelPosition::UpperRight,
        "self-similarity of the mean profile",
        "eta = r / b_1/2",
        "w / w_c",
        &curves,
        (1.0, f64::NAN),
    )?;
    Ok(vec![path])
}

/// Centred running mean over 5 points (fewer at the ends); NaN where a NaN is in the window.
fn running_mean(v: &[f64]) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let w = &v[i.saturating_sub(2)..(i + 3).min(v.len())];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

/// The top and the lateral extent of the marked fluid against time (with MTT's z_max and z_n in a
/// stratified scene). Nothing without a tracer.
pub(crate) fn timeseries_plot(dir: &Path, frames: &[FrameStats], s: &Summary) -> Result<Vec<PathBuf>> {
    let t: Vec<f64> = frames.iter().map(|f| f.time).collect();
    let top: Vec<f64> = frames.iter().map(|f| f.top).collect();
    if top.iter().all(|v| !v.is_finite()) {
        return Ok(Vec::new());
    }
    register_font()?;
    let lateral: Vec<f64> = frames.iter().map(|f| f.lateral).collect();
    let mut curves = vec![
        measured("top of the marked fluid (height)", &t, &top, 0),
        measured("lateral extent of the marked fluid", &t, &lateral, 2),
    ];
    if s.kind == FlowKind::StratifiedPlume {
        let (zm, zn) = (s.z_max_theory, s.z_n_theory);
        curves.push(theory_curve(format!("MTT z_max = {zm:.3}"), &t, |_| zm, 1));
        curves.push(theory_curve(format!("MTT z_n = {zn:.3}"), &t, |_| zn, 3));
        curves.push(theory_curve(format!("measured z_n = {:.3}", s.z_n), &t, |_| s.z_n, 0));
    }
    let path = dir.join("timeseries.png");
    line_plot(
        &path,
        SeriesLabelPosition::UpperLeft,
        "marked fluid (tracer > 0.05)",
        "time t",
        "distance",
        &curves,
        s.window,
    )?;
    Ok(vec![path])
}

fn line_plot(
    path: &Path,
    legend: SeriesLabelPosition,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
    marks: (f64, f64),
) -> Result<()> {
    // Drawn beside the file and renamed onto it: a failure never leaves half a picture.
    crate::output::snapshot::write_atomic(path, |tmp| {
        let err = draw_err(path);
        let all = || curves.iter().flat_map(|c| c.points.iter());
        let x1 = all().map(|p| p.0).fold(0.0, f64::max);
        let (lo, hi) = all().fold((0.0f64, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let (x1, hi) = (if x1 > 0.0 { x1 * 1.02 } else { 1.0 }, if hi > lo { hi + 0.08 * (hi - lo) } else { lo + 1.0 });
        let root = BitMapBackend::new(tmp, (900, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT_NAME, 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x1, lo..hi)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT_NAME, 15))
            .axis_desc_style((FONT_NAME, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err(&e))?;
        // The fit range (or averaging window), as two grey verticals.
        let grey = RGBColor(150, 150, 150);
        for x in [marks.0, marks.1].into_iter().filter(|x| x.is_finite() && *x > 0.0 && *x < x1) {
            chart.draw_series(LineSeries::new([(x, lo), (x, hi)], grey.stroke_width(1))).map_err(|e| err(&e))?;
        }
        for c in curves.iter().filter(|c| !c.points.is_empty()) {
            let colour = c.colour;
            let style = colour.stroke_width(2);
            let anno = match c.style {
                Style::Measured => {
                    chart
                        .draw_series(c.points.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                        .map_err(|e| err(&e))?;
                    chart.draw_series(LineSeries::new(c.points.clone(), style)).map_err(|e| err(&e))?
                }
                Style::Theory => {
                    chart.draw_series(DashedLineSeries::new(c.points.clone(), 10, 6, style)).map_err(|e| err(&e))?
                }
            };
            anno.label(c.label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
        chart
            .configure_series_labels()
            .position(legend)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT_NAME, 15))
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
        Ok(())
    })
}
