//! Each stage against an independent reference on the same input: the cell-list neighbour pass
//! against an all-pairs (minimum image) evaluation, the counting sort against a stable sort by key.

mod common;
use common::*;
use plumesph::cpu::bin::bin;
use plumesph::cpu::grid::Grid;
use plumesph::cpu::scan::scan;
use plumesph::cpu::scatter::scatter_order;
use plumesph::cpu::{FIXED, FLUID, Solver};
use plumesph::kernel::Kernel;
use plumesph::real::dot;

/// All-pairs density rate and acceleration with minimum-image periodic distances.
fn brute_force_rates<const D: usize>(s: &Solver<f64, D>) -> (Vec<f64>, Vec<[f64; D]>) {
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
    let mut drho = vec![0.0; n];
    let mut acc = vec![[0.0; D]; n];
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
            let cv = st.mass[j] * nu * (ri + rj) / (ri * rj) * f * r2 / (r2 + 0.01 * h * h);
            for k in 0..D {
                acc[i][k] += cr * r[k] + cv * v[k];
            }
        }
        if st.kind[i] == FLUID {
            for k in 0..D {
                acc[i][k] += g[k];
            }
        }
    }
    (drho, acc)
}

fn assert_rates_match<const D: usize>(s: &Solver<f64, D>) {
    let (drho, acc) = brute_force_rates(s);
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
