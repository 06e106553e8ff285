//! One snapshot per HDF5 file: scalar attributes at the root (time, step, dimension, particle_count,
//! format, scene) and one f64 dataset per field, plus `kind` (u8) and `id` (u64).
//!
//! Files are written under a temporary name and renamed, so `path` only ever holds a complete file.
//! Reading checks everything it relies on and answers a bad file with an error naming it, never a panic.

use super::{Field, Snapshot};
use anyhow::{Context, Result, anyhow, bail, ensure};
use hdf5::types::{TypeDescriptor, VarLenUnicode};
use hdf5_metno as hdf5;
use std::path::Path;

/// Value of the `format` attribute; bump it when the layout changes incompatibly.
pub const FORMAT: &str = "plumesph-snapshot-1";

/// Fields read back first, in this order; any others follow alphabetically.
const FIELD_ORDER: [&str; 11] = [
    "position",
    "velocity",
    "density",
    "pressure",
    "mass",
    "acceleration",
    "density_rate",
    "buoyancy",
    "buoyancy_rate",
    "tracer",
    "tracer_rate",
];

/// Run counters kept as u64 root attributes when present: particles injected and removed since t = 0,
/// and the id the next injected particle gets (so that a restart continues the numbering).
pub const COUNTERS: [&str; 3] = ["injected", "removed", "next_id"];

/// Writes `s` to `path` atomically (temporary file in the same directory, then rename).
pub fn write_snapshot(path: &Path, s: &Snapshot) -> Result<()> {
    check(s).with_context(|| format!("cannot write snapshot {}", path.display()))?;
    write_atomic(path, |tmp| write_h5(tmp, s)).with_context(|| format!("cannot write snapshot {}", path.display()))
}

/// Reads a snapshot written by [`write_snapshot`], every field in the file, in the canonical order.
pub fn read_snapshot(path: &Path) -> Result<Snapshot> {
    read(path).with_context(|| format!("cannot read snapshot {}", path.display()))
}

/// Reads only the attributes: (time, step, dimension, particle count).
pub fn read_snapshot_header(path: &Path) -> Result<(f64, u64, usize, usize)> {
    let h = open(path).and_then(|f| header(&f));
    h.map(|h| (h.time, h.step, h.dimension, h.count))
        .with_context(|| format!("cannot read the snapshot header of {}", path.display()))
}

/// The scene that made a snapshot: its file name (empty when the snapshot predates it) and its text.
pub fn read_snapshot_scene(path: &Path) -> Result<(String, String)> {
    let scene = open(path).and_then(|f| {
        header(&f)?;
        Ok((scene_file(&f)?, string_attr(&f, "scene")?))
    });
    scene.with_context(|| format!("cannot read the scene of snapshot {}", path.display()))
}

fn scene_file(file: &hdf5::File) -> Result<String> {
    if file.attr("scene_file").is_ok() { string_attr(file, "scene_file") } else { Ok(String::new()) }
}

/// Header and (name, components) of every field, without reading particle data (for the XDMF series).
pub(crate) fn read_snapshot_layout(path: &Path) -> Result<(Header, Vec<(String, usize)>)> {
    let layout = open(path).and_then(|file| {
        let h = header(&file)?;
        let (fields, _, _) = datasets(path, &file, &h)?;
        Ok((h, fields.iter().map(|(name, ds)| (name.clone(), components(ds))).collect()))
    });
    layout.with_context(|| format!("cannot read snapshot {}", path.display()))
}

/// Runs `write` on a temporary path beside `path`, syncs it and renames it onto `path`; on failure the
/// temporary file is removed and `path` is left as it was.
pub(crate) fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = path.file_name().ok_or_else(|| anyhow!("{} is not a file name", path.display()))?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    // ".name.tmp.ext": hidden, and with the extension last, which writers that choose the format by
    // the extension need (plotters' PNGs).
    let tmp = dir.join(match (path.file_stem(), path.extension()) {
        (Some(stem), Some(ext)) => format!(".{}.tmp.{}", stem.to_string_lossy(), ext.to_string_lossy()),
        _ => format!(".{}.tmp", name.to_string_lossy()),
    });
    let result = write(&tmp).and_then(|()| {
        // Data on disk before the rename: otherwise a crash could leave a renamed but empty file.
        std::fs::File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))?;
        // Persist the rename itself; best effort, as some file systems refuse to sync a directory.
        let _ = std::fs::File::open(dir).and_then(|d| d.sync_all());
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Refuses a snapshot the reader could not read back (or HDF5 could not name).
fn check(s: &Snapshot) -> Result<()> {
    let n = s.len();
    ensure!(s.kind.len() == n, "{} kinds for {n} particles", s.kind.len());
    let pos = s.field("position").ok_or_else(|| anyhow!("no `position` field"))?;
    ensure!(pos.components == s.dimension, "`position` has {} components in {}-D", pos.components, s.dimension);
    for (i, f) in s.fields.iter().enumerate() {
        ensure!(
            !f.name.is_empty() && !f.name.contains('/') && f.name != "." && f.name != "kind" && f.name != "id",
            "`{}` cannot name a field",
            f.name
        );
        ensure!(s.fields[..i].iter().all(|g| g.name != f.name), "field `{}` appears twice", f.name);
        ensure!(f.components > 0, "field `{}` has no components", f.name);
        ensure!(
            f.data.len() == n * f.components,
            "field `{}` has {} values, not {n} particles x {}",
            f.name,
            f.data.len(),
            f.components
        );
    }
    Ok(())
}

fn write_h5(path: &Path, s: &Snapshot) -> Result<()> {
    let file = hdf5::File::create(path)?;
    file.new_attr::<f64>().create("time")?.write_scalar(&s.time)?;
    file.new_attr::<u64>().create("step")?.write_scalar(&s.step)?;
    file.new_attr::<u64>().create("dimension")?.write_scalar(&(s.dimension as u64))?;
    file.new_attr::<u64>().create("particle_count")?.write_scalar(&(s.len() as u64))?;
    file.new_attr::<VarLenUnicode>().create("format")?.write_scalar(&vlen(FORMAT)?)?;
    file.new_attr::<VarLenUnicode>().create("scene")?.write_scalar(&vlen(&s.scene)?)?;
    if !s.scene_file.is_empty() {
        file.new_attr::<VarLenUnicode>().create("scene_file")?.write_scalar(&vlen(&s.scene_file)?)?;
    }
    for (name, value) in &s.counters {
        file.new_attr::<u64>().create(name.as_str())?.write_scalar(value)?;
    }
    let n = s.len();
    for f in &s.fields {
        let ds = if f.components == 1 {
            file.new_dataset::<f64>().shape(n).create(f.name.as_str())?
        } else {
            file.new_dataset::<f64>().shape((n, f.components)).create(f.name.as_str())?
        };
        ds.write_raw(f.data.as_slice())?;
    }
    file.new_dataset::<u8>().shape(n).create("kind")?.write_raw(s.kind.as_slice())?;
    file.new_dataset::<u64>().shape(n).create("id")?.write_raw(s.id.as_slice())?;
    if !s.cell_starts.is_empty() {
        let restart = file.create_group(RESTART_GROUP)?;
        restart
            .new_dataset::<u32>()
            .shape(s.cell_starts.len())
            .create("cell_starts")?
            .write_raw(s.cell_starts.as_slice())?;
    }
    // Closing explicitly surfaces errors that dropping would swallow.
    file.close()?;
    Ok(())
}

fn vlen(s: &str) -> Result<VarLenUnicode> {
    s.parse::<VarLenUnicode>().map_err(|_| anyhow!("a string attribute cannot hold a NUL character"))
}

/// The root attributes that describe a snapshot.
pub(crate) struct Header {
    pub time: f64,
    pub step: u64,
    pub dimension: usize,
    pub count: usize,
}

fn open(path: &Path) -> Result<hdf5::File> {
    let meta = std::fs::metadata(path).map_err(|e| anyhow!("{e}"))?;
    ensure!(meta.is_file(), "not a regular file");
    hdf5::File::open(path).map_err(|e| anyhow!("not an HDF5 file, or a truncated or corrupt one ({e})"))
}

fn attr<T: hdf5::H5Type>(file: &hdf5::File, name: &str) -> Result<T> {
    let a = file.attr(name).map_err(|_| anyhow!("missing attribute `{name}`"))?;
    a.read_scalar::<T>().map_err(|e| anyhow!("attribute `{name}` has the wrong type or shape ({e})"))
}

/// A string attribute. The bytes are checked here: `VarLenUnicode::as_str` assumes valid UTF-8.
fn string_attr(file: &hdf5::File, name: &str) -> Result<String> {
    let v: VarLenUnicode = attr(file, name)?;
    String::from_utf8(v.as_bytes().to_vec()).map_err(|_| anyhow!("attribute `{name}` is not valid UTF-8"))
}

fn header(file: &hdf5::File) -> Result<Header> {
    let format = string_attr(file, "format")?;
    ensure!(format == FORMAT, "its format is {format:?}, not {FORMAT:?}: not a plumesph snapshot of this version");
    let dimension = attr::<u64>(file, "dimension")?;
    ensure!((1..=3).contains(&dimension), "dimension {dimension} is not 1, 2 or 3");
    let count = attr::<u64>(file, "particle_count")?;
    let time: f64 = attr(file, "time")?;
    ensure!(time.is_finite() && time >= 0.0, "its `time` attribute is {time}, not a time >= 0");
    Ok(Header {
        time,
        step: attr(file, "step")?,
        dimension: dimension as usize,
        count: usize::try_from(count).map_err(|_| anyhow!("particle_count {count} is too large"))?,
    })
}

fn components(ds: &hdf5::Dataset) -> usize {
    ds.shape().get(1).copied().unwrap_or(1)
}

type Datasets = (Vec<(String, hdf5::Dataset)>, hdf5::Dataset, hdf5::Dataset);

/// The field datasets in canonical order, then `kind` and `id`, with shapes and types checked against
/// the header so that reading them can neither fail halfway nor allocate more than the file holds.
fn datasets(path: &Path, file: &hdf5::File, h: &Header) -> Result<Datasets> {
    let file_size = std::fs::metadata(path)?.len();
    let mut fields = Vec::new();
    let (mut kind, mut id) = (None, None);
    for ds in file.datasets()? {
        let name = ds.name().trim_start_matches('/').to_string();
        let shape = ds.shape();
        ensure!(
            (shape.len() == 1 || (shape.len() == 2 && shape[1] > 0)) && shape[0] == h.count,
            "dataset `{name}` has shape {shape:?}, but the file holds {} particles",
            h.count
        );
        let dtype = ds.dtype()?;
        let bytes = (shape.iter().product::<usize>() as u64).saturating_mul(dtype.size() as u64);
        ensure!(bytes <= file_size, "dataset `{name}` claims {bytes} bytes, more than the file's {file_size}");
        let ty = dtype.to_descriptor().map_err(|e| anyhow!("dataset `{name}` has an unsupported type ({e})"))?;
        let (is_int, is_float) = (matches!(ty, TypeDescriptor::Unsigned(_)), matches!(ty, TypeDescriptor::Float(_)));
        match name.as_str() {
            "kind" | "id" if shape.len() != 1 || !is_int => bail!("dataset `{name}` is not a 1-D unsigned array"),
            "kind" => kind = Some(ds),
            "id" => id = Some(ds),
            _ if !is_float => bail!("dataset `{name}` is not floating point"),
            _ => fields.push((name, ds)),
        }
    }
    let rank = |n: &str| FIELD_ORDER.iter().position(|&o| o == n).unwrap_or(FIELD_ORDER.len());
    fields.sort_by(|(a, _), (b, _)| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    let pos = fields.iter().find(|(n, _)| n == "position").ok_or_else(|| anyhow!("missing dataset `position`"))?;
    ensure!(
        components(&pos.1) == h.dimension,
        "`position` has {} components in a {}-D snapshot",
        components(&pos.1),
        h.dimension
    );
    let kind = kind.ok_or_else(|| anyhow!("missing dataset `kind`"))?;
    let id = id.ok_or_else(|| anyhow!("missing dataset `id`"))?;
    Ok((fields, kind, id))
}

/// The group of what only a restart reads (the root's datasets are the per-particle fields).
const RESTART_GROUP: &str = "restart";

/// The `restart/cell_starts` dataset, or none where the snapshot has none.
fn read_cell_starts(path: &Path, file: &hdf5::File) -> Result<Vec<u32>> {
    let Ok(group) = file.group(RESTART_GROUP) else { return Ok(Vec::new()) };
    let Ok(ds) = group.dataset("cell_starts") else { return Ok(Vec::new()) };
    let shape = ds.shape();
    ensure!(shape.len() == 1, "dataset `restart/cell_starts` has shape {shape:?}, not 1-D");
    let file_size = std::fs::metadata(path)?.len();
    ensure!(
        (shape[0] as u64).saturating_mul(4) <= file_size,
        "dataset `restart/cell_starts` claims more bytes than the file's {file_size}"
    );
    ds.read_raw::<u32>().map_err(|e| anyhow!("cannot read dataset `restart/cell_starts` ({e})"))
}

fn read(path: &Path) -> Result<Snapshot> {
    let file = open(path)?;
    let h = header(&file)?;
    let (fields, kind, id) = datasets(path, &file, &h)?;
    let read_err = |name: &str, e: hdf5::Error| anyhow!("cannot read dataset `{name}` ({e})");
    let fields = fields
        .into_iter()
        .map(|(name, ds)| {
            let data = ds.read_raw::<f64>().map_err(|e| read_err(&name, e))?;
            Ok(Field { components: components(&ds), name, data })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Snapshot {
        dimension: h.dimension,
        time: h.time,
        step: h.step,
        scene: string_attr(&file, "scene")?,
        scene_file: scene_file(&file)?,
        fields,
        kind: kind.read_raw::<u8>().map_err(|e| read_err("kind", e))?,
        id: id.read_raw::<u64>().map_err(|e| read_err("id", e))?,
        counters: COUNTERS
            .iter()
            .filter(|&&c| file.attr(c).is_ok())
            .map(|&c| Ok((c.to_string(), attr::<u64>(&file, c)?)))
            .collect::<Result<Vec<_>>>()?,
        cell_starts: read_cell_starts(path, &file)?,
    })
}
