//! PNG pictures of the fluid particles at chosen snapshots, coloured by tracer, buoyancy and speed:
//! every particle in 2-D, a slice two spacings thick through the source axis in 3-D.

use super::plots::{FONT_NAME, draw_err, register_font};
use super::profiles::{Frame, Geometry, Sample};
use crate::output::xdmf::SeriesEntry;
use crate::scene::Case;
use anyhow::Result;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The steps to draw: the snapshot nearest each requested time, or the middle and the last snapshot.
pub(crate) fn choose(entries: &[SeriesEntry], times: Option<&[f64]>) -> Vec<u64> {
    if entries.is_empty() {
        return Vec::new();
    }
    let mut steps: Vec<u64> = match times {
        Some(times) => times
            .iter()
            // Clamped to the series first: far beyond it every distance rounds to the same value.
            .map(|&t| t.clamp(entries[0].time, entries[entries.len() - 1].time))
            .filter_map(|t| entries.iter().min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs())))
            .map(|e| e.step)
            .collect(),
        None => vec![entries[entries.len() / 2].step, entries[entries.len() - 1].step],
    };
    steps.dedup();
    steps
}

/// Viridis (matplotlib's default map; these are its anchors at eighths, as plotters lists them),
/// interpolated linearly; `t` in 0..1.
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 8] = [
        (68.0, 1.0, 84.0),
        (70.0, 50.0, 127.0),
        (54.0, 92.0, 141.0),
        (39.0, 127.0, 143.0),
        (31.0, 162.0, 136.0),
        (74.0, 194.0, 110.0),
        (160.0, 219.0, 57.0),
        (254.0, 232.0, 37.0),
    ];
    let x = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * (ANCHORS.len() - 1) as f64;
    let i = (x.floor() as usize).min(ANCHORS.len() - 2);
    let s = x - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + s * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The p-quantile of the values (0..1).
fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The pictures of one snapshot (the fields it has); returns the files written.
pub(crate) fn draw(dir: &Path, g: &Geometry, case: &Case, frame: &Frame) -> Result<Vec<PathBuf>> {
    register_font()?;
    // 3-D: the slice |y| < dx through the axis, seen along y.
    let shown: Vec<&Sample> = frame.samples.iter().filter(|s| g.dimension == 2 || s.y.abs() < g.dx).collect();
    let value = |f: fn(&Sample) -> f64| -> Vec<f64> { shown.iter().map(|s| f(s)).collect() };
    let mut fields: Vec<(&str, Vec<f64>, (f64, f64))> = Vec::new();
    if frame.has_tracer {
        fields.push(("tracer", value(|s| s.c), (0.0, 1.0)));
    }
    if frame.has_buoyancy {
        // The 1st and 99th percentiles: the source's b0 would otherwise saturate the rest.
        let b = value(|s| s.b);
        let range = (quantile(&b, 0.01), quantile(&b, 0.99));
        fields.push(("buoyancy", b, range));
    }
    let speed = value(|s| s.speed);
    let top = quantile(&speed, 0.99);
    fields.push(("speed", speed, (0.0, top)));
    let mut files = Vec::new();
    for (name, values, range) in fields {
        let path = dir.join(format!("picture_{name}_t{:08.3}.png", frame.time));
        picture(&path, g, case, &shown, &values, range, &format!("{name} at t = {:.3}", frame.time))?;
        files.push(path);
    }
    Ok(files)
}

fn picture(
    path: &Path,
    g: &Geometry,
    case: &Case,
    shown: &[&Sample],
    values: &[f64],
    (lo, hi): (f64, f64),
    title: &str,
) -> Result<()> {
    // Drawn beside the file and renamed onto it: a failure never leaves half a picture.
    crate::output::snapshot::write_atomic(path, |tmp| {
        let err = draw_err(path);
        let (hi, lo) = if hi > lo { (hi, lo) } else { (lo + 1e-12_f64.max(lo.abs() * 1e-6), lo) };
        let (x0, x1) = g.span[0];
        let width_m = x1 - x0;
        // About 600 pixels across the domain, the height to scale.
        let scale = 600.0 / width_m;
        let (plot_w, plot_h) = (600u32, (g.height * scale).round().clamp(200.0, 1400.0) as u32);
        let (bar_w, margin) = (150u32, 70u32);
        let root = BitMapBackend::new(tmp, (plot_w + bar_w + margin + 20, plot_h + margin + 60)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (left, right) = root.split_horizontally(plot_w + margin + 20);
        let mut chart = ChartBuilder::on(&left)
            .caption(title, (FONT_NAME, 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(margin)
            .build_cartesian_2d(x0..x1, 0.0..g.height)
            .map_err(|e| err(&e))?;
        let slice = if case.dimension == 3 { " (slice through the axis)" } else { "" };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(format!("x{slice}"))
            .y_desc("height above the source z")
            .label_style((FONT_NAME, 14))
            .axis_desc_style((FONT_NAME, 15))
            .draw()
            .map_err(|e| err(&e))?;
        let radius = ((0.5 * g.dx * scale).round() as i32).max(1);
        chart
            .draw_series(
                shown.iter().zip(values).map(|(s, &v)| {
                    Circle::new((g.centre[0] + s.x, s.z), radius, viridis((v - lo) / (hi - lo)).filled())
                }),
            )
            .map_err(|e| err(&e))?;
        // The colour bar.
        let mut bar = ChartBuilder::on(&right)
            .margin_top(50)
            .margin_bottom(50)
            .margin_left(10)
            .margin_right(10)
            .y_label_area_size(0)
            .right_y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(|e| err(&e))?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style((FONT_NAME, 14))
            .draw()
            .map_err(|e| err(&e))?;
        let steps = 100;
        bar.draw_series((0..steps).map(|i| {
            let (a, b) = (lo + (hi - lo) * i as f64 / steps as f64, lo + (hi - lo) * (i + 1) as f64 / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], viridis((i as f64 + 0.5) / steps as f64).filled())
        }))
        .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
        Ok(())
    })
}
