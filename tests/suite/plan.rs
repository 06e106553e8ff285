//! The run plan follows from the effects: every shipped scene's stages, rates variant and arrays hold
//! exactly its effects, both backends run exactly the plan's stages, and an effect switched on but zero
//! gives the result of the scene without it.

use crate::common::*;
use plumesph::scene::Case;
use plumesph::step::resources::cpu_arrays;
use plumesph::step::terms::cpu_variant as cpu_rates_variant;
use plumesph::step::{Plan, Stage};
use toml::Value;

fn shipped_scenes() -> Vec<Case> {
    let mut paths: Vec<_> = std::fs::read_dir(case_path(""))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths.iter().map(|p| Case::load(p).unwrap_or_else(|e| panic!("{e}"))).collect()
}

#[test]
fn every_shipped_scene_plans_exactly_its_effects() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 14, "expected the verification and free-shear-flow scenes");
    for case in &scenes {
        let name = case.path.display().to_string();
        let plan = Plan::of(case);
        let stages = plan.describe(case).join("\n");
        let arrays: Vec<String> = cpu_arrays(case).iter().map(|a| a.name.clone()).collect();
        let arrays = arrays.join("\n");
        let variant = cpu_rates_variant(case);
        let e = &case.effects;
        let has = |text: &str, what: &str| text.contains(what);
        assert_eq!(has(&stages, "buoyancy (b"), e.buoyancy.is_some(), "{name}: buoyancy stage");
        assert_eq!(plan.contains(Stage::Buoyancy), e.buoyancy.is_some(), "{name}: buoyancy stage");
        assert_eq!(plan.contains(Stage::Inject), case.source.is_some(), "{name}: inject stage");
        assert_eq!(plan.contains(Stage::Remove), case.open_top, "{name}: remove stage");
        assert_eq!(plan.contains(Stage::Shift), e.particle_shifting.is_some(), "{name}: shift stage");
        assert_eq!(plan.contains(Stage::Sponge), e.sponge.is_some(), "{name}: sponge stage");
        let outlet = e.outlet.is_some();
        assert_eq!(plan.contains(Stage::Outlet) && plan.contains(Stage::OutletTransfer), outlet, "{name}: outlet");
        assert_eq!(plan.stages().len(), stages.lines().count(), "{name}: one line per stage");
        // The GPU step submits everything before control and then reads control's result back.
        assert_eq!(plan.stages().last(), Some(&Stage::Control), "{name}: control ends the step");
        assert_eq!(plan.stages().first(), Some(&Stage::KickDrift), "{name}: the step opens with the kick");
        assert_eq!(has(&arrays, "buoyancy:"), e.buoyancy.is_some(), "{name}: buoyancy storage");
        assert_eq!(has(&arrays, "tracer:"), e.tracer.is_some(), "{name}: tracer storage");
        assert_eq!(has(&stages, "inject"), case.source.is_some(), "{name}: inject stage");
        assert_eq!(has(&stages, "remove"), case.open_top, "{name}: remove stage");
        assert_eq!(has(&stages, "periodic wrap"), case.periodic.iter().any(|&p| p), "{name}: wrap");
        assert_eq!(has(&stages, "shift ("), e.particle_shifting.is_some(), "{name}: shift stage");
        assert_eq!(has(&arrays, "shifting gradients"), e.particle_shifting.is_some(), "{name}: shifting storage");
        assert_eq!(has(&variant, "VISC=true"), e.viscosity.is_some(), "{name}: viscous term");
        assert_eq!(has(&variant, "DDIFF=true"), e.density_diffusion.is_some(), "{name}: density diffusion");
        assert_eq!(has(&stages, "density diffusion"), e.density_diffusion.is_some(), "{name}: density diffusion");
        assert_eq!(has(&arrays, "rho - rho_H"), e.density_diffusion.is_some(), "{name}: density diffusion storage");
        let scalars = e.buoyancy.is_some() as usize + e.tracer.is_some() as usize;
        assert!(has(&variant, &format!("SCALARS={scalars}")), "{name}: diffused scalars in {variant}");
        // A jet pays nothing for buoyancy.
        if case.source.as_ref().is_some_and(|s| s.buoyancy == 0.0) && e.buoyancy.is_none() {
            assert!(!has(&stages, "buoyancy") && !has(&arrays, "buoyancy"), "{name}");
        }
    }
}

#[test]
fn buoyancy_switched_on_but_zero_changes_nothing() {
    // The jet with [effects.buoyancy] (N = 0, b0 = 0): the buoyancy stage adds exact zeros, its
    // diffusion of a zero field is zero, and the time-step limits are the same, so the run is the same
    // bit for bit (the tracer only moves to the second scalar slot).
    let dt = 3e-4;
    let plain = variant("jet_2d_quick.toml", &[("time.dt", Value::Float(dt))]);
    let mut table = toml::Table::new();
    table.insert("stratification".into(), Value::Float(0.0));
    let with =
        variant("jet_2d_quick.toml", &[("time.dt", Value::Float(dt)), ("effects.buoyancy", Value::Table(table))]);
    assert!(with.effects.buoyancy.is_some() && plain.effects.buoyancy.is_none());
    let mut a: plumesph::cpu::Solver<f64, 2> = solver(&plain);
    let mut b: plumesph::cpu::Solver<f64, 2> = solver(&with);
    for _ in 0..300 {
        a.advance(dt).unwrap();
        b.advance(dt).unwrap();
    }
    assert_eq!(a.state.pos, b.state.pos);
    assert_eq!(a.state.vel, b.state.vel);
    assert_eq!(a.state.rho, b.state.rho);
    let (ta, tb) = (a.scalars.tracer.unwrap(), b.scalars.tracer.unwrap());
    let tracer = |s: &plumesph::cpu::Solver<f64, 2>, k: usize| -> Vec<f64> {
        let ns = s.scalars.count();
        (0..s.len()).map(|i| s.state.scalars[i * ns + k]).collect()
    };
    assert_eq!(tracer(&a, ta), tracer(&b, tb));
    assert!(b.state.scalars.iter().skip(b.scalars.buoyancy.unwrap()).step_by(2).all(|&x| x == 0.0));
}

#[test]
fn savings_variant_switches_on_every_zeroable_effect_at_zero() {
    // `plumesph bench --savings` compares a scene with this variant: it must add each missing effect
    // at zero strength and leave the scene's own effects as they are.
    for case in shipped_scenes() {
        let all = plumesph::commands::savings::all_effects_on_but_zero(&case).unwrap();
        let (e, a) = (&case.effects, &all.effects);
        let name = case.path.display();
        assert!(a.buoyancy.is_some() && a.tracer.is_some() && a.viscosity.is_some(), "{name}");
        assert!(a.artificial_viscosity.is_some() && a.body_force.is_some(), "{name}");
        if e.buoyancy.is_none() {
            assert_eq!(a.buoyancy.as_ref().unwrap().stratification, 0.0, "{name}");
            assert!(case.source.as_ref().is_none_or(|s| s.buoyancy == 0.0), "{name}: b stays 0");
        }
        if e.viscosity.is_none() {
            assert_eq!(a.viscosity, Some(0.0), "{name}");
        }
        if e.artificial_viscosity.is_none() {
            assert_eq!(a.artificial_viscosity, Some((0.0, 0.0)), "{name}");
        }
        if let Some(g) = &e.body_force {
            assert_eq!(a.body_force.as_ref(), Some(g), "{name}: its own body force is kept");
        } else {
            assert!(a.body_force.as_ref().unwrap().iter().all(|&x| x == 0.0), "{name}");
        }
        assert_eq!(a.particle_shifting, e.particle_shifting, "{name}: shifting as the scene has it");
        assert!(Plan::of(&all).stages().len() >= Plan::of(&case).stages().len(), "{name}");
    }
}

#[test]
fn density_diffusion_is_planned_in_both_twins_and_sets_a_time_step_limit() {
    let mut t = toml::Table::new();
    t.insert("delta".into(), Value::Float(1.0));
    let case = variant("hydrostatic_2d.toml", &[("effects.density_diffusion", Value::Table(t))]);
    let stages = Plan::of(&case).describe(&case).join("\n");
    assert!(stages.contains("density diffusion (delta-SPH, hydrostatic correction)"), "{stages}");
    assert!(cpu_rates_variant(&case).contains("DDIFF=true"));
    assert!(cpu_arrays(&case).iter().any(|a| a.name.contains("rho - rho_H")));
    assert!(plumesph::step::resources::gpu_arrays(&case).iter().any(|a| a.name.contains("rho - rho_H")));
    assert!(plumesph::step::terms::rates_constants(&case).contains(&("DENSITY_DIFFUSION", 1.0)));
    assert!(plumesph::step::resources::eos_constants(&case).contains(&("DENSITY_DIFFUSION", 1.0)));
    let report = plumesph::step::resources::report(&case);
    assert!(report.contains("DENSITY_DIFFUSION=1") && report.contains("DDIFF=true"), "{report}");
    // delta = 1: 0.125 h / (delta c0) is below the acoustic 0.25 h / c0.
    let (dt, limit) = case.stable_dt(0.0, 0.0, case.rho0);
    assert_eq!(limit, plumesph::scene::DtLimit::DensityDiffusion);
    assert!((dt - 0.125 * case.h / case.c0).abs() < 1e-15);
    // Without it, nothing of it is planned.
    let plain = load("hydrostatic_2d.toml");
    assert!(plumesph::step::terms::rates_constants(&plain).contains(&("DENSITY_DIFFUSION", 0.0)));
    assert!(!Plan::of(&plain).describe(&plain).join("\n").contains("density diffusion"));
}

#[test]
fn the_kernel_gradient_correction_is_planned_in_both_twins_before_the_rates() {
    let case = variant("taylor_green_2d.toml", &[("effects.gradient_correction", Value::Table(toml::Table::new()))]);
    let plan = Plan::of(&case);
    let at = |s: Stage| plan.stages().iter().position(|&x| x == s);
    assert_eq!(at(Stage::Correction).map(|c| c + 1), at(Stage::Rates), "correction just before the rates");
    assert!(at(Stage::Eos) < at(Stage::Correction), "the volumes come from the eos stage's records");
    assert!(plan.start().any(|s| s == Stage::Correction), "the start's rates are corrected too");
    let stages = plan.describe(&case).join("\n");
    assert!(stages.contains("pressure (kernel gradient corrected, as continuity's)"), "{stages}");
    assert!(cpu_arrays(&case).iter().any(|a| a.name.contains("kernel gradient correction")));
    assert!(plumesph::step::resources::gpu_arrays(&case).iter().any(|a| a.name.contains("kernel gradient correction")));
    assert!(plumesph::step::terms::rates_constants(&case).contains(&("CORRECTION", 1.0)));
    assert!(plumesph::step::terms::rates_constants(&case).contains(&("CORRECT_CONTINUITY", 1.0)));
    // The pressure term alone.
    let mut alone = toml::Table::new();
    alone.insert("continuity".into(), Value::Boolean(false));
    let alone = variant("taylor_green_2d.toml", &[("effects.gradient_correction", Value::Table(alone))]);
    assert!(Plan::of(&alone).contains(Stage::Correction));
    assert!(plumesph::step::terms::rates_constants(&alone).contains(&("CORRECT_CONTINUITY", 0.0)));
    let stages = Plan::of(&alone).describe(&alone).join("\n");
    assert!(stages.contains("pressure (kernel gradient corrected)"), "{stages}");
    assert!(stages.contains("viscosity,") && !stages.contains("normalised"), "{stages}");
    assert!(plumesph::step::terms::rates_constants(&alone).contains(&("NORMALISED", 0.0)));
    // The normalised diffusion operator.
    let mut normalised = toml::Table::new();
    normalised.insert("laplacian".into(), Value::Boolean(true));
    let normalised = variant("taylor_green_2d.toml", &[("effects.gradient_correction", Value::Table(normalised))]);
    assert!(plumesph::step::terms::rates_constants(&normalised).contains(&("NORMALISED", 1.0)));
    let stages = Plan::of(&normalised).describe(&normalised).join("\n");
    assert!(stages.contains("viscosity (normalised Laplacian)"), "{stages}");
    assert!(case.effects.names().contains(&"gradient_correction"));
    // Without it, nothing of it is planned.
    let plain = load("taylor_green_2d.toml");
    assert!(!Plan::of(&plain).contains(Stage::Correction));
    assert!(plumesph::step::terms::rates_constants(&plain).contains(&("CORRECTION", 0.0)));
    assert!(!cpu_arrays(&plain).iter().any(|a| a.name.contains("kernel gradient correction")));
}

/// The stages a solver ran in one step, as its stage clock recorded them (in the order they first ran).
fn laps(clock: &plumesph::step::StageClock) -> Vec<&'static str> {
    clock.per_step().iter().map(|s| s.0).collect()
}

#[test]
fn both_backends_run_exactly_the_plan() {
    // Every shipped scene small enough for a test: one step with the stage clock on records each stage
    // that ran, in order; that list is the plan's. A stage the plan names but a solver skips, or one it
    // runs without the plan, fails here.
    let gpu = plumesph::gpu::GpuContext::new(None).map_err(|e| eprintln!("GPU TEST DID NOT RUN: {e:#}")).ok();
    let mut checked = 0;
    // Up to the quick 3-D stratified plume's 101 k particles (the only shipped 3-D stratified scene).
    for case in shipped_scenes().iter().filter(|c| c.particle_count() <= 110_000) {
        let name = case.path.display().to_string();
        let plan = Plan::of(case);
        macro_rules! check {
            ($d:literal) => {{
                let mut cpu: plumesph::cpu::Solver<f32, $d> = solver(case);
                assert_eq!(cpu.plan(), &plan, "{name}");
                cpu.clock.start();
                let dt = cpu.dt;
                cpu.advance(dt).unwrap();
                assert_eq!(laps(&cpu.clock), plan.names(), "{name}: CPU");
                if let Some(ctx) = &gpu {
                    let fresh: plumesph::cpu::Solver<f32, $d> = solver(case);
                    let mut g = plumesph::gpu::solver::GpuSolver::<$d>::from_cpu_until(ctx, &fresh, 10.0 * dt).unwrap();
                    g.clock.start();
                    g.advance(dt).unwrap().unwrap();
                    assert_eq!(laps(&g.clock), plan.names(), "{name}: GPU");
                }
            }};
        }
        match case.dimension {
            2 => check!(2),
            _ => check!(3),
        }
        checked += 1;
    }
    assert!(checked >= 11, "only {checked} scenes were small enough");
}

#[test]
fn a_solver_starts_with_the_plans_rate_stages() {
    // At t = 0 a solver evaluates the rates once: the plan's sorting and rate stages, then control,
    // in the order of a step, and nothing that moves particles.
    for name in ["jet_2d_quick.toml", "stratified_plume_2d_quick.toml", "taylor_green_2d.toml"] {
        let case = load(name);
        let plan = Plan::of(&case);
        let start: Vec<Stage> = plan.start().collect();
        assert_eq!(start.first(), Some(&Stage::Bin), "{name}");
        assert_eq!(start.last(), Some(&Stage::Control), "{name}");
        for moving in [Stage::KickDrift, Stage::Kick, Stage::Inject, Stage::Remove, Stage::Shift] {
            assert!(!start.contains(&moving), "{name}: {moving:?}");
        }
        let positions: Vec<usize> = start.iter().map(|s| plan.stages().iter().position(|p| p == s).unwrap()).collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{name}: in the step's order");
    }
}
