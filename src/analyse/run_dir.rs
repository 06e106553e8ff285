//! A run directory: its snapshots in step order and the scene they were made from, with the errors a
//! user can act on (no directory, no snapshots, snapshots of different scenes, a scene without a source).

use crate::output::Snapshot;
use crate::output::snapshot::read_snapshot;
use crate::output::xdmf::{SeriesEntry, scan_series};
use crate::scene::Case;
use anyhow::{Result, anyhow, bail};
use std::path::{Path, PathBuf};

pub(crate) struct RunDir {
    pub dir: PathBuf,
    pub entries: Vec<SeriesEntry>,
    pub case: Case,
}

impl RunDir {
    pub fn open(dir: &Path) -> Result<RunDir> {
        if dir.exists() && !dir.is_dir() {
            bail!(
                "{}: is a file, not a run directory; give the --out directory of `plumesph run CASE --out DIR` (default runs/<scene name>)",
                dir.display()
            );
        }
        if !dir.is_dir() {
            bail!(
                "{}: no such run directory; give the --out directory of `plumesph run CASE --out DIR` (default runs/<scene name>)",
                dir.display()
            );
        }
        let entries = scan_series(dir, None)?;
        let Some(first) = entries.first() else {
            bail!(
                "{}: no snapshots (snap_*.h5) in the directory; run a scene into it first: plumesph run CASE --out {}",
                dir.display(),
                dir.display()
            );
        };
        let path = dir.join(&first.file);
        let snap = read_snapshot(&path)?;
        let case = Case::from_text(&path, &snap.scene).map_err(|e| {
            anyhow!(
                "{e}\n(the scene text stored in {}; was it written by another version of plumesph?)",
                path.display()
            )
        })?;
        if case.source.is_none() {
            bail!(
                "{}: the scene has no [source]: analyse needs a jet or plume run (a scene with a [source] slot or disc, e.g. cases/jet_2d_quick.toml)",
                path.display()
            );
        }
        // Restarts may leave two snapshots of the same time (an older run's later ones): keep one.
        let mut entries = entries;
        entries.dedup_by(|b, a| (b.time - a.time).abs() <= 1e-12 * a.time.abs().max(1.0));
        Ok(RunDir { dir: dir.to_path_buf(), entries, case })
    }

    pub fn path(&self, entry: &SeriesEntry) -> PathBuf {
        self.dir.join(&entry.file)
    }

    /// Reads one snapshot and checks that the same scene made it.
    pub fn read(&self, entry: &SeriesEntry) -> Result<Snapshot> {
        let path = self.path(entry);
        let snap = read_snapshot(&path)?;
        if snap.scene != self.case.text {
            bail!(
                "{} was made by a different scene than {}: a run directory must hold one run; move the other run's snapshots out, or rerun into an empty --out directory",
                path.display(),
                self.case.path.display()
            );
        }
        Ok(snap)
    }
}
