//! `dimension` and `[domain]`: the box the scene lives in.

use super::Validator;
use crate::scene::SceneError;
use crate::scene::spec::DomainSpec;

impl Validator<'_> {
    /// `dimension`: 2 or 3.
    pub(super) fn dimension(&self, d: usize) -> Result<usize, SceneError> {
        if d != 2 && d != 3 {
            return Err(self.err("dimension", format!("is {d}; it must be 2 or 3")));
        }
        Ok(d)
    }

    /// `[domain]`: the corners and the periodic axes.
    pub(super) fn domain(&self, dom: &DomainSpec, d: usize) -> Result<(), SceneError> {
        self.vector("domain.min", &dom.min, d)?;
        self.vector("domain.max", &dom.max, d)?;
        if dom.periodic.len() != d {
            return Err(self.err(
                "domain.periodic",
                format!("has {} entries; a {d}-D scene needs {d} (true or false per axis)", dom.periodic.len()),
            ));
        }
        for k in 0..d {
            if dom.max[k] <= dom.min[k] {
                return Err(self.err(
                    "domain.max",
                    format!("axis {k}: max {} is not above min {}; give max > min", dom.max[k], dom.min[k]),
                ));
            }
        }
        Ok(())
    }

    /// `domain.open_top` against a periodic vertical axis; checked after the first effects' tables,
    /// where it always was, so that a scene's first error stays the same.
    pub(super) fn open_top(&self, dom: &DomainSpec, d: usize) -> Result<(), SceneError> {
        if dom.open_top && dom.periodic[d - 1] {
            return Err(self.err(
                "domain.open_top",
                format!("an open top needs a non-periodic vertical axis, but domain.periodic[{}] is true", d - 1),
            ));
        }
        Ok(())
    }
}
