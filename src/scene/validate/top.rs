//! What lies under an open top: `[effects.sponge]` and `[effects.outlet]`.

use super::Validator;
use super::particles::Particles;
use crate::scene::spec::{DomainSpec, EffectsSpec};
use crate::scene::{Num, Outlet, SceneError, Sponge};

impl Validator<'_> {
    pub(super) fn sponge(
        &self,
        e: &EffectsSpec,
        dom: &DomainSpec,
        d: usize,
        h: f64,
    ) -> Result<Option<Sponge>, SceneError> {
        Ok(match &e.sponge {
            None => None,
            Some(sp) => {
                if !dom.open_top {
                    return Err(self.err(
                        "effects.sponge",
                        "absorbs the flow under the open top, but the scene has none: set domain.open_top = true or remove it",
                    ));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                if !(sp.thickness.is_finite() && sp.thickness > 0.0 && sp.thickness <= 0.5 * height) {
                    return Err(self.err(
                        "effects.sponge.thickness",
                        format!(
                            "is {}; give a layer 0 < d <= half the domain's height ({})",
                            Num(sp.thickness),
                            0.5 * height
                        ),
                    ));
                }
                if sp.thickness < 2.0 * h {
                    return Err(self.err(
                        "effects.sponge.thickness",
                        format!(
                            "is {}, thinner than the kernel support 2h = {:.4}: no particle layer would feel it smoothly; give at least 2h",
                            Num(sp.thickness),
                            2.0 * h
                        ),
                    ));
                }
                self.positive("effects.sponge.rate", sp.rate)?;
                Some(Sponge { thickness: sp.thickness, rate: sp.rate })
            }
        })
    }

    pub(super) fn outlet(
        &self,
        e: &EffectsSpec,
        dom: &DomainSpec,
        d: usize,
        lattice: &Particles,
        sponge: Option<&Sponge>,
    ) -> Result<Option<Outlet>, SceneError> {
        let (dx, h, fill_hi) = (lattice.dx, lattice.h, &lattice.fill_hi);
        Ok(match &e.outlet {
            None => None,
            Some(o) => {
                if !dom.open_top {
                    return Err(self.err(
                        "effects.outlet",
                        "lets the flow out through the open top, but the scene has none: set domain.open_top = true or remove it",
                    ));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                let need = (2.0 * h / dx - 1e-9).ceil() as usize;
                let depth = o.layers as f64 * dx;
                if o.layers < need || depth > 0.5 * height {
                    return Err(self.err(
                        "effects.outlet.layers",
                        format!(
                            "is {}; the outlet must be at least the kernel support thick (2h = {:.4} = {need} layers) and at most half the domain's height ({})",
                            o.layers,
                            2.0 * h,
                            0.5 * height
                        ),
                    ));
                }
                if sponge.is_some() {
                    return Err(self.err(
                        "effects.outlet",
                        "and effects.sponge both act under the open top: the sponge brings to rest the flow the outlet lets out, so the box fills; keep one of them",
                    ));
                }
                if fill_hi[d - 1] < dom.max[d - 1] - 1e-12 {
                    return Err(self.err(
                        "effects.outlet",
                        "needs fluid up to the top, where its buffer starts full: remove particles.fill.max's vertical limit",
                    ));
                }
                Some(Outlet { layers: o.layers, depth })
            }
        })
    }
}
