//! Sizes that follow from a scene: particle counts, the GPU's slots, the neighbour grid's cells,
//! memory, and whether the working precision resolves the domain.

use super::Case;
use super::lattice::{site, sites_along};

impl Case {
    /// Lattice sites per axis of the fluid fill.
    pub fn fill_counts(&self) -> Vec<usize> {
        (0..self.dimension).map(|k| sites_along(self.fill_lo[k], self.fill_hi[k], self.dx) as usize).collect()
    }

    pub fn fluid_count(&self) -> usize {
        self.fill_counts().iter().product()
    }

    /// Lattice sites of one horizontal layer of the domain (a base or outlet layer).
    pub fn sites_across(&self) -> usize {
        (0..self.vertical()).map(|k| sites_along(self.lo[k], self.hi[k], self.dx) as usize).product()
    }

    pub fn base_count(&self) -> usize {
        if self.base_layers == 0 {
            return 0;
        }
        self.sites_across() * self.base_layers
    }

    /// Particles of the initial fill that start in the outlet's buffer (the lattice's layers at or above
    /// its bottom; perturbation aside), of `fluid_count`.
    pub fn outlet_count(&self) -> usize {
        let Some(o) = &self.effects.outlet else { return 0 };
        let v = self.vertical();
        let counts = self.fill_counts();
        let bottom = self.hi[v] - o.depth;
        let layers = (0..counts[v]).filter(|&k| site(self.fill_lo[v], k, self.dx) >= bottom).count();
        counts.iter().enumerate().filter(|&(k, _)| k != v).map(|(_, c)| c).product::<usize>() * layers
    }

    pub fn particle_count(&self) -> usize {
        self.fluid_count() + self.base_count()
    }

    /// Transported scalars per particle (buoyancy, tracer).
    pub fn scalar_count(&self) -> usize {
        self.effects.buoyancy.is_some() as usize + self.effects.tracer.is_some() as usize
    }

    /// Base particles inside the source (the inflow buffer), of `base_count`.
    pub fn inflow_count(&self) -> usize {
        self.source.as_ref().map_or(0, |src| src.columns * self.base_layers)
    }

    /// Particle slots the GPU path allocates for a run of `duration` from `particles` particles. Without
    /// an inflow the count never grows. With one, each inflow column injects one particle per dx/w0
    /// (src/cpu/inject.rs), and in the worst case (nothing leaves through the top) all of them stay.
    /// An outlet lets ambient in where the flow comes down, about as much as leaves elsewhere (the
    /// volume under its fixed pressure stays), so it adds one buffer's worth of slots for the swings.
    pub fn capacity(&self, particles: usize, duration: f64) -> usize {
        let outlet = self.effects.outlet.map_or(0, |o| self.sites_across() * o.layers);
        let Some(src) = &self.source else { return particles + outlet };
        let columns = self.inflow_count() / self.base_layers.max(1);
        let per_column = (src.velocity * duration.max(0.0) / self.dx).ceil() as usize + 1;
        particles + columns * per_column + outlet
    }

    /// Cells of the neighbour grid (each holds three u32: count, start, next).
    pub fn cell_count(&self) -> f64 {
        let lo = self.grid_lo();
        (0..self.dimension).map(|k| ((self.hi[k] - lo[k]) / self.h).floor().max(1.0)).product()
    }

    /// Refuses a domain so far from the origin that positions in reals of `real_bytes` bytes are
    /// resolved to more than 1 % of the particle spacing there. Pair distances (up to 2h) are then off
    /// by over 1 % of dx, so the kernel's gradients by as much, beyond anything the f32 comparisons
    /// allow (tests/suite/gpu_run.rs), and a step's displacement at Mach 0.1, about 0.03 dx, is rounded by a
    /// third. At the origin a domain would need 84,000 particles across to reach that in f32.
    pub fn check_precision(&self, real_bytes: usize) -> Result<(), String> {
        let reach = self.grid_lo().iter().chain(&self.hi).fold(0.0f64, |m, x| m.max(x.abs()));
        let epsilon = if real_bytes == 8 { f64::EPSILON } else { f32::EPSILON as f64 };
        let resolution = reach * epsilon;
        if resolution > 0.01 * self.dx {
            return Err(format!(
                "{}: domain: the domain reaches {reach:.3e} from the origin, where {} positions are resolved to {:.2} particle spacings (at most 0.01 keeps pair distances and steps accurate); move the domain to the origin (domain.min and domain.max){}",
                self.path.display(),
                if real_bytes == 8 { "f64" } else { "f32" },
                resolution / self.dx,
                if real_bytes == 8 { "" } else { ", or run in f64 on the CPU (--backend cpu --precision f64)" }
            ));
        }
        // A step moves the flow by u dt = cfl h u/(c0 + u), a small fraction of dx at a low Mach
        // number; positions rounded to a third of that lose a third of every step's motion.
        let (speed, _) = self.initial_scales();
        let motion = speed * self.longest_dt();
        if speed > 0.0 && resolution > motion / 3.0 {
            return Err(format!(
                "{}: a step moves the flow (at {speed}) by {motion:.3e}, but {} positions {reach:.3e} from the origin are resolved to {resolution:.3e}, more than a third of that motion; raise fluid.mach or lower fluid.sound_speed (longer steps){}",
                self.path.display(),
                if real_bytes == 8 { "f64" } else { "f32" },
                if real_bytes == 8 { "" } else { ", or run in f64 on the CPU (--backend cpu --precision f64)" }
            ));
        }
        Ok(())
    }
}
