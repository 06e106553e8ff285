//! Each stage against an independent reference on the same input: the cell-list neighbour pass
//! against an all-pairs (minimum image) evaluation, the counting sort against a stable sort by key.

use crate::common::*;
use plumesph::cpu::Solver;
use plumesph::cpu::bin::bin;
use plumesph::cpu::grid::Grid;
use plumesph::cpu::scan::scan;
use plumesph::cpu::scatter::scatter_order;
use plumesph::kernel::Kernel;
use plumesph::real::dot;
use plumesph::step::{FIXED, FLUID};

/// All-pairs density rate, acceleration and scalar rates with minimum-image periodic distances.
/// With particle shifting also its gradients (Lind et al. 2012, src/cpu/rates.rs), per particle: grad C,
/// grad rho, grad u (row k: d u_k / d x_l).
type Gradients<const D: usize> = Vec<([f64; D], [f64; D], [[f64; D]; D])>;

fn brute_force_rates<const D: usize>(s: &Solver<f64, D>) -> (Vec<f64>, Vec<[f64; D]>, Vec<f64>, Gradients<D>) {
    let case = &s.case;
    let st = &s.state;
    let kernel = Kernel::<f64>::new(case.kernel, case.h, D);
    let eos =
        case.effects.pressure.as_ref().map(|p| plumesph::cpu::eos::EquationOfState::<f64>::new(p, case.rho0, case.c0));
    let p: Vec<f64> = st.rho.iter().map(|&r| eos.as_ref().map_or(0.0, |e| e.pressure(r))).collect();
    let nu = case.effects.viscosity.unwrap_or(0.0);
    let (alpha, beta) = case.effects.artificial_viscosity.unwrap_or((0.0, 0.0));
    let g = case.effects.body_force.clone().unwrap_or(vec![0.0; D]);
    let h = case.h;
    let n = st.len();
    // Density diffusion (docs/physics.md): delta h c0 sum_j 2 (rho~_i - rho~_j) F r^2/(r^2 + 0.01 h^2) V_j
    // between fluid particles, rho~ = rho - rho_H(z) with the reference profile.
    let delta_h_c0 = case.effects.density_diffusion.map_or(0.0, |d| d.delta * h * case.c0);
    let reference = case.diffusion_reference();
    let tilde: Vec<f64> = (0..n).map(|i| st.rho[i] - reference.density(st.pos[i][D - 1])).collect();
    let floor = if case.base_layers > 0 { case.grid_lo()[D - 1] } else { f64::NEG_INFINITY };
    // Scalar diffusivities in record order (buoyancy, then tracer), and whether each follows the eddy
    // viscosity's profile; a pair takes the mean of its particles' profile factors.
    let e = &case.effects;
    let kappa: Vec<(f64, bool)> = [
        e.buoyancy.as_ref().map(|b| (b.diffusivity, b.follows_viscosity)),
        e.tracer.as_ref().map(|t| (t.diffusivity, t.follows_viscosity)),
    ]
    .into_iter()
    .flatten()
    .collect();
    let ns = kappa.len();
    assert_eq!(ns, st.scalar_count);
    let phi = |z: f64| e.eddy_profile.as_ref().map_or(1.0, |p| p.factor(z));
    let mut drho = vec![0.0; n];
    let mut acc = vec![[0.0; D]; n];
    let mut ds = vec![0.0; n * ns];
    let shifting = e.particle_shifting.is_some();
    let mut grads: Gradients<D> = vec![([0.0; D], [0.0; D], [[0.0; D]; D]); if shifting { n } else { 0 }];
    let w_dx = kernel.value(case.dx);
    for i in 0..n {
        for j in 0..n {
            if i == j {
                continue;
            }
            let r: [f64; D] = std::array::from_fn(|k| {
                let mut d = st.pos[i][k] - st.pos[j][k];
                if case.periodic[k] {
                    let l = case.hi[k] - case.lo[k];
                    d -= l * (d / l).round();
                }
                d
            });
            let r2 = dot(&r, &r);
            if r2 >= kernel.support_sq {
                continue;
            }
            let f = kernel.gradient_factor(r2.sqrt());
            let v: [f64; D] = std::array::from_fn(|k| st.vel[i][k] - st.vel[j][k]);
            let vr = dot(&v, &r);
            if st.kind[i] != FLUID {
                // A base particle: only the vertically symmetric part of its support (src/cpu/rates.rs);
                // an inflow particle: no density rate at all.
                if st.kind[i] == FIXED && st.pos[j][D - 1] - st.pos[i][D - 1] <= st.pos[i][D - 1] - floor {
                    drho[i] += st.mass[j] * f * vr;
                }
                continue;
            }
            drho[i] += st.mass[j] * f * vr;
            let (ri, rj) = (st.rho[i], st.rho[j]);
            if st.kind[j] == FLUID {
                drho[i] += delta_h_c0 * 2.0 * (tilde[i] - tilde[j]) * f * r2 / (r2 + 0.01 * h * h) * st.mass[j] / rj;
            }
            let mut pi_ij = 0.0;
            if case.effects.artificial_viscosity.is_some() && vr < 0.0 {
                let mu = h * vr / (r2 + 0.01 * h * h);
                pi_ij = (-alpha * case.c0 * mu + beta * mu * mu) / (0.5 * (ri + rj));
            }
            let cr = -st.mass[j] * (p[i] / (ri * ri) + p[j] / (rj * rj) + pi_ij) * f;
            let eddy = 0.5 * (phi(st.pos[i][D - 1]) + phi(st.pos[j][D - 1]));
            let morris = st.mass[j] * (ri + rj) / (ri * rj) * f * r2 / (r2 + 0.01 * h * h);
            let cv = nu * eddy * morris;
            for k in 0..D {
                acc[i][k] += cr * r[k] + cv * v[k];
            }
            for (c, &(kappa, follows)) in kappa.iter().enumerate() {
                let kappa = if follows { kappa * eddy } else { kappa };
                ds[i * ns + c] += kappa * morris * (st.scalars[i * ns + c] - st.scalars[j * ns + c]);
            }
            if shifting {
                let vf = st.mass[j] / rj * f;
                let tensile = 1.0 + 0.2 * (kernel.value(r2.sqrt()) / w_dx).powi(4);
                let g = &mut grads[i];
                for k in 0..D {
                    g.0[k] += vf * tensile * r[k];
                    g.1[k] += vf * (rj - ri) * r[k];
                    for l in 0..D {
                        g.2[k][l] -= vf * v[k] * r[l];
                    }
                }
            }
        }
        if st.kind[i] == FLUID {
            for k in 0..D {
                acc[i][k] += g[k];
            }
            // The local stages after the pass (src/cpu/buoyancy.rs, src/cpu/sponge.rs): Du/Dt += b e_z,
            // Db/Dt -= w N^2, and in the sponge Dw/Dt -= s(z) w, Db/Dt -= s(z) b.
            let (z, w) = (st.pos[i][D - 1], st.vel[i][D - 1]);
            if let Some(b) = &e.buoyancy {
                acc[i][D - 1] += st.scalars[i * ns];
                ds[i * ns] -= w * b.stratification * b.stratification;
            }
            if let Some(sp) = &e.sponge {
                let x = (z - (case.hi[D - 1] - sp.thickness)) / sp.thickness;
                let strength = if x > 0.0 { sp.rate * x * x } else { 0.0 };
                acc[i][D - 1] -= strength * w;
                if e.buoyancy.is_some() {
                    ds[i * ns] -= strength * st.scalars[i * ns];
                }
            }
        }
    }
    (drho, acc, ds, grads)
}

fn assert_rates_match<const D: usize>(s: &Solver<f64, D>) {
    let (drho, acc, ds, grads) = brute_force_rates(s);
    assert_eq!(grads.len(), s.rates.shift.len());
    let flat = |g: &([f64; D], [f64; D], [[f64; D]; D])| -> Vec<f64> {
        g.0.iter().chain(&g.1).chain(g.2.iter().flatten()).copied().collect()
    };
    let got: Vec<Vec<f64>> = s.rates.shift.iter().map(|g| flat(&(g.grad_c, g.grad_rho, g.grad_u))).collect();
    let want: Vec<Vec<f64>> = grads.iter().map(flat).collect();
    // Per gradient (C, rho, u): round-off relative to that gradient's largest component.
    for (what, range) in [("grad C", 0..D), ("grad rho", D..2 * D), ("grad u", 2 * D..2 * D + D * D)] {
        let scale = want.iter().flat_map(|g| g[range.clone()].iter()).fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
        for (i, (w, g)) in want.iter().zip(&got).enumerate() {
            for c in range.clone() {
                assert!((w[c] - g[c]).abs() <= 1e-10 * scale, "{what}[{i}][{c}]: {} vs {}", w[c], g[c]);
            }
        }
    }
    let scale_s = ds.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    for (i, (want, got)) in ds.iter().zip(&s.rates.dscalar).enumerate() {
        assert!((want - got).abs() <= 1e-10 * scale_s, "dscalar[{i}]: {want} vs {got}");
    }
    let scale_d = drho.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    let scale_a = acc.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    for i in 0..s.len() {
        // Same terms summed in another order: agreement to round-off relative to the largest value.
        assert!((drho[i] - s.rates.drho[i]).abs() <= 1e-10 * scale_d, "drho[{i}]: {} vs {}", drho[i], s.rates.drho[i]);
        for k in 0..D {
            assert!(
                (acc[i][k] - s.rates.acc[i][k]).abs() <= 1e-10 * scale_a,
                "acc[{i}][{k}]: {} vs {}",
                acc[i][k],
                s.rates.acc[i][k]
            );
        }
    }
}

#[test]
fn rates_match_all_pairs_taylor_green() {
    // Disordered so that every pair distance differs; coarse so that all-pairs stays cheap.
    let case = variant(
        "taylor_green_2d.toml",
        &[
            ("particles.spacing", toml::Value::Float(1.0 / 24.0)),
            ("particles.fill.perturbation", toml::Value::Float(0.3)),
        ],
    );
    assert_rates_match(&solver::<f64, 2>(&case));
}

#[test]
fn rates_match_all_pairs_hydrostatic_with_base() {
    let case = variant("hydrostatic_2d.toml", &[("particles.fill.perturbation", toml::Value::Float(0.2))]);
    let mut s = solver::<f64, 2>(&case);
    // A few steps so that velocities are non-zero and the artificial viscosity acts; then a fresh
    // solver on that state evaluates the rates with exactly the state's velocity and density.
    for _ in 0..20 {
        s.advance(s.dt).unwrap();
    }
    let fresh = plumesph::cpu::Solver::new(&case, s.state.clone()).unwrap();
    assert_rates_match(&fresh);
}

#[test]
fn rates_match_all_pairs_with_density_diffusion() {
    let diffusion = |hydrostatic: bool| {
        let mut t = toml::Table::new();
        t.insert("delta".into(), toml::Value::Float(0.5));
        t.insert("hydrostatic".into(), toml::Value::Boolean(hydrostatic));
        ("effects.density_diffusion", toml::Value::Table(t))
    };
    for hydrostatic in [true, false] {
        let case = variant(
            "hydrostatic_2d.toml",
            &[("particles.fill.perturbation", toml::Value::Float(0.2)), diffusion(hydrostatic)],
        );
        let mut s = solver::<f64, 2>(&case);
        for _ in 0..20 {
            s.advance(s.dt).unwrap();
        }
        assert_rates_match(&plumesph::cpu::Solver::new(&case, s.state.clone()).unwrap());
    }
    let case = variant(
        "taylor_green_2d.toml",
        &[
            ("particles.spacing", toml::Value::Float(1.0 / 24.0)),
            ("particles.fill.perturbation", toml::Value::Float(0.3)),
            diffusion(true),
        ],
    );
    assert_rates_match(&solver::<f64, 2>(&case));
}

/// The pass evaluates each pair once, in chunks of at least 2048 consecutive particles that write
/// their pairs' terms past their own end (src/cpu/rates.rs). These scenes hold several chunks, so the
/// sums over chunks and the overhangs are checked against all pairs.
#[test]
fn rates_match_all_pairs_across_chunks_taylor_green_with_shifting() {
    // 6400 particles: 4 chunks; the shifting gradients are checked too.
    let case = variant(
        "taylor_green_2d.toml",
        &[
            ("particles.spacing", toml::Value::Float(1.0 / 80.0)),
            ("particles.fill.perturbation", toml::Value::Float(0.3)),
        ],
    );
    assert!(case.effects.particle_shifting.is_some());
    let s = solver::<f64, 2>(&case);
    assert!(s.len() > 3 * 2048, "{} particles", s.len());
    assert_rates_match(&s);
}

/// Runs `steps` steps, then checks the rates of a fresh solver on that state (so that the rates are those
/// of exactly the state's velocity and density) against all pairs; the state must hold more than
/// `at_least` particles.
fn assert_rates_match_after_steps<const D: usize>(case: &plumesph::scene::Case, steps: usize, at_least: usize) {
    let mut s = solver::<f64, D>(case);
    for _ in 0..steps {
        s.advance(s.dt).unwrap();
    }
    let fresh = plumesph::cpu::Solver::new(case, s.state.clone()).unwrap();
    assert!(fresh.len() > at_least, "{} particles", fresh.len());
    assert_rates_match(&fresh);
}

#[test]
fn rates_match_all_pairs_across_chunks_stratified_plume() {
    // Base, inflow, buoyancy and tracer (two scalars), the self-similar eddy viscosity profile; 20
    // steps so that the source has injected and the flow moves.
    let case = variant(
        "stratified_plume_2d_quick.toml",
        &[
            ("domain.max", toml::Value::Array(vec![toml::Value::Float(1.0), toml::Value::Float(0.8)])),
            ("source.centre", toml::Value::Array(vec![toml::Value::Float(0.5)])),
        ],
    );
    assert!(case.effects.eddy_profile.is_some() && case.scalar_count() == 2);
    assert_rates_match_after_steps::<2>(&case, 20, 2 * 2048);
}

#[test]
fn rates_match_all_pairs_across_chunks_3d_jet_with_outlet() {
    // 3-D: periodic in x and y, a base with the inflow disc, the outlet under the open top, a tracer.
    let case = variant(
        "jet_3d_quick.toml",
        &[("particles.spacing", toml::Value::Float(0.04)), ("source.width", toml::Value::Float(0.16))],
    );
    assert_rates_match_after_steps::<3>(&case, 20, 2 * 2048);
}

#[test]
fn rates_match_all_pairs_across_chunks_3d_plume_with_the_self_similar_profile() {
    // The round plume's nu_T ~ (z + z_v)^(2/3) (the pow branch of the eddy factor) and the buoyancy's
    // diffusivity following it, after 20 steps of injection.
    let case = variant(
        "plume_3d_quick.toml",
        &[
            ("particles.spacing", toml::Value::Float(0.04)),
            ("source.width", toml::Value::Float(0.16)),
            ("effects.viscosity.profile", toml::Value::String("self_similar".into())),
        ],
    );
    assert_eq!(case.effects.eddy_profile.map(|p| p.exponent), Some(2.0 / 3.0));
    assert_rates_match_after_steps::<3>(&case, 20, 2 * 2048);
}

#[test]
fn rates_match_all_pairs_across_chunks_3d_periodic_box() {
    // Periodic along every axis, the slowest included: the pairs across its seam are gathered.
    // The bench's perturbed box at rest, given a periodic flow and density field so that every term acts.
    let case = plumesph::commands::bench::scene(3, 18).unwrap();
    let mut state = solver::<f64, 3>(&case).state;
    let wave = |x: f64| (2.0 * std::f64::consts::PI * x).sin();
    for (x, (u, rho)) in state.pos.iter().zip(state.vel.iter_mut().zip(state.rho.iter_mut())) {
        *u = [wave(x[1]), wave(x[2]), wave(x[0])];
        *rho *= 1.0 + 0.01 * wave(x[0] + x[1] + x[2]);
    }
    let fresh = plumesph::cpu::Solver::new(&case, state).unwrap();
    assert!(fresh.len() > 2 * 2048, "{} particles", fresh.len());
    assert_rates_match(&fresh);
}

#[test]
fn counting_sort_is_a_stable_sort_by_cell() {
    let case = variant("hydrostatic_2d.toml", &[("particles.fill.perturbation", toml::Value::Float(0.45))]);
    let s = solver::<f64, 2>(&case);
    let grid = Grid::<f64, 2>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
    let n = s.len();
    // Reverse the order so the sort has work to do.
    let pos: Vec<[f64; 2]> = s.state.pos.iter().rev().cloned().collect();
    let mut cell = vec![0; n];
    let mut count = vec![0; grid.cell_count()];
    let mut start = vec![0; grid.cell_count() + 1];
    let mut next = vec![0; grid.cell_count()];
    let mut order = vec![0; n];
    bin(&grid, &pos, &mut cell, &mut count);
    scan(&count, &mut start);
    scatter_order(&cell, &start, &mut next, &mut order);
    let mut expected: Vec<u32> = (0..n as u32).collect();
    expected.sort_by_key(|&i| cell[i as usize]);
    assert_eq!(order, expected);
    assert_eq!(start[grid.cell_count()] as usize, n);
    for c in 0..grid.cell_count() {
        assert_eq!(start[c + 1] - start[c], count[c]);
    }
}
