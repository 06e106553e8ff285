//! The analysis as files: profiles.csv, summary.csv, timeseries.csv and analysis.h5 (all written to a
//! temporary name and renamed, like the snapshots, so a reader never sees half a file).

use super::{FrameStats, Profiles, Radial, Summary};
use crate::output::snapshot::write_atomic;
use anyhow::{Context, Result, anyhow};
use hdf5::types::VarLenUnicode;
use hdf5_metno as hdf5;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Format of analysis.h5 (root attribute `format`).
pub const FORMAT: &str = "plumesph-analysis-1";

/// Columns of profiles.csv and datasets of analysis.h5's `profiles` group.
fn profile_columns(p: &Profiles) -> [(&'static str, &[f64]); 36] {
    [
        ("z", &p.z),
        ("Q", &p.q),
        ("M", &p.m),
        ("F", &p.f),
        ("C", &p.c),
        ("w_c", &p.w_c),
        ("b_half", &p.b_half),
        ("b_top_hat", &p.b_top_hat),
        ("w_top_hat", &p.w_top_hat),
        ("edge", &p.edge),
        ("b_gauss", &p.b_gauss),
        ("Q_gauss", &p.q_gauss),
        ("M_gauss", &p.m_gauss),
        ("b_c", &p.b_c),
        ("c_c", &p.c_c),
        ("M_pressure", &p.m_pressure),
        ("M_mean_flow", &p.m_mean_flow),
        ("lateral_stress", &p.lateral_stress),
        ("ambient_head", &p.ambient_head),
        ("buoyancy_force", &p.buoyancy_force),
        ("pressure_force", &p.pressure_force),
        ("edge_shear", &p.edge_shear),
        ("edge_advection", &p.edge_advection),
        ("viscous_force", &p.viscous_force),
        ("artificial_force", &p.artificial_force),
        ("other_force", &p.other_force),
        ("Q_net", &p.q_net),
        ("M_total", &p.m_total),
        ("budget", &p.budget),
        ("samples", &p.samples),
        ("b_half_centred", &p.b_half_centred),
        ("w_c_centred", &p.w_c_centred),
        ("sway", &p.sway),
        ("Q_mtt", &p.q_mtt),
        ("M_mtt", &p.m_mtt),
        ("F_mtt", &p.f_mtt),
    ]
}

fn series_columns(frames: &[FrameStats]) -> Vec<(&'static str, Vec<f64>)> {
    vec![
        ("time", frames.iter().map(|f| f.time).collect()),
        ("step", frames.iter().map(|f| f.step as f64).collect()),
        ("fluid", frames.iter().map(|f| f.fluid as f64).collect()),
        ("tracer_volume", frames.iter().map(|f| f.tracer_volume).collect()),
        ("top", frames.iter().map(|f| f.top).collect()),
        ("lateral", frames.iter().map(|f| f.lateral).collect()),
    ]
}

pub(crate) fn write_all(
    dir: &Path,
    p: &Profiles,
    radial: &Radial,
    frames: &[FrameStats],
    s: &Summary,
) -> Result<Vec<PathBuf>> {
    let profiles: Vec<(&str, &[f64])> = profile_columns(p).to_vec();
    let radial: Vec<(&str, &[f64])> =
        vec![("z", &radial.z), ("r", &radial.r), ("w", &radial.w), ("w_centred", &radial.w_centred)];
    let series = series_columns(frames);
    let series_ref: Vec<(&str, &[f64])> = series.iter().map(|(n, v)| (*n, v.as_slice())).collect();
    let mut summary = String::from("quantity,value,unit,meaning\n");
    for r in s.rows() {
        writeln!(summary, "{},{},{},\"{}\"", r.name, number(r.value), r.unit, r.meaning)?;
    }
    let files = [
        (dir.join("profiles.csv"), csv(&profiles)),
        (dir.join("radial.csv"), csv(&radial)),
        (dir.join("timeseries.csv"), csv(&series_ref)),
        (dir.join("summary.csv"), summary),
    ];
    let mut written = Vec::new();
    for (path, text) in files {
        write_atomic(&path, |tmp| Ok(std::fs::write(tmp, &text)?))
            .with_context(|| format!("cannot write {}", path.display()))?;
        written.push(path);
    }
    let h5 = dir.join("analysis.h5");
    write_atomic(&h5, |tmp| write_h5(tmp, &profiles, &radial, &series_ref, s))
        .with_context(|| format!("cannot write {}", h5.display()))?;
    written.push(h5);
    Ok(written)
}

/// A CSV number: full precision, empty for NaN (most readers take an empty field as missing).
fn number(v: f64) -> String {
    if v.is_finite() { format!("{v:e}") } else { String::new() }
}

fn csv(columns: &[(&str, &[f64])]) -> String {
    let mut text = columns.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(",");
    text.push('\n');
    let rows = columns.first().map_or(0, |(_, v)| v.len());
    for i in 0..rows {
        let row: Vec<String> = columns.iter().map(|(_, v)| number(v[i])).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    text
}

fn vlen(s: &str) -> Result<VarLenUnicode> {
    s.parse::<VarLenUnicode>().map_err(|_| anyhow!("a string attribute cannot hold a NUL character"))
}

/// analysis.h5: root attributes for the summary (f64; NaN where not measured), `format`, `kind` and
/// the scene text; groups `profiles`, `radial` and `timeseries` with one 1-D f64 dataset per column.
fn write_h5(
    path: &Path,
    profiles: &[(&str, &[f64])],
    radial: &[(&str, &[f64])],
    series: &[(&str, &[f64])],
    s: &Summary,
) -> Result<()> {
    let file = hdf5::File::create(path)?;
    file.new_attr::<VarLenUnicode>().create("format")?.write_scalar(&vlen(FORMAT)?)?;
    file.new_attr::<VarLenUnicode>().create("kind")?.write_scalar(&vlen(s.kind.name())?)?;
    file.new_attr::<VarLenUnicode>().create("scene")?.write_scalar(&vlen(&s.case.text)?)?;
    file.new_attr::<u64>().create("dimension")?.write_scalar(&(s.dimension as u64))?;
    for r in s.rows() {
        file.new_attr::<f64>().create(r.name)?.write_scalar(&r.value)?;
    }
    for (group, columns) in [("profiles", profiles), ("radial", radial), ("timeseries", series)] {
        let g = file.create_group(group)?;
        for (name, v) in columns {
            g.new_dataset::<f64>().shape(v.len()).create(*name)?.write_raw(v)?;
        }
    }
    file.close()?;
    Ok(())
}
