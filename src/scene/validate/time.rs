//! `[time]`: the end time, the snapshot interval and the CFL number (a fixed dt is checked against the
//! stable step once the case is whole, `feasible`).

use super::Validator;
use crate::scene::spec::TimeSpec;
use crate::scene::{MAX_CFL, MAX_SNAPSHOTS, Num, SceneError};

impl Validator<'_> {
    pub(super) fn time(&self, t: &TimeSpec) -> Result<(), SceneError> {
        self.positive("time.end", t.end)?;
        self.positive("time.snapshot_interval", t.snapshot_interval)?;
        if t.end.is_finite() && t.end / t.snapshot_interval > MAX_SNAPSHOTS {
            return Err(self.err(
                "time.snapshot_interval",
                format!(
                    "is {}: the run would write {:.3e} snapshots to t = {}, more than {MAX_SNAPSHOTS}; give at least {:.3e}",
                    Num(t.snapshot_interval),
                    t.end / t.snapshot_interval,
                    Num(t.end),
                    t.end / MAX_SNAPSHOTS
                ),
            ));
        }
        if !(t.cfl.is_finite() && t.cfl > 0.0 && t.cfl <= MAX_CFL) {
            return Err(self.err(
                "time.cfl",
                format!(
                    "is {}; give 0 < cfl <= {MAX_CFL}: above it the leapfrog steps of these kernels grow the fastest acoustic modes (measured: Taylor-Green and the hydrostatic column stop at 0.7, docs/stability.md); 0.25 is usual",
                    Num(t.cfl)
                ),
            ));
        }
        Ok(())
    }
}
