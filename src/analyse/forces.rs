//! The solver's own forces on the jet region, term by term (`analyse --forces`; docs/validation.md,
//! "The jet region's momentum budget"). The budget (`budget`) measures what the continuum equations
//! say the edge's shear takes, nu dw/dr from the mean profile; these sums measure what the SPH pair
//! terms actually do. Each snapshot's rates are evaluated again by the CPU solver (`cpu::Solver`,
//! from the snapshot's state), once with every term the scene calls for and once without each of the
//! viscous ones: the difference is that term's acceleration. Summed over the particles inside the jet
//! region of a band (the profiles' bins short of the band's edge), the pairs within the region cancel
//! (each pair term conserves momentum, m_i a_ij = -m_j a_ji; the sums are of V a = m a / rho, the
//! bins' weighting, which differs by the density's variation, below 1 % in these low-Mach runs), so
//! what is left is the force the rest of the flow exerts on it through the region's surface: for the
//! eddy viscosity, the shear at the region's outer face (the bin face R, where `edge_shear` is taken
//! from the mean profile) and the axial stress through the band's faces, whatever the particles'
//! disorder makes of Morris's operator. The forces are each snapshot's instantaneous ones: the
//! column's sound and the turbulence make them scatter from snapshot to snapshot by several times the
//! mean budget's gaps, so each snapshot's residual is kept too and the summary gives the mean's
//! standard error.

use super::profiles::{FrameForces, Geometry, Profiles};
use crate::cpu::solver::Solver;
use crate::output::Snapshot;
use crate::scene::Case;
use crate::step::FLUID;
use crate::step::state::State;
use anyhow::Result;

/// Per band, the force per unit height on the jet region summed over the snapshots added (volume x
/// acceleration, the round no-pi convention applied by `into_profiles`), split by term.
pub(crate) struct ForceSums {
    /// The eddy viscosity (Morris's operator with nu(z)).
    viscous: Vec<f64>,
    /// Monaghan's artificial viscosity.
    artificial: Vec<f64>,
    /// Everything else: pressure, body force, buoyancy (and a sponge's damping where the scene has one).
    other: Vec<f64>,
    /// Each snapshot's whole force on the region and its M, per band (raw sums).
    per_frame: Vec<FrameForces>,
}

/// One evaluation of the rates: each fluid particle's band, radial bin, volume, vertical acceleration
/// and vertical velocity.
type Accelerations = Vec<(usize, usize, f64, f64, f64)>;

fn accelerations<const D: usize>(case: &Case, snap: &Snapshot, geometry: &Geometry) -> Result<Accelerations> {
    let mut state = State::<f64, D>::from_snapshot(case, snap)?;
    // Evaluated afresh with this case's terms, not the ones the run saved.
    state.rates = None;
    let solver = Solver::<f64, D>::from_state(case, state)?;
    let (p, acc) = (&solver.state, &solver.rates.acc);
    Ok((0..p.len())
        .filter(|&i| p.kind[i] == FLUID)
        .filter_map(|i| {
            let (z, x, y) = geometry.offsets(&p.pos[i]);
            let (j, k) = geometry.bin_of(z, (x * x + y * y).sqrt())?;
            Some((j, k, p.mass[i] / p.rho[i], acc[i][D - 1], p.vel[i][D - 1]))
        })
        .collect())
}

impl ForceSums {
    pub fn new(geometry: &Geometry) -> ForceSums {
        let zero = vec![0.0; geometry.nz];
        ForceSums { viscous: zero.clone(), artificial: zero.clone(), other: zero, per_frame: Vec::new() }
    }

    /// Adds one snapshot's forces on the jet region, out to each band's edge (`edge`, in radial bins).
    pub fn add(&mut self, case: &Case, snap: &Snapshot, geometry: &Geometry, edge: &[usize]) -> Result<()> {
        let eval = |c: &Case| match geometry.dimension {
            2 => accelerations::<2>(c, snap, geometry),
            _ => accelerations::<3>(c, snap, geometry),
        };
        let in_region = |&&(j, k, ..): &&(usize, usize, f64, f64, f64)| k < edge[j];
        let on_region = |a: &Accelerations| {
            let mut sums = vec![0.0; geometry.nz];
            for &(j, _, volume, az, _) in a.iter().filter(in_region) {
                sums[j] += volume * az;
            }
            sums
        };
        let full = eval(case)?;
        let all = on_region(&full);
        let mut m = vec![0.0; geometry.nz];
        for &(j, _, volume, _, w) in full.iter().filter(in_region) {
            m[j] += volume * w * w;
        }
        self.per_frame.push(FrameForces { force: all.clone(), m });
        let without = |drop: fn(&mut Case)| -> Result<Vec<f64>> {
            let mut c = case.clone();
            drop(&mut c);
            Ok(on_region(&eval(&c)?))
        };
        let no_viscosity =
            if case.effects.viscosity.is_some() { without(|c| c.effects.viscosity = None)? } else { all.clone() };
        let no_artificial = if case.effects.artificial_viscosity.is_some() {
            without(|c| c.effects.artificial_viscosity = None)?
        } else {
            all.clone()
        };
        for j in 0..geometry.nz {
            let (viscous, artificial) = (all[j] - no_viscosity[j], all[j] - no_artificial[j]);
            self.viscous[j] += viscous;
            self.artificial[j] += artificial;
            self.other[j] += all[j] - viscous - artificial;
        }
        Ok(())
    }

    /// Into the profiles' columns, per unit height (and over pi in the round convention); NaN where a
    /// band has no jet, and everywhere when no snapshot was added.
    pub fn into_profiles(self, geometry: &Geometry, p: &mut Profiles) {
        let pi = if geometry.dimension == 2 { 1.0 } else { std::f64::consts::PI };
        let (frames, edge) = (self.per_frame.len(), &p.edge);
        let per_area = 1.0 / (geometry.dz * frames.max(1) as f64 * pi);
        let per_snapshot = 1.0 / (geometry.dz * pi);
        p.force_frames = self
            .per_frame
            .iter()
            .map(|f| FrameForces {
                force: f.force.iter().map(|x| x * per_snapshot).collect(),
                m: f.m.iter().map(|x| x * per_snapshot).collect(),
            })
            .collect();
        let scaled = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .zip(edge)
                .map(|(x, e)| if frames > 0 && e.is_finite() { x * per_area } else { f64::NAN })
                .collect()
        };
        p.viscous_force = scaled(self.viscous);
        p.artificial_force = scaled(self.artificial);
        p.other_force = scaled(self.other);
    }
}
