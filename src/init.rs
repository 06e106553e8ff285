//! Initial particles for a scene: the fluid lattice (optionally perturbed), the fixed base below the
//! domain, and the named initial profile. Particle volume is dx^d, so mass = density * dx^d.

use crate::cpu::Particles;
use crate::cpu::ambient::AmbientDensity;
use crate::real::Real;
use crate::scene::{Case, ProfileKind};
use crate::step::{FIXED, FLUID, INFLOW, OUTLET, Scalars};
// The lattice sites along an axis live with the scene, whose checks and counts use them.
pub use crate::scene::lattice::{site, sites_along};
use std::f64::consts::PI;

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny, reproducible generator for lattice perturbations.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Lattice sites of a box: the centres of cells of side dx, counts[k] per axis, axis 0 fastest.
pub fn lattice<const D: usize>(lo: &[f64], counts: &[usize], dx: f64) -> Vec<[f64; D]> {
    let total: usize = counts.iter().product();
    (0..total)
        .map(|mut idx| {
            std::array::from_fn(|k| {
                let i = idx % counts[k];
                idx /= counts[k];
                site(lo[k], i, dx)
            })
        })
        .collect()
}

pub fn initial_particles<T: Real, const D: usize>(case: &Case) -> Particles<T, D> {
    let ambient = AmbientDensity::new(case);
    let density_at = |p: f64| ambient.of_pressure(p);
    let background = ambient.background;
    let volume = case.dx.powi(D as i32);
    let v = case.vertical();
    let hydrostatic = |z: f64| ambient.at(z);
    let outlet_bottom = case.effects.outlet.map(|o| case.hi[v] - o.depth);

    let scalars = Scalars::of(case);
    let mut particles = Particles { scalar_count: scalars.count(), ..Particles::default() };
    let mut rng = SplitMix64(case.seed);
    for mut x in lattice::<D>(&case.fill_lo, &case.fill_counts(), case.dx) {
        if case.perturbation > 0.0 {
            for k in 0..D {
                x[k] += case.perturbation * case.dx * rng.symmetric();
                if case.periodic[k] {
                    let len = case.hi[k] - case.lo[k];
                    x[k] = case.lo[k] + (x[k] - case.lo[k]).rem_euclid(len);
                }
            }
        }
        let (vel, rho) = match case.profile {
            ProfileKind::Rest => ([0.0; D], density_at(background)),
            ProfileKind::Hydrostatic => ([0.0; D], hydrostatic(x[v])),
            ProfileKind::TaylorGreen => {
                let (u, p) = taylor_green(case, x[0], x[1]);
                (std::array::from_fn(|k| if k < 2 { u[k] } else { 0.0 }), density_at(background + p))
            }
        };
        // The top of the fill is the outlet's buffer, where the scene has one (`cpu::outlet`).
        let kind = if outlet_bottom.is_some_and(|b| x[v] >= b) { OUTLET } else { FLUID };
        particles.push(x.map(T::from_f64), vel.map(T::from_f64), T::from_f64(rho), T::from_f64(rho * volume), kind);
    }

    if case.base_layers > 0 {
        let mut lo = case.lo.clone();
        lo[v] -= case.base_layers as f64 * case.dx;
        let mut counts: Vec<usize> = (0..D).map(|k| sites_along(case.lo[k], case.hi[k], case.dx) as usize).collect();
        counts[v] = case.base_layers;
        let sites = lattice::<D>(&lo, &counts, case.dx);
        let inside = |x: &[f64; D]| case.source.as_ref().filter(|s| s.contains(&x[..v]));
        // Fixed base first, then the inflow buffer (the base inside the source, moving up with the
        // source's fluid): the inflow particles keep their ids for the whole run, and a contiguous
        // range of them lets the GPU rank injections by id (src/cpu/inject.rs).
        for pass_inflow in [false, true] {
            for x in sites.iter().filter(|x| inside(x).is_some() == pass_inflow) {
                let rho = hydrostatic(x[v]);
                let (vel, kind) = match inside(x) {
                    Some(s) => (std::array::from_fn(|k| if k == v { s.velocity } else { 0.0 }), INFLOW),
                    None => ([0.0; D], FIXED),
                };
                particles.push(
                    x.map(T::from_f64),
                    vel.map(T::from_f64),
                    T::from_f64(rho),
                    T::from_f64(rho * volume),
                    kind,
                );
                if let Some(s) = inside(x) {
                    let first = particles.scalars.len() - scalars.count();
                    if let Some(b) = scalars.buoyancy {
                        particles.scalars[first + b] = T::from_f64(s.buoyancy);
                    }
                    if let Some(c) = scalars.tracer {
                        particles.scalars[first + c] = T::ONE;
                    }
                }
            }
        }
    }
    particles
}

/// The 2-D Taylor-Green vortex at t = 0 on a periodic square of side L (REFERENCE.md):
/// u = -U cos(kx) sin(ky), v = U sin(kx) cos(ky), p = -(rho0 U^2 / 4)(cos 2kx + cos 2ky), k = 2 pi / L.
pub fn taylor_green(case: &Case, x: f64, y: f64) -> ([f64; 2], f64) {
    let l = case.hi[0] - case.lo[0];
    let k = 2.0 * PI / l;
    let (x, y) = (x - case.lo[0], y - case.lo[1]);
    let u = case.profile_velocity;
    let vel = [-u * (k * x).cos() * (k * y).sin(), u * (k * x).sin() * (k * y).cos()];
    let p = -0.25 * case.rho0 * u * u * ((2.0 * k * x).cos() + (2.0 * k * y).cos());
    (vel, p)
}

/// Decay rate of the Taylor-Green velocity amplitude: U(t) = U exp(-8 pi^2 nu t / L^2).
pub fn taylor_green_amplitude(case: &Case, t: f64) -> f64 {
    let l = case.hi[0] - case.lo[0];
    let nu = case.effects.viscosity.unwrap_or(0.0);
    case.profile_velocity * (-8.0 * PI * PI * nu * t / (l * l)).exp()
}
