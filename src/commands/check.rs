//! `plumesph check`: what follows from a scene, before running it.

use crate::analyse::theory;
use crate::scene::{Case, Num};
use std::fmt::Write;

pub fn report(case: &Case) -> String {
    let mut s = String::new();
    let d = case.dimension;
    let (u, a) = case.initial_scales();
    let (dt, limit) = case.stable_dt(u, a, case.initial_max_density());
    let dt = case.fixed_dt.unwrap_or(dt);
    let _ = writeln!(s, "scene {}: valid", case.path.display());
    let inflow = case.inflow_count();
    let outlet = case.outlet_count();
    let _ = writeln!(
        s,
        "particles: {} ({} fluid, {} fixed base{}{})",
        case.particle_count(),
        case.fluid_count() - outlet,
        case.base_count() - inflow,
        if inflow > 0 { format!(", {inflow} in the inflow buffer") } else { String::new() },
        if outlet > 0 { format!(", {outlet} in the outlet buffer") } else { String::new() }
    );
    let _ = writeln!(
        s,
        "dimension {d}, dx = {}, h = {} (h/dx = {}), kernel {}",
        Num(case.dx),
        Num(case.h),
        case.h / case.dx,
        case.kernel.name()
    );
    let _ = writeln!(s, "sound speed c0 = {}, reference density {}", Num(case.c0), Num(case.rho0));
    if let Some(src) = &case.source {
        let a = src.area();
        let (q, m, f) = (a * src.velocity, a * src.velocity * src.velocity, a * src.velocity * src.buoyancy);
        let _ = writeln!(
            s,
            "source: {} of width {} at {:?}, w0 = {}, b0 = {}; Q0 = {q:.4e}, M0 = {m:.4e}, F0 = {f:.4e} (top-hat, no pi); {:.4e} particles per unit time",
            if d == 2 { "slot" } else { "disc" },
            Num(src.width),
            src.centre,
            Num(src.velocity),
            Num(src.buoyancy),
            (inflow / case.base_layers.max(1)) as f64 * src.velocity / case.dx
        );
        if let Some(note) = src.resolution_note(d, case.dx) {
            let _ = writeln!(s, "{note}");
        }
    }
    if let Some(nu) = case.effects.viscosity {
        match case.entrainment {
            Some(alpha) => match &case.effects.eddy_profile {
                None => {
                    let _ = writeln!(s, "eddy viscosity nu_T = {nu:.4e} from entrainment alpha = {alpha}");
                }
                Some(p) if p.is_potential_core() => {
                    let core = p.z_virtual * (p.cap - 1.0);
                    let _ = writeln!(
                        s,
                        "eddy viscosity nu_T(z) = {:.4e} from entrainment alpha = {alpha} above the potential core, growing linearly to it from {nu:.4e} at the source over the core's {} (z above the source)",
                        nu * p.cap,
                        Num(core)
                    );
                }
                Some(p) => {
                    let top = case.hi[d - 1];
                    let _ = writeln!(
                        s,
                        "eddy viscosity nu_T(z) = {nu:.4e} ((z + z_v)/z_v)^{} (self-similar, z above the source, virtual origin z_v = {:.4}) from entrainment alpha = {alpha}: {:.4e} at the top",
                        match p.exponent {
                            e if e == 0.5 => "(1/2)".to_string(),
                            e if e == 2.0 / 3.0 => "(2/3)".to_string(),
                            e => format!("{}", Num(e)),
                        },
                        Num(p.z_virtual),
                        nu * p.factor(top)
                    );
                    if case.source.as_ref().is_some_and(|src| src.buoyancy < 0.0) {
                        let _ = writeln!(
                            s,
                            "note: the source is dense (buoyancy < 0): the self-similar profile is the plume's for |F0|, a scale for the falling fluid, not a fountain's similarity solution"
                        );
                    }
                }
            },
            None => {
                let _ = writeln!(s, "viscosity nu = {nu:.4e}");
            }
        }
        // What the model's alpha means in the measures experiments report (a Gaussian fitted to w_c and
        // b_1/2): the round flows' eddy-viscosity profiles put 40 % of Q outside that core.
        if let (Some(alpha), Some(model)) = (case.entrainment, theory::model_similarity(case)) {
            let _ = writeln!(
                s,
                "the similarity solution of this eddy viscosity, as experiments measure a flow: Gaussian-core alpha {:.3}, d b_1/2/dz {:.3} (for the model's alpha {alpha}; docs/physics.md, \"What the model's alpha measures\")",
                model.gaussian_alpha * alpha,
                model.half_width_spreading * alpha
            );
        }
    }
    if let Some(sp) = &case.effects.sponge {
        let _ = writeln!(
            s,
            "sponge: the top {} of the domain (from {}), relaxation rate up to {}/time at the top",
            Num(sp.thickness),
            Num(case.hi[d - 1] - sp.thickness),
            Num(sp.rate)
        );
    }
    if let Some(dd) = &case.effects.density_diffusion {
        let _ = writeln!(
            s,
            "density diffusion: delta = {}, diffusivity delta h c0 = {:.4e}, {}",
            dd.delta,
            dd.delta * case.h * case.c0,
            if dd.hydrostatic {
                "of rho - rho_H (hydrostatic correction)"
            } else {
                "of rho (no hydrostatic correction)"
            }
        );
    }
    let _ = writeln!(
        s,
        // From the scene's scales (the source's buoyancy counted as an acceleration everywhere); the
        // run's first step comes from the particles' actual speeds and accelerations.
        "time step: {dt:.4e} at the start (estimated from the scene's scales; the run's own follows from its particles), set by {}{}",
        if case.fixed_dt.is_some() { "time.dt (limit " } else { "" },
        if case.fixed_dt.is_some() { format!("{limit:?})") } else { limit.name().to_string() }
    );
    let steps = (case.t_end / dt).ceil();
    // Num: a scene in small units reads 2e-8, not 0.00000002.
    let _ = writeln!(
        s,
        "end time {} (about {steps:.0} steps), snapshots every {}",
        Num(case.t_end),
        Num(case.snapshot_interval)
    );
    if let Some(period) = case.column_sound_period() {
        let _ = writeln!(s, "column sound mode: period {period:.4} (4 H/c0, a quarter wave from the base to the top)");
    }
    if let Some(note) = case.sound_mode_note() {
        let _ = writeln!(s, "{note}");
    }
    let mb = |b: usize| b as f64 / (1024.0 * 1024.0);
    let _ = writeln!(
        s,
        "memory: {:.1} MiB in f64 ({} B/particle), {:.1} MiB in f32",
        mb(crate::step::resources::cpu_memory(case, 8)),
        crate::step::resources::cpu_bytes_per_particle(case, 8),
        mb(crate::step::resources::cpu_memory(case, 4))
    );
    if let Some(free) = crate::run::available_memory() {
        if crate::step::resources::cpu_memory(case, 4) >= free {
            let _ = writeln!(s, "warning: this machine has {:.1} MiB available: too little to run it here", mb(free));
        }
    }
    // A run refuses these before it starts (run::make_solver); `check` says so ahead of it.
    if let Err(why) = case.check_precision(4) {
        let _ = writeln!(s, "warning: cannot run in f32 (the GPU path, --precision f32): {why}");
    }
    let _ = writeln!(s, "stages per step:");
    for (i, st) in crate::step::Plan::of(case).describe(case).iter().enumerate() {
        let _ = writeln!(s, "  {}. {st}", i + 1);
    }
    s
}
