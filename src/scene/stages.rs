//! The stages one step of a scene runs, in words (`plumesph check`).

use super::Case;

impl Case {
    /// The stages one step runs, in order, for this scene's effects.
    pub fn stages(&self) -> Vec<String> {
        let scalars: Vec<&str> =
            [(self.effects.buoyancy.is_some(), "buoyancy"), (self.effects.tracer.is_some(), "tracer")]
                .iter()
                .filter(|(on, _)| *on)
                .map(|&(_, name)| name)
                .collect();
        let with_scalars = |what: &str| {
            if scalars.is_empty() { what.to_string() } else { format!("{what}, {}", scalars.join(", ")) }
        };
        let mut s = vec![format!("kick (half step: {})", with_scalars("velocity, density"))];
        s.push(if self.periodic.iter().any(|&p| p) {
            "drift + periodic wrap".to_string()
        } else {
            "drift".to_string()
        });
        if self.source.is_some() {
            s.push("inject (inflow buffer: particles crossing the base top become fluid)".into());
        }
        if self.effects.outlet.is_some() {
            s.push("outlet transfer (fluid rising into the outlet joins it; outlet particles descending out of it become fluid and are replaced at its top)".into());
            s.push("remove (outlet particles above the open top)".into());
        } else if self.open_top {
            s.push("remove (fluid above the open top)".into());
        }
        s.push("bin (cell index and count)".into());
        s.push("scan (exclusive prefix sum over cells)".into());
        s.push("scatter (reorder particles by cell)".into());
        let mut eos = if self.effects.pressure.is_some() {
            "eos (neighbour records with the pressure term p/rho^2".to_string()
        } else {
            "eos (neighbour records, no pressure".to_string()
        };
        if let Some(dd) = &self.effects.density_diffusion {
            eos.push_str(if dd.hydrostatic {
                "; rho - rho_H for density diffusion)"
            } else {
                "; rho for density diffusion)"
            });
        } else {
            eos.push(')');
        }
        if self.effects.outlet.is_some() {
            s.push("outlet (buffer particles take the fluid's velocity one h below the buffer, straight under them, and the ambient's density)".into());
        }
        s.push(eos);
        let mut terms = vec!["continuity"];
        if self.effects.pressure.is_some() {
            terms.push("pressure");
        }
        if self.effects.artificial_viscosity.is_some() {
            terms.push("artificial viscosity");
        }
        if self.effects.viscosity.is_some() {
            terms.push("viscosity");
        }
        if let Some(dd) = &self.effects.density_diffusion {
            terms.push(if dd.hydrostatic {
                "density diffusion (delta-SPH, hydrostatic correction)"
            } else {
                "density diffusion (delta-SPH)"
            });
        }
        if self.effects.particle_shifting.is_some() {
            terms.push("shifting gradients");
        }
        let diffusion: Vec<String> = scalars.iter().map(|n| format!("{n} diffusion")).collect();
        terms.extend(diffusion.iter().map(|x| x.as_str()));
        s.push(format!("rates, one neighbour pass ({})", terms.join(", ")));
        if let Some(b) = &self.effects.buoyancy {
            s.push(if b.stratification > 0.0 {
                "buoyancy (b along the vertical, -w N^2)".to_string()
            } else {
                "buoyancy (b along the vertical)".to_string()
            });
        }
        if self.effects.sponge.is_some() {
            s.push(
                if self.effects.buoyancy.is_some() {
                    "sponge (relax w and b towards rest in the layer under the top)"
                } else {
                    "sponge (relax w towards rest in the layer under the top)"
                }
                .into(),
            );
        }
        let mut kick = "kick (half step)".to_string();
        if self.effects.body_force.is_some() {
            kick.push_str(" + body force");
        }
        s.push(kick);
        if self.effects.particle_shifting.is_some() {
            s.push("shift (Fickian particle shifting with Taylor correction)".into());
        }
        s.push("time-step control".into());
        s
    }
}
