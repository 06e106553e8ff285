//! `[effects.viscosity]`: a kinematic viscosity nu, or the eddy viscosity nu_T derived from the
//! entrainment coefficient, constant or height-dependent.

use super::Validator;
use crate::scene::spec::{self, EddyProfileKind, EffectsSpec};
use crate::scene::{
    CORE_DIAMETERS, EddyProfile, Num, SceneError, Source, eddy_viscosity, potential_core_eddy_viscosity,
    self_similar_eddy_viscosity,
};

/// The largest entrainment coefficient a scene may give (see `nu`: the slender-flow limit).
pub const MAX_ENTRAINMENT: f64 = 0.3;

impl Validator<'_> {
    /// nu and the profile; none without `[effects.viscosity]`.
    pub(super) fn viscosity(
        &self,
        e: &EffectsSpec,
        source: Option<&Source>,
        d: usize,
        dom: &spec::DomainSpec,
    ) -> Result<(Option<f64>, Option<EddyProfile>), SceneError> {
        Ok(match &e.viscosity {
            None => (None, None),
            Some(v) => {
                let (nu, profile) = self.nu(v, source, d, dom, e.buoyancy.as_ref())?;
                (Some(nu), profile)
            }
        })
    }

    /// nu (at the source, for a height-dependent profile) and the profile.
    fn nu(
        &self,
        v: &spec::ViscositySpec,
        source: Option<&Source>,
        d: usize,
        dom: &spec::DomainSpec,
        buoyancy: Option<&spec::BuoyancySpec>,
    ) -> Result<(f64, Option<EddyProfile>), SceneError> {
        self.self_similar_needs(v, source, buoyancy)?;
        match (v.nu, v.entrainment) {
            (Some(nu), None) => {
                self.positive("effects.viscosity.nu", nu)?;
                if v.reference_height.is_some() {
                    return Err(self.err("effects.viscosity.reference_height", "is used only with `entrainment`"));
                }
                Ok((nu, None))
            }
            (None, Some(alpha)) => {
                // nu_T follows from self-similarity under the boundary-layer approximation, which needs
                // a slender flow: a jet's top-hat half-width grows as db/dz = 2 alpha (6 alpha/5 in a
                // round plume; Morton, Taylor & Turner 1956), so alpha = 0.3 already spreads it at 31
                // degrees. Measured top-hat alpha are about 0.05-0.16 (Carazzo, Kaminski & Tait 2006).
                if !(alpha.is_finite() && alpha > 0.0 && alpha <= MAX_ENTRAINMENT) {
                    return Err(self.err(
                        "effects.viscosity.entrainment",
                        format!(
                            "is {}; give the top-hat entrainment coefficient, 0 < alpha <= {MAX_ENTRAINMENT} (about 0.1): a larger one spreads the flow too widely for the slender-flow argument nu_T comes from",
                            Num(alpha)
                        ),
                    ));
                }
                let Some(src) = source else {
                    return Err(self.err(
                        "effects.viscosity.entrainment",
                        "derives nu_T from the source's scales, but the scene has no [source]; give `nu` instead",
                    ));
                };
                if v.profile == EddyProfileKind::PotentialCore {
                    return self.potential_core(v, src, d, dom);
                }
                if v.profile == EddyProfileKind::SelfSimilar {
                    let prandtl = buoyancy.and_then(|b| b.prandtl).unwrap_or(1.0);
                    if !(prandtl.is_finite() && prandtl > 0.0) {
                        return Err(self.err(
                            "effects.buoyancy.prandtl",
                            format!("is {}; give a turbulent Prandtl number > 0 (0.7-1 is usual)", Num(prandtl)),
                        ));
                    }
                    return self_similar_eddy_viscosity(d, src, alpha, dom.min[d - 1], prandtl)
                        .map_err(|m| self.err("effects.buoyancy.prandtl", m));
                }
                let height = dom.max[d - 1] - dom.min[d - 1];
                let z_ref = v.reference_height.unwrap_or(0.5 * height);
                if !(z_ref.is_finite() && z_ref > 0.0 && z_ref <= height) {
                    return Err(self.err(
                        "effects.viscosity.reference_height",
                        format!(
                            "is {}; give a height above the source within the domain (0 < z <= {height})",
                            Num(z_ref)
                        ),
                    ));
                }
                Ok((eddy_viscosity(d, src, alpha, z_ref), None))
            }
            (Some(_), Some(_)) => {
                Err(self.err("effects.viscosity.entrainment", "give either `nu` or `entrainment`, not both"))
            }
            (None, None) => Err(self.err(
                "effects.viscosity",
                "needs `nu` (a kinematic or eddy viscosity) or `entrainment` (alpha, with a [source])",
            )),
        }
    }

    /// The round jet's potential-core profile (`scene::potential_core_eddy_viscosity`): a round jet's,
    /// with a core length within the domain.
    fn potential_core(
        &self,
        v: &spec::ViscositySpec,
        src: &Source,
        d: usize,
        dom: &spec::DomainSpec,
    ) -> Result<(f64, Option<EddyProfile>), SceneError> {
        const KEY: &str = "effects.viscosity.profile";
        if d != 3 || src.buoyancy != 0.0 {
            return Err(self.err(
                KEY,
                "\"potential_core\" is the round jet's (a 3-D source without buoyancy); use \"self_similar\" or \"constant\" here",
            ));
        }
        if v.reference_height.is_some() {
            return Err(self.err(
                "effects.viscosity.reference_height",
                "matches a constant nu_T at one height; the round jet's far-field nu_T is the same at every height: remove it",
            ));
        }
        let height = dom.max[d - 1] - dom.min[d - 1];
        let core = v.core_length.unwrap_or(CORE_DIAMETERS * src.width);
        if !(core.is_finite() && core > 0.0 && core <= height) {
            return Err(self.err(
                "effects.viscosity.core_length",
                format!(
                    "is {}; give the potential core's length above the source within the domain (0 < length <= {height}; about 5 source diameters)",
                    Num(core)
                ),
            ));
        }
        let (nu0, profile) =
            potential_core_eddy_viscosity(src, v.entrainment.unwrap_or_default(), dom.min[d - 1], core);
        Ok((nu0, Some(profile)))
    }

    /// What the "self_similar" profile needs: an entrainment coefficient, no reference height, and a
    /// buoyancy diffusivity that follows nu_T.
    fn self_similar_needs(
        &self,
        v: &spec::ViscositySpec,
        source: Option<&Source>,
        buoyancy: Option<&spec::BuoyancySpec>,
    ) -> Result<(), SceneError> {
        if v.core_length.is_some() && v.profile != EddyProfileKind::PotentialCore {
            return Err(self.err(
                "effects.viscosity.core_length",
                "is the potential core's length: use it with profile = \"potential_core\", or remove it",
            ));
        }
        if v.profile == EddyProfileKind::PotentialCore && v.entrainment.is_none() {
            return Err(self.err(
                "effects.viscosity.profile",
                "\"potential_core\" derives nu_T from the entrainment coefficient: give `entrainment` (with a [source]) instead of `nu`",
            ));
        }
        if v.profile == EddyProfileKind::SelfSimilar {
            const KEY: &str = "effects.viscosity.profile";
            if v.entrainment.is_none() {
                return Err(self.err(
                    KEY,
                    "\"self_similar\" derives nu_T(z) from the entrainment coefficient: give `entrainment` (with a [source]) instead of `nu`",
                ));
            }
            if v.reference_height.is_some() {
                return Err(self.err(
                    "effects.viscosity.reference_height",
                    "matches a constant nu_T at one height; the \"self_similar\" profile matches every height: remove one of them",
                ));
            }
            if let Some(b) = buoyancy {
                if b.diffusivity.is_some() && source.is_some_and(|s| s.buoyancy != 0.0) {
                    return Err(self.err(
                        "effects.buoyancy.diffusivity",
                        "is constant, but the \"self_similar\" plume needs the buoyancy's diffusivity to follow nu_T(z): give `prandtl` instead",
                    ));
                }
            }
        }
        Ok(())
    }
}
