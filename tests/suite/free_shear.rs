//! The free-shear-flow model on the CPU path: the source injects at its set rate, injected minus
//! removed is the change in particle count, the tracer is conserved, a resting stratified ambient
//! stays at rest, and no fluid passes below the base.

use crate::common::*;
use plumesph::cpu::Solver;
use plumesph::init::initial_particles;
use plumesph::scene::{Case, remove_key};
use plumesph::step::{FLUID, INFLOW, OUTLET};
use toml::Value;

fn case_from(name: &str, text: String) -> Case {
    Case::from_text(&case_path(name), &text).unwrap_or_else(|e| panic!("{e}"))
}

/// The quick 2-D jet with a fixed time step (so crossing times are known exactly).
fn jet(dt: f64, overrides: &[(&str, Value)]) -> Case {
    let mut all = vec![("time.dt", Value::Float(dt))];
    all.extend(overrides.iter().cloned());
    variant("jet_2d_quick.toml", &all)
}

#[test]
fn injection_rate_is_exact_and_counts_balance() {
    let dt = 2.5e-4;
    let case = jet(dt, &[]);
    let mut s: Solver<f64, 2> = solver(&case);
    let n0 = s.len();
    let columns = s.state.kind.iter().filter(|&&k| k == INFLOW).count() / case.base_layers;
    let src = case.source.as_ref().unwrap();
    assert_eq!(columns, (src.width / case.dx).round() as usize, "lattice columns in the slot");
    let buffer = s.state.kind.iter().filter(|&&k| k == INFLOW).count();
    // The top inflow row starts dx/2 below the base top, so a column injects at t = (k + 1/2) dx/w0.
    // 1001 steps end at t = 0.25025 s: 0.25025 w0/dx = 20.02 rows, off any crossing by 0.02 dx.
    let steps = 1001;
    for _ in 0..steps {
        s.advance(dt).unwrap();
        assert_eq!(s.len() as i64 - n0 as i64, s.injected as i64 + s.entered as i64 - s.removed as i64);
        assert_eq!(s.state.kind.iter().filter(|&&k| k == INFLOW).count(), buffer, "the buffer keeps its size");
    }
    let t = steps as f64 * dt;
    let rows = (t * src.velocity / case.dx - 0.5).floor() as u64 + 1;
    assert_eq!(s.injected, rows * columns as u64, "injected after t = {t}");
    // Ids stay unique.
    let mut ids = s.state.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), s.len());
}

/// The source injects through the base's lattice columns inside the slot or disc, so the fluxes a run
/// has are those of the resolved area (columns x dx^(d-1)), which `Source::area` returns and the eddy
/// viscosity and the analysis use. Checked against the inflow buffer that `init` builds: a slot 4 and
/// 6 spacings wide centred between two sites (no note); 3 wide centred there, whose edge sites count
/// (4 columns, +33 %, the note says to centre it on a site); 2.8 wide (2 columns, -29 %); and the 3-D
/// disc 6 spacings across (32 sites against 9 pi = 28.3: +13 %).
#[test]
fn the_source_injects_through_the_lattice_columns_it_covers() {
    let cases = [
        ("jet_2d_quick.toml", 0.0125, 4, false),
        ("jet_2d_quick.toml", 0.05 / 6.0, 6, false),
        ("jet_2d_quick.toml", 1.0 / 60.0, 4, true),
        ("jet_2d_quick.toml", 1.0 / 56.0, 2, true),
        ("plume_3d_quick.toml", 0.02, 32, true),
    ];
    for (name, dx, columns, noted) in cases {
        let case = variant(name, &[("particles.spacing", Value::Float(dx))]);
        let src = case.source.as_ref().unwrap();
        let d = case.dimension;
        let buffer = match d {
            2 => initial_particles::<f64, 2>(&case).kind.iter().filter(|&&k| k == INFLOW).count(),
            _ => initial_particles::<f64, 3>(&case).kind.iter().filter(|&&k| k == INFLOW).count(),
        };
        assert_eq!(buffer, src.columns * case.base_layers, "{name} at dx = {dx}: the buffer is the counted columns");
        assert_eq!(src.columns, columns, "{name} at dx = {dx}");
        let covered = columns as f64 * dx.powi(d as i32 - 1);
        let area = if d == 2 { covered } else { covered / std::f64::consts::PI };
        assert!((src.area() / area - 1.0).abs() < 1e-12, "{name} at dx = {dx}: area {}", src.area());
        let note = src.resolution_note(d, dx);
        assert_eq!(note.is_some(), noted, "{name} at dx = {dx}: {note:?}");
        if columns == 4 && noted {
            assert!(note.unwrap().contains("on a site"), "a slot 3 spacings wide is told to sit on a site");
        }
    }
    // Centred on a site, the slot 3 spacings wide holds its 3 columns.
    let on_site = variant(
        "jet_2d_quick.toml",
        &[
            ("particles.spacing", Value::Float(1.0 / 60.0)),
            ("source.centre", Value::Array(vec![Value::Float(90.5 / 60.0)])),
        ],
    );
    assert_eq!(on_site.source.as_ref().unwrap().columns, 3);
    // The eddy viscosity of the 2-columns slot is that of the flux it injects, Q0 = 2 dx w0.
    let coarse = variant(
        "jet_2d_quick.toml",
        &[
            ("particles.spacing", Value::Float(1.0 / 56.0)),
            ("effects.viscosity.profile", Value::String("self_similar".into())),
        ],
    );
    let src = coarse.source.as_ref().unwrap();
    let q0 = 2.0 / 56.0 * src.velocity;
    let nu0 = coarse.effects.viscosity.unwrap();
    assert!((nu0 / (coarse.entrainment.unwrap() * q0 / 6.0) - 1.0).abs() < 1e-12, "nu_T at the source {nu0}");
}

#[test]
fn tracer_is_conserved_without_diffusion() {
    let dt = 2.5e-4;
    let case = jet(dt, &[("effects.tracer.diffusivity", Value::Float(0.0))]);
    let mut s: Solver<f64, 2> = solver(&case);
    let ns = s.scalars.count();
    let c = s.scalars.tracer.unwrap();
    for _ in 0..600 {
        s.advance(dt).unwrap();
    }
    // Each injected particle carries tracer 1; the top removes only ambient fluid this early. Without
    // diffusion nothing else changes a tracer value, so the fluid holding tracer is exactly the injected.
    assert!(s.injected > 0);
    assert!(s.state.scalars.iter().all(|&x| x == 0.0 || x == 1.0), "without diffusion the tracer stays 0 or 1");
    let marked = (0..s.len()).filter(|&i| s.state.kind[i] == FLUID && s.state.scalars[i * ns + c] == 1.0).count();
    assert_eq!(marked as u64, s.injected);
}

#[test]
fn scalar_diffusion_conserves_the_scalar_among_fluid_particles() {
    // A periodic box of fluid only, with a random tracer: the pairwise diffusion terms are antisymmetric,
    // so sum_i m_i Dc_i/Dt vanishes to round-off (against the scale sum_i m_i |Dc_i/Dt|).
    let text = std::fs::read_to_string(case_path("taylor_green_2d.toml")).unwrap();
    let text = plumesph::scene::override_key(&text, "effects.tracer.diffusivity", Value::Float(0.05)).unwrap();
    let text = plumesph::scene::override_key(&text, "particles.fill.perturbation", Value::Float(0.2)).unwrap();
    let case = case_from("taylor_green_2d.toml", text);
    let mut p = initial_particles::<f64, 2>(&case);
    let mut state = 12345u64;
    for x in p.scalars.iter_mut() {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *x = (state >> 11) as f64 / (1u64 << 53) as f64;
    }
    let s = Solver::<f64, 2>::new(&case, p).unwrap();
    let (sum, scale) = (0..s.len()).fold((0.0, 0.0), |(a, b), i| {
        let r = s.state.mass[i] * s.rates.dscalar[i];
        (a + r, b + r.abs())
    });
    assert!(scale > 0.0);
    assert!(sum.abs() <= 1e-12 * scale, "sum m Dc/Dt = {sum:e}, scale {scale:e}");
}

/// The quick stratified scene without its source: a resting, stratified ambient over the base.
fn resting_stratified(n: f64) -> Case {
    let path = case_path("stratified_plume_2d_quick.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for key in ["source", "effects.viscosity"] {
        text = remove_key(&text, key).unwrap();
    }
    text = plumesph::scene::override_key(&text, "effects.viscosity.nu", Value::Float(1e-3)).unwrap();
    text = plumesph::scene::override_key(&text, "effects.buoyancy.stratification", Value::Float(n)).unwrap();
    case_from("stratified_plume_2d_quick.toml", text)
}

#[test]
fn resting_stratified_ambient_stays_at_rest() {
    // The -w N^2 term must not create motion: with b = 0 and w = 0 the ambient is in equilibrium. The
    // only motion is the column's acoustic settling on its base, which the strong stratification must not
    // amplify: compare with the same column unstratified.
    let steps = 1500;
    let speed = |n: f64| {
        let case = resting_stratified(n);
        let mut s: Solver<f64, 2> = solver(&case);
        let mut max_speed: f64 = 0.0;
        let mut max_b: f64 = 0.0;
        for _ in 0..steps {
            s.advance(s.dt).unwrap();
            max_speed = max_speed.max(max_fluid_speed(&s));
        }
        let ns = s.scalars.count();
        for i in 0..s.len() {
            max_b = max_b.max(s.state.scalars[i * ns].abs());
        }
        (max_speed, max_b, case.c0)
    };
    let (u_strat, b_strat, c0) = speed(1.5);
    let (u_plain, _, _) = speed(0.0);
    assert!(u_strat < 2e-3 * c0, "stratified ambient moved: {u_strat:e} (c0 = {c0})");
    assert!(u_strat <= 1.1 * u_plain + 1e-12, "stratification amplified the motion: {u_strat:e} vs {u_plain:e}");
    // b = -N^2 (vertical displacement): the settling displaces particles far less than dx.
    assert!(b_strat < 1.5 * 1.5 * 0.1 * 0.0125, "buoyancy of the resting ambient grew to {b_strat:e}");
}

#[test]
fn no_fluid_passes_below_the_base() {
    let case = jet(3e-4, &[]);
    let mut s: Solver<f32, 2> = solver(&case);
    let base_top = case.lo[1] as f32;
    let mut lowest = f32::MAX;
    for _ in 0..1500 {
        s.advance(3e-4).unwrap();
        for i in 0..s.len() {
            if s.state.kind[i] == FLUID {
                lowest = lowest.min(s.state.pos[i][1]);
            }
        }
    }
    // Fluid may sit a fraction of dx into the base's kernel range but never reaches its first layer.
    assert!(lowest > base_top - 0.5 * case.dx as f32, "fluid reached {lowest} (base top {base_top})");
}

/// Densities of the fixed base and the inflow buffer after `steps` steps of `dt`: the largest
/// |rho/rho_ambient - 1| of the base (the ambient's hydrostatic density at the particle's height), and
/// of the buffer against the ambient's raised by the base's excess that the last step used.
fn base_and_buffer_deviation<const D: usize>(case: &Case, dt: f64, steps: usize) -> (f64, f64) {
    let mut s: Solver<f64, D> = solver(case);
    let mut excess = 0.0;
    for _ in 0..steps {
        excess = s.base_excess().unwrap();
        s.advance(dt).unwrap();
    }
    let ambient = plumesph::cpu::ambient::AmbientDensity::new(case);
    let (mut fixed, mut inflow) = (0.0f64, 0.0f64);
    for i in 0..s.len() {
        let rho_a = ambient.at(s.state.pos[i][D - 1]);
        match s.state.kind[i] {
            FLUID => {}
            INFLOW => inflow = inflow.max(((s.state.rho[i] - excess) / rho_a - 1.0).abs()),
            _ => fixed = fixed.max((s.state.rho[i] / rho_a - 1.0).abs()),
        }
    }
    (fixed, inflow)
}

#[test]
fn base_beside_the_inflow_buffer_keeps_its_density() {
    // Counting the buffer's motion past the base in the base's continuity sum, where the base's floor
    // cuts the kernel, made the base beside the buffer's bottom expand at a constant rate: the 2-D quick
    // jet's base reached rho = -2.9 by t = 0.5 and the 3-D quick jet stopped at t = 0.35 (docs/validation.md).
    // Now the base responds to the fluid only by a few per cent and the buffer carries the ambient's density,
    // raised by the base's mean excess.
    let (fixed, inflow) = base_and_buffer_deviation::<2>(&jet(3e-4, &[]), 3e-4, 1500);
    assert!(fixed < 0.05, "2-D: a base particle's density is {:.1} % from the ambient's", 100.0 * fixed);
    assert!(
        inflow < 1e-12,
        "2-D: an inflow particle's density is {inflow:e} from the ambient's plus the base's excess"
    );
    // A small 3-D jet with the quick scene's 3-layer base (2h deep), to t = 0.3.
    let case = variant(
        "jet_3d_quick.toml",
        &[
            ("domain.max", Value::Array(vec![Value::Float(0.32), Value::Float(0.32), Value::Float(0.3)])),
            ("source.centre", Value::Array(vec![Value::Float(0.16), Value::Float(0.16)])),
            ("time.dt", Value::Float(5e-4)),
        ],
    );
    let (fixed, inflow) = base_and_buffer_deviation::<3>(&case, 5e-4, 600);
    assert!(fixed < 0.05, "3-D: a base particle's density is {:.1} % from the ambient's", 100.0 * fixed);
    assert!(
        inflow < 1e-12,
        "3-D: an inflow particle's density is {inflow:e} from the ambient's plus the base's excess"
    );
}

#[test]
fn self_similar_eddy_viscosity_is_the_similarity_solutions() {
    // Planar jet (Goertler): nu_T(z) = alpha Q(z) / 6 with Q = 2 (alpha M0 (z + z_v))^(1/2), z_v = W/(4 alpha),
    // so that Q(0) = Q0. Line plume (Schmidt): nu_T = c alpha Q(z), Q = (2 alpha)^(2/3) F0^(1/3) (z + z_v).
    let profile = ("effects.viscosity.profile", Value::String("self_similar".into()));
    let jet = variant("jet_2d_quick.toml", &[profile.clone()]);
    let src = jet.source.as_ref().unwrap();
    let alpha = jet.entrainment.unwrap();
    let (q0, m0) = (src.width * src.velocity, src.width * src.velocity * src.velocity);
    let p = jet.effects.eddy_profile.unwrap();
    for z in [0.0, 0.1, 0.5, 1.2] {
        let q = 2.0 * (alpha * m0 * (z + src.width / (4.0 * alpha))).sqrt();
        let nu = jet.effects.viscosity.unwrap() * p.factor(jet.lo[1] + z);
        assert!((nu / (alpha * q / 6.0) - 1.0).abs() < 1e-12, "jet at z = {z}: nu {nu}");
        if z == 0.0 {
            assert!((q / q0 - 1.0).abs() < 1e-12, "the virtual origin gives Q0 at the source");
        }
    }
    assert_eq!(p.factor(jet.lo[1] - 0.03), 1.0, "below the source phi = 1");
    let plume = variant("plume_2d_quick.toml", &[profile.clone()]);
    let src = plume.source.as_ref().unwrap();
    let alpha = plume.entrainment.unwrap();
    let f0 = src.width * src.velocity * src.buoyancy;
    let p = plume.effects.eddy_profile.unwrap();
    let c = plumesph::scene::planar_plume_coefficient(1.0);
    for z in [0.0, 0.3, 1.0] {
        let q = (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt() * (z + p.z_virtual);
        let nu = plume.effects.viscosity.unwrap() * p.factor(plume.lo[1] + z);
        assert!((nu / (c * alpha * q) - 1.0).abs() < 1e-12, "plume at z = {z}");
    }
    assert!((plume.effects.viscosity.unwrap() / (c * alpha * src.width * src.velocity) - 1.0).abs() < 1e-12);
    // Diffusivities derived from nu follow the profile; the viscous time-step limit uses the top's nu.
    assert!(plume.effects.buoyancy.as_ref().unwrap().follows_viscosity);
    let (dt, _) = plume.stable_dt(0.0, 0.0, plume.rho0);
    let nu_top = plume.effects.viscosity.unwrap() * p.factor(plume.hi[1]);
    assert!(dt <= 0.125 * plume.h * plume.h / nu_top * (1.0 + 1e-12));
}

#[test]
fn height_dependent_viscosity_conserves_momentum_and_scales_the_viscous_force() {
    // The pair form nu_ij = nu0 (phi_i + phi_j)/2 keeps the viscous pair terms antisymmetric: with the
    // fluid at rho0 (no pressure, no gravity) and moving only well above the base (so no fixed or inflow
    // particle takes part), the fluid's total force is zero to round-off. And the force on the fluid at
    // height z is phi(z) times the constant-nu0 one, phi varying little across a kernel.
    let make = |profile: &str| {
        let path = case_path("jet_2d_quick.toml");
        let mut text = std::fs::read_to_string(&path).unwrap();
        text = remove_key(&text, "initial").unwrap();
        text = remove_key(&text, "effects.body_force").unwrap();
        // Nor any outlet particle (they take no forces, so the fluid's forces on them would go unpaired).
        text = remove_key(&text, "effects.outlet").unwrap();
        text =
            plumesph::scene::override_key(&text, "effects.viscosity.profile", Value::String(profile.into())).unwrap();
        if profile == "constant" {
            // The self-similar profile's nu at the source, as a constant.
            let nu0 =
                variant("jet_2d_quick.toml", &[("effects.viscosity.profile", Value::String("self_similar".into()))])
                    .effects
                    .viscosity
                    .unwrap();
            text = remove_key(&text, "effects.viscosity").unwrap();
            text = plumesph::scene::override_key(&text, "effects.viscosity.nu", Value::Float(nu0)).unwrap();
        }
        case_from("jet_2d_quick.toml", text)
    };
    // Accelerations by particle id for a velocity field given at each fluid particle above z_min.
    let forces = |case: &Case, field: &mut dyn FnMut([f64; 2]) -> [f64; 2]| {
        let mut p = initial_particles::<f64, 2>(case);
        let z_min = case.lo[1] + 4.0 * case.h;
        for i in 0..p.len() {
            p.vel[i] = if p.kind[i] == FLUID && p.pos[i][1] > z_min { field(p.pos[i]) } else { [0.0, 0.0] };
        }
        let s = Solver::<f64, 2>::new(case, p).unwrap();
        let mut by_id = vec![([0.0; 2], 0.0, 0u8); s.len()];
        for i in 0..s.len() {
            by_id[s.state.id[i] as usize] = (s.rates.acc[i], s.state.pos[i][1], s.state.kind[i]);
        }
        let total: [f64; 2] = std::array::from_fn(|k| (0..s.len()).map(|i| s.state.mass[i] * s.rates.acc[i][k]).sum());
        let scale: f64 = (0..s.len()).map(|i| s.state.mass[i] * s.rates.acc[i][0].abs()).sum();
        (by_id, total, scale)
    };
    let varying = make("self_similar");
    let mut state = 99u64;
    let mut random = |_: [f64; 2]| -> [f64; 2] {
        std::array::from_fn(|_| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
    };
    let (_, total, scale) = forces(&varying, &mut random);
    assert!(scale > 0.0);
    assert!(total[0].abs() < 1e-12 * scale && total[1].abs() < 1e-12 * scale, "total force {total:?}, scale {scale:e}");
    // A horizontal shear u = sin(2 pi x / L): div(nu grad u) = nu(z) u'' exactly, as nu depends on z only.
    let length = varying.hi[0] - varying.lo[0];
    let mut shear = |x: [f64; 2]| [(std::f64::consts::TAU * x[0] / length).sin(), 0.0];
    let (a, _, _) = forces(&varying, &mut shear);
    let (b, _, _) = forces(&make("constant"), &mut shear);
    let p = varying.effects.eddy_profile.unwrap();
    let z_compared = varying.lo[1] + 6.5 * varying.h;
    let largest = b.iter().filter(|(_, z, _)| *z > z_compared).map(|(acc, _, _)| acc[0].abs()).fold(0.0, f64::max);
    let (mut worst, mut count) = (0.0f64, 0);
    for ((acc, z, kind), (acc0, _, _)) in a.iter().zip(&b) {
        // Fluid whose whole kernel moves (the resting layer over the base 2h away) and whose force is
        // not near a zero of u''.
        if *kind == FLUID && *z > z_compared && acc0[0].abs() > 0.3 * largest {
            worst = worst.max((acc[0] / (acc0[0] * p.factor(*z)) - 1.0).abs());
            count += 1;
        }
    }
    assert!(count > 1000, "{count} particles compared (largest {largest:e})");
    assert!(worst < 0.02, "viscous force against phi(z) x the constant-nu0 one: off by {:.2} %", 100.0 * worst);
}

#[test]
fn sponge_relaxes_velocity_and_buoyancy_in_its_layer_only() {
    // The quick plume with the fluid moving at a uniform velocity and buoyancy: with a sponge, the
    // vertical acceleration and the buoyancy rate of each fluid particle change by exactly -s(z) w and
    // -s(z) b, s = rate (depth into the layer / thickness)^2, and not at all below the layer; the
    // horizontal acceleration does not change.
    let (thickness, rate) = (0.3, 8.0);
    // The shipped quick plume has an outlet under its top, which a sponge replaces (both are refused):
    // the plain scene is it without either.
    let path = case_path("plume_2d_quick.toml");
    let mut table: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    table["effects"].as_table_mut().unwrap().remove("outlet");
    let plain = Case::from_text(&path, &toml::to_string(&table).unwrap()).unwrap();
    assert!(plain.effects.sponge.is_none() && plain.effects.outlet.is_none());
    let mut sponge = toml::Table::new();
    sponge.insert("thickness".into(), Value::Float(thickness));
    sponge.insert("rate".into(), Value::Float(rate));
    table["effects"].as_table_mut().unwrap().insert("sponge".into(), Value::Table(sponge));
    let damped = Case::from_text(&path, &toml::to_string(&table).unwrap()).unwrap_or_else(|e| panic!("{e}"));
    assert!(plumesph::step::Plan::of(&damped).contains(plumesph::step::Stage::Sponge));
    let (u, b) = ([0.1, 0.3], 0.2);
    let run = |case: &Case| {
        let mut p = initial_particles::<f64, 2>(case);
        let ns = p.scalar_count;
        for i in 0..p.len() {
            if p.kind[i] == FLUID {
                p.vel[i] = u;
                p.scalars[i * ns] = b;
            }
        }
        let s = Solver::<f64, 2>::new(case, p).unwrap();
        let mut by_id = vec![([0.0; 2], 0.0, 0.0, 0u8); s.len()];
        for i in 0..s.len() {
            by_id[s.state.id[i] as usize] =
                (s.rates.acc[i], s.rates.dscalar[i * ns], s.state.pos[i][1], s.state.kind[i]);
        }
        by_id
    };
    let (a, b_rates) = (run(&plain), run(&damped));
    let bottom = damped.hi[1] - thickness;
    let mut inside = 0;
    for ((acc0, db0, z, kind), (acc1, db1, _, _)) in a.iter().zip(&b_rates) {
        let depth = ((z - bottom) / thickness).max(0.0);
        let s = if *kind == FLUID { rate * depth * depth } else { 0.0 };
        inside += (s > 0.0) as usize;
        assert!((acc1[0] - acc0[0]).abs() < 1e-9, "z = {z}: horizontal acceleration {acc1:?} against {acc0:?}");
        assert!(
            (acc1[1] - acc0[1] + s * u[1]).abs() < 1e-9,
            "z = {z}: vertical acceleration {acc1:?} against {acc0:?}"
        );
        assert!((db1 - db0 + s * b).abs() < 1e-9, "z = {z}: buoyancy rate {db1} against {db0}");
    }
    assert!(inside > 1000, "{inside} particles in the layer");
    // The time step resolves the relaxation.
    assert!(damped.stable_dt(0.0, 0.0, damped.rho0).0 <= 0.5 / rate);
}

/// The inflow buffer stands at the pressure of the base around it: a base loaded above the ambient at
/// rest (its densities raised by 0.01 rho0, as a lifted stratified ambient loads it) raises the buffer's
/// density by the top layer's mean excess, measured at the end of a step and used by the next one.
#[test]
fn the_inflow_buffer_follows_the_base_s_pressure() {
    let dt = 2.5e-4;
    let case = jet(dt, &[]);
    let ambient = plumesph::cpu::ambient::AmbientDensity::new(&case);
    let mut s: Solver<f64, 2> = solver(&case);
    let raise = 0.01 * case.rho0;
    for i in 0..s.len() {
        if s.state.kind[i] == plumesph::step::FIXED {
            s.state.rho[i] += raise;
        }
    }
    s.advance(dt).unwrap();
    let excess = s.base_excess().unwrap();
    // One step's continuity moves the base's density by |drho/dt| dt, far below the raise.
    assert!((excess - raise).abs() < 0.05 * raise, "excess {excess} after raising the base by {raise}");
    s.advance(dt).unwrap();
    let mut checked = 0;
    for i in 0..s.len() {
        if s.state.kind[i] == INFLOW {
            let z = s.state.pos[i][1];
            let got = s.state.rho[i] - ambient.at(z);
            assert!((got - excess).abs() < 1e-12, "inflow particle at z = {z}: {got} over the ambient, not {excess}");
            checked += 1;
        }
    }
    assert!(checked > 0);
}

/// The quick 2-D jet with an outlet of four layers under its open top.
fn jet_with_outlet() -> Case {
    variant("jet_2d_quick.toml", &[("effects.outlet.layers", Value::Integer(4))])
}

/// A divergence-free shear u = (u0, w0 sin kx) across the periodic box: up on one half, down on the other.
fn shear(case: &Case, u0: f64, w0: f64) -> impl Fn(f64) -> [f64; 2] {
    let k = 2.0 * std::f64::consts::PI / (case.hi[0] - case.lo[0]);
    move |x| [u0, w0 * (k * x).sin()]
}

#[test]
fn the_outlet_takes_the_fluid_velocity_below_it() {
    let case = jet_with_outlet();
    let (u0, w0) = (0.05, 0.2);
    let field = shear(&case, u0, w0);
    let mut p = initial_particles::<f64, 2>(&case);
    for i in 0..p.len() {
        if p.kind[i] == FLUID {
            p.vel[i] = field(p.pos[i][0]);
        }
    }
    let s = Solver::<f64, 2>::new(&case, p).unwrap();
    let ambient = plumesph::cpu::ambient::AmbientDensity::new(&case);
    // Shepard's sum reproduces a constant to round-off; for sin kx its error is w0 (1 - <cos k r_x>),
    // below w0 k^2 (2h)^2 / 2 since no neighbour is further than the support 2h. Every particle on one
    // vertical line of the outlet gets the same velocity (it samples the same point).
    let k = 2.0 * std::f64::consts::PI / (case.hi[0] - case.lo[0]);
    let bound = w0 * k * k * 4.0 * case.h * case.h / 2.0;
    let mut checked = 0;
    for i in (0..s.len()).filter(|&i| s.state.kind[i] == OUTLET) {
        let (x, u) = (s.state.pos[i], s.state.vel[i]);
        let want = field(x[0]);
        assert!((u[0] - u0).abs() < 1e-12, "outlet particle at {x:?}: u = {} against {u0}", u[0]);
        assert!(
            (u[1] - want[1]).abs() < bound,
            "outlet particle at {x:?}: w = {} against {} (bound {bound:e})",
            u[1],
            want[1]
        );
        assert!((s.state.rho[i] - ambient.at(x[1])).abs() < 1e-14, "outlet density is the ambient's");
        checked += 1;
    }
    let columns = ((case.hi[0] - case.lo[0]) / case.dx).round() as usize;
    assert_eq!(checked, 4 * columns, "four layers of outlet particles");
    // One vertical line, one velocity: the lattice's outlet particles at one x agree bit for bit.
    let mut by_line: std::collections::HashMap<u64, [f64; 2]> = Default::default();
    for i in (0..s.len()).filter(|&i| s.state.kind[i] == OUTLET) {
        let u = *by_line.entry(s.state.pos[i][0].to_bits()).or_insert(s.state.vel[i]);
        assert_eq!(u, s.state.vel[i], "outlet particles on the line x = {} differ", s.state.pos[i][0]);
    }
    assert_eq!(by_line.len(), columns);
}

#[test]
fn the_outlet_lets_flow_out_and_in_with_exact_balances() {
    let case = jet_with_outlet();
    let field = shear(&case, 0.0, 0.2);
    let mut p = initial_particles::<f64, 2>(&case);
    let (ns, c) = (p.scalar_count, plumesph::step::Scalars::of(&case).tracer.unwrap());
    for i in 0..p.len() {
        if p.kind[i] == FLUID || p.kind[i] == OUTLET {
            p.vel[i] = field(p.pos[i][0]);
            // Tracer 1 everywhere: the outlet must hand ambient fluid (tracer 0) to the box where it
            // comes down, and let the box's fluid (tracer 1) out where it rises.
            p.scalars[i * ns + c] = 1.0;
        }
    }
    let mut s = Solver::<f64, 2>::new(&case, p).unwrap();
    let (n0, m0) = (s.len() as i64, s.state.mass.iter().sum::<f64>());
    let bottom = case.hi[1] - case.effects.outlet.unwrap().depth;
    let mut seen_entering = false;
    // 0.25 time units: the shear moves the columns by up to 0.05 = 4 dx through the outlet's bottom.
    let mut frozen_checked = 0;
    while s.time < 0.25 {
        let before: Vec<u64> = s.state.id.clone();
        // The tracer of each outlet particle before the step, by id.
        let outlet_tracer: std::collections::HashMap<u64, f64> = (0..s.len())
            .filter(|&i| s.state.kind[i] == OUTLET)
            .map(|i| (s.state.id[i], s.state.scalars[i * ns + c]))
            .collect();
        s.advance(s.dt).unwrap();
        // What the outlet passes out keeps its scalars: an outlet particle still in it and rising
        // carries the tracer it had (the box's fluid leaves with tracer 1, not the ambient's 0).
        for i in (0..s.len()).filter(|&i| s.state.kind[i] == OUTLET && s.state.vel[i][1] > 0.0) {
            if let Some(&t) = outlet_tracer.get(&s.state.id[i]) {
                assert_eq!(s.state.scalars[i * ns + c], t, "a rising outlet particle's tracer changed");
                frozen_checked += (t == 1.0) as usize;
            }
        }
        let counted = s.injected as i64 + s.entered as i64 - s.removed as i64;
        assert_eq!(s.len() as i64 - n0, counted, "count balance at step {}", s.step);
        for i in 0..s.len() {
            let z = s.state.pos[i][1];
            match s.state.kind[i] {
                FLUID => assert!(z < bottom, "fluid at z = {z} inside the outlet (bottom {bottom})"),
                OUTLET => {
                    assert!(z >= bottom && z < case.hi[1], "outlet particle at z = {z} outside it");
                    // Where the outlet passes fluid down into the box, it is ambient fluid: tracer 0.
                    if s.state.vel[i][1] < 0.0 {
                        assert_eq!(s.state.scalars[i * ns + c], 0.0, "a descending outlet particle carries tracer");
                    }
                }
                _ => {}
            }
        }
        // The particles that entered through the top carry the ambient's tracer, 0.
        if s.entered > 0 && !seen_entering {
            seen_entering = true;
            let old: std::collections::HashSet<u64> = before.into_iter().collect();
            for i in (0..s.len()).filter(|&i| s.state.kind[i] == OUTLET && !old.contains(&s.state.id[i])) {
                assert_eq!(s.state.scalars[i * ns + c], 0.0, "a particle entering through the top has tracer 0");
            }
        }
    }
    assert!(s.entered > 50 && s.removed > 50, "flow through the outlet: {} in, {} out", s.entered, s.removed);
    assert!(frozen_checked > 1000, "{frozen_checked} rising outlet particles with the box's tracer checked");

    let m = s.state.mass.iter().sum::<f64>();
    let balance = m0 + s.injected_mass + s.entered_mass - s.removed_mass;
    assert!((m - balance).abs() <= 1e-12 * m, "mass {m} against the balance {balance}");
    let mut ids = s.state.id.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), s.len(), "ids stay unique");
}

#[test]
fn a_flow_swinging_across_the_outlet_bottom_piles_up_no_buffer_particles() {
    // The shear w = 0.2 sin kx, reversed every 0.1 time units (1.6 dx of travel), moves the buffer's
    // lines down and up again across its bottom: fluid that came out of the buffer rises back into it
    // while its replacement is still there, and when it comes out again its replacement lands on the
    // first one unless the outlet sees the place is taken (here at t = 0.301 and 0.501). Such twins
    // sit within the difference between the fluid's and the rigid line's travel over a swing (0.004 dx
    // here without the check); buffer particles feel no pressure, so nothing else would part them.
    // Fluid joins the buffer at fluid spacing (pressure keeps fluid particles about dx apart), and a
    // replacement keeps dx/2 from every buffer particle, so two buffer particles closer than dx/4 are
    // a pile.
    let case = jet_with_outlet();
    let field = shear(&case, 0.0, 0.2);
    let mut p = initial_particles::<f64, 2>(&case);
    for i in 0..p.len() {
        if p.kind[i] == FLUID || p.kind[i] == OUTLET {
            p.vel[i] = field(p.pos[i][0]);
        }
    }
    let mut s = Solver::<f64, 2>::new(&case, p).unwrap();
    let mut flip = 0.1;
    while s.time < 0.7 {
        s.advance(s.dt).unwrap();
        if s.time >= flip {
            flip += 0.1;
            for i in (0..s.len()).filter(|&i| s.state.kind[i] == FLUID) {
                s.state.vel[i] = s.state.vel[i].map(|c| -c);
            }
        }
    }
    assert!(s.entered > 100, "flow in through the outlet: {} entered", s.entered);
    let buffer: Vec<[f64; 2]> = (0..s.len()).filter(|&i| s.state.kind[i] == OUTLET).map(|i| s.state.pos[i]).collect();
    let mut closest = f64::INFINITY;
    for (a, x) in buffer.iter().enumerate() {
        for y in &buffer[a + 1..] {
            closest = closest.min(((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2)).sqrt());
        }
    }
    eprintln!("closest buffer particles: {:.3} dx, {} entered", closest / case.dx, s.entered);
    assert!(closest > 0.25 * case.dx, "two buffer particles {:.3e} dx apart: a pile", closest / case.dx);
}

#[test]
fn a_resting_ambient_under_the_outlet_stays_at_rest() {
    // The outlet's hydrostatic density must hold the resting column as the free surface does: no motion
    // beyond the column's acoustic settling, and nothing crosses the outlet (the lattice's rows sit dx/2
    // from its bottom, far beyond the settling's displacements).
    let path = case_path("stratified_plume_2d_quick.toml");
    let text = resting_stratified(1.5).text.clone();
    let text = remove_key(&text, "effects.sponge").unwrap();
    let text = plumesph::scene::override_key(&text, "effects.outlet.layers", Value::Integer(4)).unwrap();
    let case = Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"));
    let mut s: Solver<f64, 2> = solver(&case);
    let mut max_speed: f64 = 0.0;
    for _ in 0..1500 {
        s.advance(s.dt).unwrap();
        max_speed = max_speed.max(max_fluid_speed(&s));
    }
    assert!(max_speed < 2e-3 * case.c0, "the ambient under the outlet moved: {max_speed:e} (c0 = {})", case.c0);
    assert_eq!((s.entered, s.removed), (0, 0), "particles crossed the outlet of a resting ambient");
}

#[test]
fn the_outlet_count_that_check_prints_is_the_initial_states() {
    for name in ["jet_2d_quick.toml", "plume_2d_quick.toml"] {
        let case = plumesph::scene::Case::load(&case_path(name)).unwrap();
        let p = plumesph::init::initial_particles::<f64, 2>(&case);
        let outlet = p.kind.iter().filter(|&&k| k == plumesph::step::OUTLET).count();
        assert!(outlet > 0, "{name}: the scene has an outlet");
        assert_eq!(case.outlet_count(), outlet, "{name}");
        let fluid = p.kind.iter().filter(|&&k| k == plumesph::step::FLUID).count();
        assert_eq!(case.fluid_count() - case.outlet_count(), fluid, "{name}");
    }
}
