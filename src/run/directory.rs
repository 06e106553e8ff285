//! The run's output directory: the snapshot series and its XDMF file, the guard against writing into
//! another scene's run, the clean-up of what a run replaces, and the report a stopped run leaves.

use super::layout_change;
use crate::output::snapshot::write_snapshot;
use crate::output::xdmf::{SeriesEntry, entry_for, write_xdmf};
use crate::scene::Case;
use crate::step::{BlowUp, Stepper};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

pub fn snapshot_name(step: u64) -> String {
    format!("snap_{step:08}.h5")
}

/// The run's snapshot series: each snapshot written atomically, then the XDMF file that lists them.
pub(super) struct Output {
    pub(super) dir: PathBuf,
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
        write_snapshot(&path, &snap)?;
        self.series.retain(|e| e.step < solver.step());
        self.series.push(entry_for(&name, &snap));
        write_xdmf(&self.dir.join("series.xdmf"), &self.series)?;
        self.last = Some(path);
        self.last_step = Some(solver.step());
        Ok(())
    }
}

/// A run replaces the snapshots it finds in its directory after its first step, so it refuses a
/// directory that holds another scene's run: a mistyped `--out` would otherwise delete that run.
/// "Another scene" is another scene file (an edited scene rerun into its own directory is the same
/// scene); snapshots written before the file name was stored are judged by their domain, base and source.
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
    let this = case.file_name();
    let other = if made_by.is_empty() {
        let made = Case::from_text(&case.path, &text).ok();
        made.and_then(|m| layout_change(&m, case)).map(|field| format!("a scene with another {field}"))
    } else {
        (made_by != this).then(|| made_by.clone())
    };
    if let Some(other) = other {
        bail!(
            "--out {}: holds the run of {other} ({}), which a run of {} would replace; give another --out, or add --overwrite to replace it",
            dir.display(),
            path.file_name().unwrap_or_default().to_string_lossy(),
            this
        );
    }
    Ok(())
}

/// A run owns its output directory from its first step on: snapshots of an earlier run past that step
/// (a longer run, or the future a restart replaces) and an earlier stop's report would be read as this
/// run's by `analyse` and ParaView, so they go, with a note, as do temporary files a killed run left.
pub(super) fn remove_later_snapshots(dir: &Path, step: u64) -> Result<()> {
    let mut removed = 0;
    for item in std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))? {
        let path = item?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let later = name
            .strip_prefix("snap_")
            .and_then(|n| n.strip_suffix(".h5"))
            .and_then(|n| n.parse::<u64>().ok())
            .is_some_and(|s| s > step);
        // A temporary file a killed run left (output::snapshot::write_atomic's ".name.tmp.ext").
        let leftover = name.starts_with('.') && name.contains(".tmp");
        if later || leftover || name == BLOW_UP_REPORT {
            std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?;
            removed += 1;
        }
    }
    if removed > 0 {
        eprintln!(
            "note: removed {removed} files of an earlier run from {} (snapshots after step {step})",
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
