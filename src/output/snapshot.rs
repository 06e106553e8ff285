//! One snapshot per HDF5 file: scalar attributes at the root (time, step, dimension, particle_count,
//! format, scene) and one f64 dataset per field, plus `kind` (u8) and `id` (u64).
//!
//! A run over several ranks writes each snapshot in parts (issue 26): every rank writes its own
//! particles to `snap_N.rankR.h5` ([`write_part`]), all at once, and rank 0 then writes `snap_N.h5`,
//! the manifest ([`write_manifest`]): the header, the scene, the summed counters, the parts' counts
//! (`part_counts`), and each field as an HDF5 virtual dataset over the parts, so that h5py or h5dump
//! read the manifest as one snapshot. The manifest is written only after every part is on disk, so a
//! snapshot exists exactly when its manifest does. [`read_snapshot`] reads a manifest's parts
//! itself, checking each one (a missing part reads as zeros through a virtual dataset).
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

/// Value of the `format` attribute of one rank's part of a snapshot written over several ranks.
pub const PART_FORMAT: &str = "plumesph-snapshot-part-1";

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
    write_atomic(path, |tmp| write_h5(tmp, s, Role::Whole))
        .with_context(|| format!("cannot write snapshot {}", path.display()))
}

/// The file of rank `rank`'s part of the snapshot file `name` (`snap_00000100.h5` ->
/// `snap_00000100.rank0001.h5`), in the same directory.
pub fn part_name(name: &str, rank: usize) -> String {
    format!("{}.rank{rank:04}.h5", name.strip_suffix(".h5").unwrap_or(name))
}

/// The snapshot file a part belongs to and the part's rank, if `name` names a part.
pub fn part_of(name: &str) -> Option<(String, usize)> {
    let (stem, rank) = name.strip_suffix(".h5")?.rsplit_once(".rank")?;
    if stem.is_empty() || !rank.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((format!("{stem}.h5"), rank.parse().ok()?))
}

/// Writes this rank's part of a snapshot written over `ranks` ranks, atomically: its particles, its
/// cell starts counted from its first particle (with its count at the end) and the header, without
/// the scene and the counters (the manifest holds those).
pub fn write_part(path: &Path, s: &Snapshot, rank: usize, ranks: usize) -> Result<()> {
    check(s).with_context(|| format!("cannot write snapshot part {}", path.display()))?;
    write_atomic(path, |tmp| write_h5(tmp, s, Role::Part { rank, ranks }))
        .with_context(|| format!("cannot write snapshot part {}", path.display()))
}

/// Writes the manifest of a snapshot written in parts (module notes), atomically, once every part is
/// on disk: `first` is rank 0's part (its header, scene and fields' layout), `counts` every part's
/// particle count in rank order, `counters` the run's (summed over the ranks).
pub fn write_manifest(path: &Path, first: &Snapshot, counts: &[u64], counters: &[(String, u64)]) -> Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    write_atomic(path, |tmp| write_manifest_h5(tmp, &name, first, counts, counters))
        .with_context(|| format!("cannot write snapshot {}", path.display()))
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
        let fields = if h.parts.is_empty() {
            let (fields, _, _) = datasets(path, &file, &h)?;
            fields.iter().map(|(name, ds)| (name.clone(), components(ds))).collect()
        } else {
            // A manifest's fields are its first part's.
            let (part_path, part) = open_part(path, &h, 0)?;
            let (fields, _, _) = datasets(&part_path, &part, &part_header(&part, &h, 0)?)?;
            fields.iter().map(|(name, ds)| (name.clone(), components(ds))).collect()
        };
        Ok((h, fields))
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

/// What a snapshot file is: a whole snapshot, or one rank's part of one.
#[derive(Clone, Copy)]
enum Role {
    Whole,
    Part { rank: usize, ranks: usize },
}

/// The root attributes of a whole snapshot or a manifest: the header, the scene, the counters.
fn write_header(file: &hdf5::File, s: &Snapshot, count: u64, counters: &[(String, u64)]) -> Result<()> {
    write_place(file, s, count, FORMAT)?;
    file.new_attr::<VarLenUnicode>().create("scene")?.write_scalar(&vlen(&s.scene)?)?;
    if !s.scene_file.is_empty() {
        file.new_attr::<VarLenUnicode>().create("scene_file")?.write_scalar(&vlen(&s.scene_file)?)?;
    }
    for (name, value) in counters {
        file.new_attr::<u64>().create(name.as_str())?.write_scalar(value)?;
    }
    Ok(())
}

/// The attributes every snapshot file has, a part's included: time, step, dimension, count, format.
fn write_place(file: &hdf5::File, s: &Snapshot, count: u64, format: &str) -> Result<()> {
    file.new_attr::<f64>().create("time")?.write_scalar(&s.time)?;
    file.new_attr::<u64>().create("step")?.write_scalar(&s.step)?;
    file.new_attr::<u64>().create("dimension")?.write_scalar(&(s.dimension as u64))?;
    file.new_attr::<u64>().create("particle_count")?.write_scalar(&count)?;
    file.new_attr::<VarLenUnicode>().create("format")?.write_scalar(&vlen(format)?)?;
    Ok(())
}

fn write_h5(path: &Path, s: &Snapshot, role: Role) -> Result<()> {
    let file = hdf5::File::create(path)?;
    match role {
        Role::Whole => write_header(&file, s, s.len() as u64, &s.counters)?,
        Role::Part { rank, ranks } => {
            write_place(&file, s, s.len() as u64, PART_FORMAT)?;
            file.new_attr::<u64>().create("rank")?.write_scalar(&(rank as u64))?;
            file.new_attr::<u64>().create("ranks")?.write_scalar(&(ranks as u64))?;
        }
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

/// The manifest: the header and, for each field, `kind` and `id`, a virtual dataset that maps every
/// part's rows to its place in the whole (rank order).
fn write_manifest_h5(
    path: &Path,
    name: &str,
    first: &Snapshot,
    counts: &[u64],
    counters: &[(String, u64)],
) -> Result<()> {
    let file = hdf5::File::create(path)?;
    let total: u64 = counts.iter().sum();
    write_header(&file, first, total, counters)?;
    file.new_attr::<u64>().shape(counts.len()).create("part_counts")?.write_raw(counts)?;
    let total = total as usize;
    let mut layout: Vec<(&str, usize)> = first.fields.iter().map(|f| (f.name.as_str(), f.components)).collect();
    layout.extend([("kind", 1), ("id", 1)]);
    for (field, components) in layout {
        let mut builder = match field {
            "kind" => file.new_dataset::<u8>(),
            "id" => file.new_dataset::<u64>(),
            _ => file.new_dataset::<f64>(),
        };
        let source = format!("/{field}");
        let mut at = 0;
        for (rank, &count) in counts.iter().enumerate() {
            let (part, n) = (part_name(name, rank), count as usize);
            // A part without particles maps nothing (HDF5 refuses an empty selection).
            if n > 0 {
                builder = if components == 1 {
                    builder.virtual_map(&part, &source, n, .., total, at..at + n)
                } else {
                    builder.virtual_map(
                        &part,
                        &source,
                        (n, components),
                        (.., ..),
                        (total, components),
                        (at..at + n, ..),
                    )
                };
            }
            at += n;
        }
        if components == 1 {
            builder.shape(total).create(field)?
        } else {
            builder.shape((total, components)).create(field)?
        };
    }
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
    /// The particle count of each part, in rank order, for a snapshot written in parts; else empty.
    pub parts: Vec<usize>,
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
    if format == PART_FORMAT {
        let name =
            Path::new(&file.filename()).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let whole = part_of(&name).map_or("the snapshot of the same step".to_string(), |(s, _)| s);
        bail!("it is one rank's part of a snapshot written over several ranks: give the snapshot itself, {whole}");
    }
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
        parts: part_counts(file, count)?,
    })
}

/// A manifest's `part_counts` (empty for a whole snapshot), checked against its particle count.
fn part_counts(file: &hdf5::File, count: u64) -> Result<Vec<usize>> {
    let Ok(a) = file.attr("part_counts") else { return Ok(Vec::new()) };
    let counts = a.read_raw::<u64>().map_err(|e| anyhow!("attribute `part_counts` has the wrong type ({e})"))?;
    ensure!(!counts.is_empty(), "attribute `part_counts` is empty");
    let sum = counts.iter().try_fold(0u64, |a, &c| a.checked_add(c));
    ensure!(sum == Some(count), "its parts hold {counts:?} particles, which do not add up to particle_count {count}");
    counts.iter().map(|&c| usize::try_from(c).map_err(|_| anyhow!("a part count {c} is too large"))).collect()
}

/// A part's header, checked against its manifest's (`whole`) and its place among the parts.
fn part_header(file: &hdf5::File, whole: &Header, rank: usize) -> Result<Header> {
    let format = string_attr(file, "format")?;
    ensure!(format == PART_FORMAT, "its format is {format:?}, not {PART_FORMAT:?}: not a part of a plumesph snapshot");
    let (r, ranks) = (attr::<u64>(file, "rank")?, attr::<u64>(file, "ranks")?);
    ensure!(
        r == rank as u64 && ranks == whole.parts.len() as u64,
        "it is the part of rank {r} of {ranks}, where the snapshot expects rank {rank} of {}",
        whole.parts.len()
    );
    let (time, step, dimension) =
        (attr::<f64>(file, "time")?, attr::<u64>(file, "step")?, attr::<u64>(file, "dimension")?);
    ensure!(
        time.to_bits() == whole.time.to_bits() && step == whole.step && dimension == whole.dimension as u64,
        "it holds step {step} (t = {time}) in {dimension}-D, where the snapshot is step {} (t = {}) in {}-D: a part of another run or step",
        whole.step,
        whole.time,
        whole.dimension
    );
    let count = attr::<u64>(file, "particle_count")?;
    ensure!(
        count == whole.parts[rank] as u64,
        "it holds {count} particles, where the snapshot lists {}",
        whole.parts[rank]
    );
    Ok(Header { time, step, dimension: whole.dimension, count: count as usize, parts: Vec::new() })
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
    if !h.parts.is_empty() {
        return read_parts(path, &file, &h);
    }
    let (fields, kind, id) = read_particles(path, &file, &h)?;
    Ok(Snapshot {
        dimension: h.dimension,
        time: h.time,
        step: h.step,
        scene: string_attr(&file, "scene")?,
        scene_file: scene_file(&file)?,
        fields,
        kind,
        id,
        counters: read_counters(&file)?,
        cell_starts: read_cell_starts(path, &file)?,
    })
}

fn read_counters(file: &hdf5::File) -> Result<Vec<(String, u64)>> {
    COUNTERS.iter().filter(|&&c| file.attr(c).is_ok()).map(|&c| Ok((c.to_string(), attr::<u64>(file, c)?))).collect()
}

/// Part `rank` of the manifest at `path`, opened.
fn open_part(path: &Path, h: &Header, rank: usize) -> Result<(std::path::PathBuf, hdf5::File)> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let part = path.with_file_name(part_name(&name, rank));
    let file = open(&part).with_context(|| {
        format!(
            "its part {} (rank {rank} of {}) cannot be read; a snapshot written over ranks needs all its parts beside it",
            part.display(),
            h.parts.len()
        )
    })?;
    Ok((part, file))
}

/// A snapshot written in parts: every part read and checked, the particles in rank order, the cell
/// starts of all parts end to end (each counted on from the particles of the parts before it).
fn read_parts(path: &Path, file: &hdf5::File, h: &Header) -> Result<Snapshot> {
    let mut whole: Option<Snapshot> = None;
    let mut starts = Vec::new();
    for rank in 0..h.parts.len() {
        let (part_path, part) = open_part(path, h, rank)?;
        let read = part_header(&part, h, rank).and_then(|ph| {
            let particles = read_particles(&part_path, &part, &ph)?;
            Ok((particles, read_cell_starts(&part_path, &part)?))
        });
        let ((fields, kind, id), cells) =
            read.with_context(|| format!("its part {} does not belong to it", part_path.display()))?;
        let before = whole.as_ref().map_or(0, |w| w.len());
        ensure!(
            rank == 0 || cells.is_empty() == starts.is_empty(),
            "its part {} {} cell starts where the parts before it {}",
            part_path.display(),
            if cells.is_empty() { "has no" } else { "has" },
            if cells.is_empty() { "have them" } else { "have none" }
        );
        if let Some((&last, own)) = cells.split_last() {
            ensure!(
                last as usize == id.len(),
                "its part {} has cell starts that end at {last}, not at its {} particles",
                part_path.display(),
                id.len()
            );
            starts.extend(own.iter().map(|&s| s + before as u32));
        }
        match whole.as_mut() {
            None => {
                whole = Some(Snapshot {
                    dimension: h.dimension,
                    time: h.time,
                    step: h.step,
                    scene: string_attr(file, "scene")?,
                    scene_file: scene_file(file)?,
                    fields,
                    kind,
                    id,
                    counters: read_counters(file)?,
                    cell_starts: Vec::new(),
                })
            }
            Some(w) => {
                let layout = |f: &[Field]| f.iter().map(|f| (f.name.clone(), f.components)).collect::<Vec<_>>();
                ensure!(
                    layout(&w.fields) == layout(&fields),
                    "its part {} holds other fields than the parts before it",
                    part_path.display()
                );
                for (to, from) in w.fields.iter_mut().zip(fields) {
                    to.data.extend(from.data);
                }
                w.kind.extend(kind);
                w.id.extend(id);
            }
        }
    }
    let mut whole = whole.expect("a manifest lists at least one part");
    if !starts.is_empty() {
        starts.push(whole.len() as u32);
        whole.cell_starts = starts;
    }
    Ok(whole)
}

type Particles = (Vec<Field>, Vec<u8>, Vec<u64>);

/// The fields, kinds and ids of a whole snapshot or a part.
fn read_particles(path: &Path, file: &hdf5::File, h: &Header) -> Result<Particles> {
    let (fields, kind, id) = datasets(path, file, h)?;
    let read_err = |name: &str, e: hdf5::Error| anyhow!("cannot read dataset `{name}` ({e})");
    let fields = fields
        .into_iter()
        .map(|(name, ds)| {
            let data = ds.read_raw::<f64>().map_err(|e| read_err(&name, e))?;
            Ok(Field { components: components(&ds), name, data })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((
        fields,
        kind.read_raw::<u8>().map_err(|e| read_err("kind", e))?,
        id.read_raw::<u64>().map_err(|e| read_err("id", e))?,
    ))
}
