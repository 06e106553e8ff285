//! The XDMF 3 sidecar that lets ParaView open the snapshot series as one time-varying point cloud.
//! The XML only points into the HDF5 files; it is rewritten whole (via a temporary file) after each snapshot.

use super::Snapshot;
use super::snapshot::{part_name, part_of, read_snapshot_layout, write_atomic};
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::Path;

/// One snapshot of the series, as the XDMF file needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesEntry {
    /// File name relative to the XDMF file's directory.
    pub file: String,
    pub time: f64,
    pub step: u64,
    pub count: usize,
    pub dimension: usize,
    /// (name, components) of every field, `position` included.
    pub fields: Vec<(String, usize)>,
    /// The particle count of each rank's part of a snapshot written over several ranks, in rank
    /// order (the XDMF step is then a spatial collection of the parts); empty for a whole file.
    pub parts: Vec<usize>,
}

pub fn entry_for(file_name: &str, s: &Snapshot) -> SeriesEntry {
    SeriesEntry {
        file: file_name.to_string(),
        time: s.time,
        step: s.step,
        count: s.len(),
        dimension: s.dimension,
        fields: s.fields.iter().map(|f| (f.name.clone(), f.components)).collect(),
        parts: Vec::new(),
    }
}

/// Writes a temporal collection of the entries, in the order given.
pub fn write_xdmf(path: &Path, entries: &[SeriesEntry]) -> Result<()> {
    let text = xdmf_text(entries).with_context(|| format!("cannot write {}", path.display()))?;
    write_atomic(path, |tmp| Ok(std::fs::write(tmp, &text)?))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The snapshots `snap_*.h5` in `dir` (temporary files are skipped), sorted by step, up to `max_step`.
/// A file that cannot be read is left out with a warning, so one bad file does not stop a run.
pub fn scan_series(dir: &Path, max_step: Option<u64>) -> Result<Vec<SeriesEntry>> {
    let mut entries = Vec::new();
    for item in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let item = item.with_context(|| format!("cannot list {}", dir.display()))?;
        let name = item.file_name().to_string_lossy().into_owned();
        // A rank's part of a snapshot is read through its snapshot (the manifest).
        if !(name.starts_with("snap_") && name.ends_with(".h5")) || part_of(&name).is_some() {
            continue;
        }
        match read_snapshot_layout(&item.path()) {
            Ok((h, fields)) => {
                if max_step.is_none_or(|m| h.step <= m) {
                    let (time, step, count, dimension, parts) = (h.time, h.step, h.count, h.dimension, h.parts);
                    entries.push(SeriesEntry { file: name, time, step, count, dimension, fields, parts });
                }
            }
            Err(e) => eprintln!("warning: leaving {name} out of the series: {e:#}"),
        }
    }
    entries.sort_by(|a, b| a.step.cmp(&b.step).then_with(|| a.file.cmp(&b.file)));
    Ok(entries)
}

fn xdmf_text(entries: &[SeriesEntry]) -> Result<String> {
    let mut x = String::new();
    x.push_str(
        "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n  <Domain>\n",
    );
    x.push_str("    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for e in entries {
        if !matches!(e.dimension, 2 | 3) {
            bail!("{}: XDMF geometry needs 2 or 3 dimensions, not {}", e.file, e.dimension);
        }
        if !e.fields.iter().any(|(n, c)| n == "position" && *c == e.dimension) {
            bail!("{}: no {}-component `position` field", e.file, e.dimension);
        }
        if e.parts.is_empty() {
            writeln!(x, "      <Grid Name=\"step {}\" GridType=\"Uniform\">", e.step)?;
            writeln!(x, "        <Time Value=\"{:?}\"/>", e.time)?;
            grid(&mut x, "", e, &e.file, e.count)?;
        } else {
            // A snapshot written in parts: a spatial collection of them (those without particles
            // left out), each read from its own file.
            writeln!(x, "      <Grid Name=\"step {}\" GridType=\"Collection\" CollectionType=\"Spatial\">", e.step)?;
            writeln!(x, "        <Time Value=\"{:?}\"/>", e.time)?;
            for (rank, &n) in e.parts.iter().enumerate().filter(|(_, n)| **n > 0) {
                writeln!(x, "        <Grid Name=\"step {} rank {rank}\" GridType=\"Uniform\">", e.step)?;
                grid(&mut x, "  ", e, &part_name(&e.file, rank), n)?;
                x.push_str("        </Grid>\n");
            }
        }
        x.push_str("      </Grid>\n");
    }
    x.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    Ok(x)
}

/// The topology, geometry and attributes of `n` particles in the snapshot file `file`.
fn grid(x: &mut String, indent: &str, e: &SeriesEntry, file: &str, n: usize) -> Result<()> {
    let geometry = if e.dimension == 2 { "XY" } else { "XYZ" };
    let file = escape(file);
    // DataItem whose text points into the snapshot: `file:/dataset`.
    let item = |dataset: &str, dims: String, ty: &str, precision: usize| {
        format!(
            "<DataItem Format=\"HDF\" Dimensions=\"{dims}\" NumberType=\"{ty}\" Precision=\"{precision}\">{file}:/{}</DataItem>",
            escape(dataset)
        )
    };
    let dims = |c: usize| if c == 1 { n.to_string() } else { format!("{n} {c}") };
    writeln!(
        x,
        "{indent}        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>"
    )?;
    writeln!(
        x,
        "{indent}        <Geometry GeometryType=\"{geometry}\">\n{indent}          {}\n{indent}        </Geometry>",
        item("position", dims(e.dimension), "Float", 8)
    )?;
    let mut attribute = |name: &str, kind: &str, data: String| {
        writeln!(
            x,
            "{indent}        <Attribute Name=\"{}\" AttributeType=\"{kind}\" Center=\"Node\">\n{indent}          {data}\n{indent}        </Attribute>",
            escape(name)
        )
    };
    for (name, c) in e.fields.iter().filter(|(name, _)| name != "position") {
        // ParaView's Xdmf3 reader takes any component count (2-D vectors load as 2-component arrays).
        let kind = match c {
            1 => "Scalar",
            2 | 3 => "Vector",
            6 => "Tensor6",
            9 => "Tensor",
            _ => "Matrix",
        };
        attribute(name, kind, item(name, dims(*c), "Float", 8))?;
    }
    attribute("kind", "Scalar", item("kind", dims(1), "UChar", 1))?;
    attribute("id", "Scalar", item("id", dims(1), "UInt", 8))?;
    Ok(())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}
