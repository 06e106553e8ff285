//! `[source]`: the inflow slot or disc in the base, its speeds against c0, and what it needs of the
//! rest of the scene.

use super::Validator;
use crate::scene::spec::{self, EffectsSpec};
use crate::scene::{Buoyancy, Num, SceneError, Source};

impl Validator<'_> {
    /// The slot or disc itself: its centre, width, velocity and buoyancy, against the domain and dx.
    pub(super) fn source(
        &self,
        src: &spec::SourceSpec,
        d: usize,
        dom: &spec::DomainSpec,
        dx: f64,
        base_layers: usize,
    ) -> Result<Source, SceneError> {
        if base_layers == 0 {
            return Err(self.err("source", "sits in the base, but the scene has no [base]; add [base] with layers"));
        }
        if src.centre.len() != d - 1 {
            return Err(self.err(
                "source.centre",
                format!(
                    "has {} components; in a {d}-D scene the source centre needs {} (its horizontal coordinates; the source sits on the base)",
                    src.centre.len(),
                    d - 1
                ),
            ));
        }
        self.vector("source.centre", &src.centre, d - 1)?;
        self.positive("source.width", src.width)?;
        self.positive("source.velocity", src.velocity)?;
        if !src.buoyancy.is_finite() {
            return Err(self.err("source.buoyancy", format!("is {}; give a finite value", Num(src.buoyancy))));
        }
        if src.width < 2.0 * dx {
            return Err(self.err(
                "source.width",
                format!(
                    "is {}, less than two particle spacings (dx = {}); widen it or reduce dx",
                    Num(src.width),
                    Num(dx)
                ),
            ));
        }
        for k in 0..d - 1 {
            let (a, b) = (src.centre[k] - 0.5 * src.width, src.centre[k] + 0.5 * src.width);
            if a < dom.min[k] || b > dom.max[k] {
                return Err(self.err(
                    "source.centre",
                    format!(
                        "the source spans {a}..{b} along axis {k}, outside the domain {}..{}",
                        dom.min[k], dom.max[k]
                    ),
                ));
            }
        }
        for k in 0..d - 1 {
            let across = dom.max[k] - dom.min[k];
            // A jet or plume entrains the ambient beside it and the ambient flows back down beside it;
            // a source over most of the box leaves neither (even 20 widths proved narrow for the planar
            // jet, docs/validation.md), so what runs is no free shear flow.
            if src.width > 0.5 * across {
                return Err(self.err(
                    "source.width",
                    format!(
                        "is {}, more than half the domain's width along axis {k} ({across}): a jet or plume needs ambient fluid beside it to entrain; widen the domain to many source widths or narrow the source",
                        Num(src.width)
                    ),
                ));
            }
        }
        let horizontal = d - 1;
        Ok(Source::new(
            src.centre.clone(),
            src.width,
            src.velocity,
            src.buoyancy,
            &dom.min[..horizontal],
            &dom.max[..horizontal],
            dx,
        ))
    }

    /// The inflow speed and the plume's own velocity scale against c0 (weakly compressible SPH).
    pub(super) fn source_speed(
        &self,
        source: Option<&Source>,
        d: usize,
        c0: f64,
        e: &EffectsSpec,
    ) -> Result<(), SceneError> {
        if let Some(src) = source {
            if src.velocity > 0.3 * c0 {
                return Err(self.err(
                    "source.velocity",
                    format!(
                        "is {}, Mach {:.3} against c0 = {}; weakly compressible SPH needs velocity <= 0.3 c0 (raise fluid.sound_speed to at least {:.4})",
                        Num(src.velocity),
                        Num(src.velocity / c0),
                        Num(c0),
                        Num(src.velocity / 0.3)
                    ),
                ));
            }
        }
        if let Some(src) = source
            && src.buoyancy != 0.0
        {
            // The plume's own velocity scale, which buoyancy reaches above any source (MTT top-hat,
            // ../shared/REFERENCE.md): planar (F0/(2 alpha))^(1/3); round, where the plume is as wide as
            // the disc (b = 6 alpha z/5 = r0), (5/(6 alpha)) (9 alpha F0/10)^(1/3) z^(-1/3).
            let alpha = e.viscosity.as_ref().and_then(|v| v.entrainment).unwrap_or(0.1);
            let f0 = src.area() * src.velocity * src.buoyancy.abs();
            let w = if d == 2 {
                (f0 / (2.0 * alpha)).cbrt()
            } else {
                // r0 of the resolved disc (area() is r^2 in the top-hat convention).
                let z = 5.0 * src.area().sqrt() / (6.0 * alpha);
                5.0 / (6.0 * alpha) * (0.9 * alpha * f0).cbrt() / z.cbrt()
            };
            if w > 0.3 * c0 {
                return Err(self.err(
                    "source.buoyancy",
                    format!(
                        "is {}: the plume's velocity scale is about {:.4} (MTT with alpha = {alpha}), Mach {:.3} against c0 = {}; weakly compressible SPH needs <= 0.3 c0: raise the sound speed to at least {:.4} or lower the buoyancy",
                        Num(src.buoyancy),
                        Num(w),
                        Num(w / c0),
                        Num(c0),
                        Num(w / 0.3)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// What the source needs of the effects and the domain, checked after the effects.
    pub(super) fn source_needs(
        &self,
        source: Option<&Source>,
        buoyancy: Option<&Buoyancy>,
        dom: &spec::DomainSpec,
    ) -> Result<(), SceneError> {
        if let Some(src) = source {
            if src.buoyancy != 0.0 && buoyancy.is_none() {
                return Err(self.err(
                    "source.buoyancy",
                    "is not zero, but the scene has no [effects.buoyancy]; add it or set buoyancy = 0",
                ));
            }
            if !dom.open_top {
                return Err(self.err("source", "adds fluid, which needs a way out: set domain.open_top = true"));
            }
        }
        Ok(())
    }
}
