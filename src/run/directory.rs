//! The run's output directory: the lock a run holds on it while it runs, the snapshot series and its
//! XDMF file, the guard against writing into another scene's run, the clean-up of what a run
//! replaces (only files it can show a plumesph run wrote), and the report a stopped run leaves.

use super::layout_change;
use crate::output::Snapshot;
use crate::output::snapshot::{part_name, part_of, write_manifest, write_part, write_snapshot};
use crate::output::xdmf::{SeriesEntry, entry_for, write_xdmf};
use crate::ranks::Ranks;
use crate::scene::Case;
use crate::step::{BlowUp, Stepper};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// The lock file in a run's output directory (hidden; it stays when the run ends, unlocked).
pub const LOCK_FILE: &str = ".plumesph.lock";

/// A run's hold on its output directory: an advisory lock (flock) on `LOCK_FILE`, which the system
/// releases when the run ends in any way, a kill -9 included, so a killed run leaves nothing stuck.
/// The file holds the holder's pid for the message a second run gives.
pub struct DirectoryLock {
    _file: std::fs::File,
}

impl DirectoryLock {
    /// Creates the directory if need be and locks it, or says which run holds it.
    pub fn take(dir: &Path) -> Result<DirectoryLock> {
        use std::io::{Read, Seek, Write};
        anyhow::ensure!(
            !dir.exists() || dir.is_dir(),
            "--out {}: is a file; give a directory for the snapshots",
            dir.display()
        );
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot open {} to lock the output directory", path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let pid = holder.lines().find_map(|l| l.strip_prefix("pid = ")).unwrap_or("unknown");
                bail!(
                    "--out {}: in use by another plumesph run (pid {pid}); wait for it to end, or give another --out",
                    dir.display()
                );
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("cannot lock {}", path.display()));
            }
        }
        file.set_len(0)?;
        file.seek(std::io::SeekFrom::Start(0))?;
        writeln!(file, "pid = {}", std::process::id())?;
        Ok(DirectoryLock { _file: file })
    }
}

pub fn snapshot_name(step: u64) -> String {
    format!("snap_{step:08}.h5")
}

/// The run's snapshot series: each snapshot written atomically, then the XDMF file that lists them.
/// Over several ranks every rank holds one and calls `write` at the same steps: each writes its own
/// part of the snapshot, and rank 0 (the one that `writes`) the manifest and the series
/// (`output::snapshot`'s notes).
pub(super) struct Output {
    pub(super) dir: PathBuf,
    pub(super) writes: bool,
    pub(super) series: Vec<SeriesEntry>,
    pub(super) last: Option<PathBuf>,
    pub(super) last_step: Option<u64>,
}

impl Output {
    pub(super) fn write(&mut self, solver: &impl Stepper) -> Result<()> {
        if self.last_step == Some(solver.step()) {
            return Ok(());
        }
        let snap = solver.snapshot()?;
        let name = snapshot_name(solver.step());
        let path = self.dir.join(&name);
        let ranks = crate::ranks::world();
        let entry = if ranks.is_parallel() {
            self.write_part(&name, &snap, ranks)?
        } else {
            write_snapshot(&path, &snap)?;
            Some(entry_for(&name, &snap))
        };
        self.last_step = Some(solver.step());
        let Some(entry) = entry else { return Ok(()) };
        remove_stale_parts(&self.dir, &name, entry.parts.len())?;
        self.series.retain(|e| e.step < solver.step());
        self.series.push(entry);
        write_xdmf(&self.dir.join("series.xdmf"), &self.series)?;
        self.last = Some(path);
        Ok(())
    }

    /// This rank's part of the snapshot `name`, then on rank 0 the manifest, and its series entry.
    /// The gather after the parts are written is the commit: a rank that failed to write its part
    /// stops every rank (`main`) before rank 0 can write a manifest that lists it.
    fn write_part(&self, name: &str, part: &Snapshot, ranks: &Ranks) -> Result<Option<SeriesEntry>> {
        write_part(&self.dir.join(part_name(name, ranks.rank())), part, ranks.rank(), ranks.size())?;
        // Counts and counters as bit patterns: exact for any u64.
        let mut mine = vec![f64::from_bits(part.len() as u64)];
        mine.extend(part.counters.iter().map(|(_, c)| f64::from_bits(*c)));
        let all = ranks.gather(&mine);
        if !self.writes {
            return Ok(None);
        }
        let counts: Vec<u64> = all.iter().map(|v| v[0].to_bits()).collect();
        let counters: Vec<(String, u64)> = part
            .counters
            .iter()
            .enumerate()
            .map(|(k, (counter, own))| {
                // The next id is the same on every rank; the others count what each rank did.
                let value = if counter == "next_id" { *own } else { all.iter().map(|v| v[k + 1].to_bits()).sum() };
                (counter.clone(), value)
            })
            .collect();
        write_manifest(&self.dir.join(name), part, &counts, &counters)?;
        let mut entry = entry_for(name, part);
        entry.count = counts.iter().sum::<u64>() as usize;
        entry.parts = counts.iter().map(|&c| c as usize).collect();
        Ok(Some(entry))
    }
}

/// The parts of the snapshot `name` from rank `first` on, which an earlier run over more ranks (or
/// one written whole, `first` = 0) left and the snapshot now written does not list.
fn remove_stale_parts(dir: &Path, name: &str, first: usize) -> Result<()> {
    for rank in first.. {
        let part = dir.join(part_name(name, rank));
        if !part.exists() {
            break;
        }
        if is_part(&part) {
            std::fs::remove_file(&part).with_context(|| format!("cannot remove {}", part.display()))?;
        }
    }
    Ok(())
}

/// Whether `path` reads as one rank's part of a snapshot.
fn is_part(path: &Path) -> bool {
    hdf5_metno::File::open(path)
        .ok()
        .and_then(|f| f.attr("format").ok()?.read_scalar::<hdf5_metno::types::VarLenUnicode>().ok())
        // Bytes, not `as_str`, which assumes valid UTF-8 of a file that may be anything.
        .is_some_and(|f| f.as_bytes() == crate::output::snapshot::PART_FORMAT.as_bytes())
}

/// The step of a snapshot or of a rank's part of one, from its file name.
fn snapshot_step(name: &str) -> Option<u64> {
    let whole = part_of(name).map_or(name.to_string(), |(whole, _)| whole);
    whole.strip_prefix("snap_")?.strip_suffix(".h5")?.parse().ok()
}

/// A run replaces the snapshots it finds in its directory after its first step, so it refuses a
/// directory that holds another scene's run: a mistyped `--out` would otherwise delete that run.
/// The earlier run is recognised by its scene's content (stored in every snapshot), not by the scene's
/// file name: the same scene simulates the same particles (dimension, domain, base, source, spacing)
/// with the same effects, so an edit of other values (end time, viscosity, CFL) reruns it into its
/// own directory, while another scene under the same file name is refused.
pub(super) fn ensure_own_directory(case: &Case, dir: &Path) -> Result<()> {
    let Ok(items) = std::fs::read_dir(dir) else { return Ok(()) };
    let mut snapshots: Vec<(u64, PathBuf)> = items
        .filter_map(|item| item.ok().map(|i| i.path()))
        .filter_map(|path| {
            let name = path.file_name()?.to_str()?;
            let step = name.strip_prefix("snap_")?.strip_suffix(".h5")?.parse::<u64>().ok()?;
            Some((step, path))
        })
        .collect();
    snapshots.sort();
    // The earliest readable snapshot speaks for the run; an unreadable one says nothing about its owner.
    let Some((path, (made_by, text))) =
        snapshots.iter().find_map(|(_, p)| crate::output::snapshot::read_snapshot_scene(p).ok().map(|s| (p, s)))
    else {
        return Ok(());
    };
    if text == case.text {
        return Ok(());
    }
    let other = match Case::from_text(&case.path, &text) {
        Ok(made) => scene_change(&made, case).map(|what| format!("a scene with another {what}")),
        Err(_) => Some("a scene this plumesph cannot read".to_string()),
    };
    if let Some(other) = other {
        let file = if made_by.is_empty() { String::new() } else { format!(" {made_by},") };
        bail!(
            "--out {}: holds the run of{file} {other} ({}), which a run of {} would replace; give another --out, or add --overwrite to replace it",
            dir.display(),
            path.file_name().unwrap_or_default().to_string_lossy(),
            case.file_name()
        );
    }
    Ok(())
}

/// The first of the keys that make `now` another scene than `made` (module notes), if any.
pub(crate) fn scene_change(made: &Case, now: &Case) -> Option<String> {
    if let Some(field) = layout_change(made, now) {
        return Some(field.to_string());
    }
    if made.dx != now.dx {
        return Some("particles.spacing".into());
    }
    let (a, b) = (made.effects.names(), now.effects.names());
    (a != b).then(|| format!("set of effects ({} against {})", a.join(", "), b.join(", ")))
}

/// Whether `path` is a file a plumesph run writes into its directory and can be shown to have
/// written: a snapshot that reads as one, or its own temporary file of that name.
fn written_by_a_run(name: &str, path: &Path) -> bool {
    if part_of(name).is_some() {
        return is_part(path);
    }
    if name.starts_with("snap_") && name.ends_with(".h5") {
        return crate::output::snapshot::read_snapshot_scene(path).is_ok();
    }
    if name == BLOW_UP_REPORT {
        let report = std::fs::read_to_string(path).ok().and_then(|t| t.parse::<toml::Table>().ok());
        return report.is_some_and(|t| t.contains_key("quantity") && t.contains_key("step"));
    }
    // A temporary file a killed run left (output::snapshot::write_atomic's ".stem.tmp.ext") of a
    // snapshot, the series or the report.
    let snapshot_tmp = name
        .strip_prefix('.')
        .and_then(|n| n.strip_suffix(".tmp.h5"))
        .is_some_and(|stem| snapshot_step(&format!("{stem}.h5")).is_some());
    snapshot_tmp || name == ".series.tmp.xdmf" || name == ".blow_up.tmp.toml"
}

/// A run owns its output directory from its first step on: snapshots of an earlier run past that step
/// (a longer run, or the future a restart replaces) and an earlier stop's report would be read as this
/// run's by `analyse` and ParaView, so they go, with a note, as do temporary files a killed run left.
pub(super) fn remove_later_snapshots(dir: &Path, step: u64) -> Result<()> {
    let (mut removed, mut kept) = (0, Vec::new());
    for item in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let path = item?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let later = !name.starts_with('.') && snapshot_step(&name).is_some_and(|s| s > step);
        let leftover = name.starts_with('.') && name.contains(".tmp");
        if !(later || leftover || name == BLOW_UP_REPORT) {
            continue;
        }
        if written_by_a_run(&name, &path) {
            std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
            removed += 1;
        } else {
            kept.push(name);
        }
    }
    if removed > 0 {
        eprintln!(
            "note: removed {removed} files of an earlier run from {} (snapshots after step {step})",
            dir.display()
        );
    }
    if !kept.is_empty() {
        eprintln!(
            "warning: left {} in {}: named like a run's files, but not written by plumesph; move them out of the way",
            kept.join(", "),
            dir.display()
        );
    }
    Ok(())
}

/// The file a stopped run leaves in its output directory.
pub const BLOW_UP_REPORT: &str = "blow_up.toml";

/// A machine-readable record of why the run stopped (quantity, particle, step, time, last good
/// snapshot), written atomically like the snapshots.
pub(super) fn write_blow_up_report(dir: &Path, b: &BlowUp, step: u64, time: f64, kept: Option<&PathBuf>) -> Result<()> {
    let mut table = toml::Table::new();
    table.insert("quantity".into(), toml::Value::String(b.quantity.to_string()));
    table.insert("particle".into(), toml::Value::Integer(b.particle_id as i64));
    table.insert("detail".into(), toml::Value::String(b.detail.clone()));
    table.insert("step".into(), toml::Value::Integer(step as i64));
    table.insert("time".into(), toml::Value::Float(time));
    if let Some(p) = kept {
        table.insert("last_good_snapshot".into(), toml::Value::String(p.display().to_string()));
    }
    let text = toml::to_string(&table)?;
    crate::output::snapshot::write_atomic(&dir.join(BLOW_UP_REPORT), |tmp| Ok(std::fs::write(tmp, &text)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_locked_directory_is_refused_with_its_holder_and_free_again_after() {
        let dir = std::env::temp_dir().join(format!("plumesph-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = DirectoryLock::take(&dir).unwrap();
        // A second lock on another open file is refused, in this process as in another.
        let refused = DirectoryLock::take(&dir).err().expect("a held directory must be refused");
        let message = format!("{refused:#}");
        assert!(message.contains("in use by another plumesph run"), "{message}");
        assert!(message.contains(&format!("pid {}", std::process::id())), "{message}");
        drop(first);
        assert!(DirectoryLock::take(&dir).is_ok(), "the lock ends with its holder");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn only_files_a_run_wrote_are_taken_for_its_own() {
        let dir = std::env::temp_dir().join(format!("plumesph-own-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let random = write("snap_00000009.h5", "random bytes, not HDF5");
        assert!(!written_by_a_run("snap_00000009.h5", &random));
        // An HDF5 file that is not a snapshot (a copied analysis.h5) under a snapshot's name.
        let analysis = dir.join("snap_00000010.h5");
        let file = hdf5_metno::File::create(&analysis).unwrap();
        file.new_dataset::<f64>().shape(3).create("alpha").unwrap().write_raw(&[0.1, 0.2, 0.3]).unwrap();
        file.close().unwrap();
        assert!(!written_by_a_run("snap_00000010.h5", &analysis));
        let report = write(BLOW_UP_REPORT, "quantity = \"density\"\nstep = 3\n");
        assert!(written_by_a_run(BLOW_UP_REPORT, &report));
        let foreign = write("other.toml", "quantity = 1");
        assert!(!written_by_a_run(BLOW_UP_REPORT, &foreign));
        for (name, ours) in [
            (".snap_00000500.tmp.h5", true),
            (".series.tmp.xdmf", true),
            (".blow_up.tmp.toml", true),
            (".notes.tmp.txt", false),
            (".snap_x.tmp.h5", false),
        ] {
            assert_eq!(written_by_a_run(name, &dir.join(name)), ours, "{name}");
        }
        // The clean-up leaves what it cannot show a run wrote.
        remove_later_snapshots(&dir, 0).unwrap();
        assert!(random.exists() && analysis.exists(), "a file plumesph did not write was removed");
        assert!(!report.exists(), "the earlier stop's report stays");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
