//! `[base]`: the fixed layers below the domain.

use super::Validator;
use crate::scene::SceneError;
use crate::scene::spec::{BaseSpec, DomainSpec};

impl Validator<'_> {
    /// The base's layers, 0 without one.
    pub(super) fn base(
        &self,
        base: Option<&BaseSpec>,
        dom: &DomainSpec,
        d: usize,
        dx: f64,
        h: f64,
    ) -> Result<usize, SceneError> {
        Ok(match base {
            None => 0,
            Some(b) => {
                let v = d - 1;
                if dom.periodic[v] {
                    return Err(self.err(
                        "base",
                        format!("a fixed base needs a non-periodic vertical axis, but domain.periodic[{v}] is true; make it false or remove [base]"),
                    ));
                }
                let need = (2.0 * h / dx - 1e-9).ceil() as usize;
                if b.layers < need || b.layers > 64 {
                    return Err(self.err(
                        "base.layers",
                        format!("is {}; the base must be at least the kernel support thick (2h = {:.4} = {need} layers) and at most 64 layers", b.layers, 2.0 * h),
                    ));
                }
                b.layers
            }
        })
    }
}
