//! The state a solver starts from, whatever its backend: the particles as plain arrays (structure of
//! arrays, the form every CPU stage reads and writes and the GPU buffers mirror), the run's tallies,
//! the clock and, for a restart, the rates the state was saved with. `State::initial` holds a scene's
//! initial particles (from `init`), `State::from_snapshot` a snapshot's, checked; the CPU solver and the
//! GPU solver are each built from one (`cpu::Solver::from_state`, `gpu::solver::GpuSolver::from_state`).

use crate::output::Snapshot;
use crate::real::{Real, Vector};
use crate::scene::Case;
use crate::step::layout::{FIXED, FLUID, INFLOW, OUTLET, Scalars};

#[derive(Clone, Debug, Default)]
pub struct Particles<T, const D: usize> {
    pub pos: Vec<Vector<T, D>>,
    pub vel: Vec<Vector<T, D>>,
    pub rho: Vec<T>,
    pub mass: Vec<T>,
    pub kind: Vec<u8>,
    pub id: Vec<u64>,
    /// Transported scalars (buoyancy, tracer: see [`crate::step::Scalars`]), `scalar_count` per particle, interleaved;
    /// empty for a scene with neither.
    pub scalars: Vec<T>,
    pub scalar_count: usize,
}

impl<T: Real, const D: usize> Particles<T, D> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn with_len(n: usize) -> Self {
        Particles {
            pos: vec![[T::ZERO; D]; n],
            vel: vec![[T::ZERO; D]; n],
            rho: vec![T::ZERO; n],
            mass: vec![T::ZERO; n],
            kind: vec![FLUID; n],
            id: vec![0; n],
            scalars: Vec::new(),
            scalar_count: 0,
        }
    }

    /// The same with room for `scalar_count` scalars per particle.
    pub fn with_scalars(n: usize, scalar_count: usize) -> Self {
        Particles { scalars: vec![T::ZERO; n * scalar_count], scalar_count, ..Self::with_len(n) }
    }

    /// Keeps the particles for which `keep` is true, in order (the scalars with them).
    pub fn retain(&mut self, keep: &[bool]) {
        let mut it = keep.iter();
        self.pos.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.vel.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.rho.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.mass.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.kind.retain(|_| *it.next().unwrap());
        let mut it = keep.iter();
        self.id.retain(|_| *it.next().unwrap());
        retain_strided(&mut self.scalars, self.scalar_count, keep);
    }

    /// Appends a particle with id = its index and zero scalars.
    pub fn push(&mut self, pos: Vector<T, D>, vel: Vector<T, D>, rho: T, mass: T, kind: u8) {
        self.push_with_id(pos, vel, rho, mass, kind, self.pos.len() as u64);
    }

    pub fn push_with_id(&mut self, pos: Vector<T, D>, vel: Vector<T, D>, rho: T, mass: T, kind: u8, id: u64) {
        self.id.push(id);
        self.scalars.extend(std::iter::repeat_n(T::ZERO, self.scalar_count));
        self.pos.push(pos);
        self.vel.push(vel);
        self.rho.push(rho);
        self.mass.push(mass);
        self.kind.push(kind);
    }
}

/// Keeps the records (of `stride` values each) whose flag is true, in order.
pub fn retain_strided<V: Copy>(values: &mut Vec<V>, stride: usize, keep: &[bool]) {
    if stride == 0 {
        return;
    }
    let mut out = 0;
    for (i, &k) in keep.iter().enumerate() {
        if k {
            values.copy_within(i * stride..(i + 1) * stride, out * stride);
            out += 1;
        }
    }
    values.truncate(out * stride);
}

/// What a run has counted since t = 0 (the snapshot's counters) and the masses since its solver was built.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tally {
    /// The id the next new particle gets.
    pub next_id: u64,
    pub injected: u64,
    pub removed: u64,
    /// Particles that entered through the outlet.
    pub entered: u64,
    pub injected_mass: f64,
    pub removed_mass: f64,
    pub entered_mass: f64,
}

/// The rates a state was saved with: a solver continues from them instead of evaluating them anew.
#[derive(Clone, Debug, Default)]
pub struct SavedRates<T, const D: usize> {
    pub acc: Vec<Vector<T, D>>,
    pub drho: Vec<T>,
    /// Interleaved like `Particles::scalars`.
    pub dscalar: Vec<T>,
}

#[derive(Clone, Debug)]
pub struct State<T, const D: usize> {
    pub particles: Particles<T, D>,
    pub tally: Tally,
    pub time: f64,
    pub step: u64,
    /// None at t = 0: the solver evaluates them (`Plan::start`).
    pub rates: Option<SavedRates<T, D>>,
    /// Where each cell's particles begin in `particles` after the last sort (and the count at the
    /// end), when known; the first step's outlet transfer looks buffer particles up through them.
    pub cell_starts: Option<Vec<u32>>,
}

impl<T: Real, const D: usize> State<T, D> {
    /// A scene's initial particles at t = 0, ids from 0.
    pub fn initial(particles: Particles<T, D>) -> Self {
        let next_id = particles.id.iter().max().map_or(0, |&m| m + 1);
        State {
            particles,
            tally: Tally { next_id, ..Tally::default() },
            time: 0.0,
            step: 0,
            rates: None,
            cell_starts: None,
        }
    }

    /// The state a snapshot holds, with its rates and counters, checked against the scene: a damaged
    /// or foreign snapshot is refused with what is wrong (the step guard, which each solver runs on it
    /// next, checks positions, velocities, densities and accelerations).
    pub fn from_snapshot(case: &Case, snap: &Snapshot) -> anyhow::Result<Self> {
        anyhow::ensure!(
            snap.dimension == D,
            "the snapshot is {}-D but the scene is {D}-D: restart with the scene that made it",
            snap.dimension
        );
        let n = snap.len();
        let get = |name: &str, comps: usize| -> anyhow::Result<&Vec<f64>> {
            let f = snap.field(name).ok_or_else(|| anyhow::anyhow!("the snapshot has no `{name}` field"))?;
            anyhow::ensure!(
                f.components == comps && f.data.len() == n * comps,
                "the snapshot's `{name}` field has the wrong shape"
            );
            Ok(&f.data)
        };
        let vec = |d: &Vec<f64>| -> Vec<[T; D]> {
            (0..n).map(|i| std::array::from_fn(|k| T::from_f64(d[i * D + k]))).collect()
        };
        let scalar = |d: &Vec<f64>| -> Vec<T> { d.iter().map(|&x| T::from_f64(x)).collect() };
        let kinds = Scalars::of(case);
        let ns = kinds.count();
        // Scalars and their rates, interleaved in record order.
        let interleave = |suffix: &str| -> anyhow::Result<Vec<T>> {
            let mut out = vec![T::ZERO; n * ns];
            for (name, slot) in [("buoyancy", kinds.buoyancy), ("tracer", kinds.tracer)] {
                if let Some(k) = slot {
                    for (i, &x) in get(&format!("{name}{suffix}"), 1)?.iter().enumerate() {
                        out[i * ns + k] = T::from_f64(x);
                    }
                }
            }
            Ok(out)
        };
        let particles = Particles {
            pos: vec(get("position", D)?),
            vel: vec(get("velocity", D)?),
            rho: scalar(get("density", 1)?),
            mass: scalar(get("mass", 1)?),
            kind: snap.kind.clone(),
            id: snap.id.clone(),
            scalars: interleave("")?,
            scalar_count: ns,
        };
        check_restart_particles(&particles)?;
        // Outside the guard box a particle would be reported as having left through a side; a
        // snapshot this scene wrote keeps every particle inside it (periodic axes wrapped).
        let (lo, hi) = case.guard_box();
        let grid_lo = case.grid_lo();
        for (i, x) in particles.pos.iter().enumerate() {
            for k in 0..D {
                let (a, b) = if case.periodic[k] { (grid_lo[k], case.hi[k]) } else { (lo[k], hi[k]) };
                let xk = x[k].to_f64();
                // A rounding's worth of slack at a periodic seam.
                let slack = 1e-6 * (case.hi[k] - grid_lo[k]);
                anyhow::ensure!(
                    xk >= a - slack && xk <= b + slack,
                    "particle {} has position[{k}] = {xk:e}, outside the domain ({a}..{b}): the snapshot was not written by this scene, or is damaged",
                    particles.id[i]
                );
            }
        }
        let rates = SavedRates {
            acc: vec(get("acceleration", D)?),
            drho: scalar(get("density_rate", 1)?),
            dscalar: interleave("_rate")?,
        };
        let ns_or_1 = ns.max(1);
        let bad = |name: &str, values: &[T], per: usize| -> anyhow::Result<()> {
            match values.iter().position(|v| !v.to_f64().is_finite()) {
                Some(k) => anyhow::bail!(
                    "particle {} has a `{name}` that is not finite: the snapshot is damaged; restart from an earlier one",
                    particles.id[k / per]
                ),
                None => Ok(()),
            }
        };
        bad("density_rate", &rates.drho, 1)?;
        bad("scalar rate", &rates.dscalar, ns_or_1)?;
        bad("buoyancy or tracer", &particles.scalars, ns_or_1)?;
        let counter =
            |name: &str| snap.counter(name).ok_or_else(|| anyhow::anyhow!("the snapshot has no `{name}` counter"));
        let tally = Tally {
            injected: counter("injected")?,
            removed: counter("removed")?,
            // Snapshots from before the outlet existed have no such counter.
            entered: snap.counter("entered").unwrap_or(0),
            next_id: counter("next_id")?,
            ..Tally::default()
        };
        if let Some(&largest) = particles.id.iter().max() {
            anyhow::ensure!(
                tally.next_id > largest,
                "the snapshot's `next_id` counter is {} but it holds particle id {largest}: new particles would repeat ids; the snapshot is damaged, restart from an earlier one",
                tally.next_id
            );
        }
        anyhow::ensure!(
            snap.step < LARGEST_STEP,
            "the snapshot's step is {}, beyond any run's ({LARGEST_STEP}); the snapshot is damaged, restart from an earlier one",
            snap.step
        );
        let cell_starts = match snap.cell_starts.as_slice() {
            [] => None,
            starts => {
                let cells = case.cell_count() as usize;
                anyhow::ensure!(
                    starts.len() == cells + 1
                        && starts.windows(2).all(|w| w[0] <= w[1])
                        && starts.last() == Some(&(n as u32)),
                    "the snapshot's `restart/cell_starts` are not the starts of this scene's {cells} cells for {n} particles; the snapshot is damaged, or from another scene"
                );
                Some(starts.to_vec())
            }
        };
        Ok(State { particles, tally, time: snap.time, step: snap.step, rates: Some(rates), cell_starts })
    }
}

/// A step count no run reaches (2^53, where f64 stops counting whole numbers): a snapshot's step beyond it is
/// damaged, and a run from it would wrap its step counter.
pub const LARGEST_STEP: u64 = 1 << 53;

/// The message a solver gives when the scene's initial state fails the step guard.
pub fn initial_guard_message(case: &Case, blow_up: &impl std::fmt::Display) -> String {
    format!("{}: the initial state fails the guard: {blow_up}", case.path.display())
}

/// The message a solver gives when a snapshot's state fails the scene's step guard.
pub fn restart_guard_message(blow_up: &impl std::fmt::Display) -> String {
    format!(
        "the snapshot's state fails this scene's step guard ({blow_up}); was the snapshot written by this scene (same fluid, domain and sound speed)?"
    )
}

/// What a restart snapshot must hold for the run to mean anything: positive finite masses, known
/// particle kinds and one id per particle (ids name particles in diagnostics and the GPU's injection).
fn check_restart_particles<T: Real, const D: usize>(p: &Particles<T, D>) -> anyhow::Result<()> {
    if let Some(i) = (0..p.len()).find(|&i| !(p.mass[i].to_f64().is_finite() && p.mass[i].to_f64() > 0.0)) {
        anyhow::bail!("particle {} has mass {}: every mass must be finite and > 0", p.id[i], p.mass[i].to_f64());
    }
    if let Some(i) = (0..p.len()).find(|&i| !matches!(p.kind[i], FLUID | FIXED | INFLOW | OUTLET)) {
        anyhow::bail!(
            "particle {} has kind {}, which no stage knows (0 fluid, 1 fixed, 2 inflow, 4 outlet)",
            p.id[i],
            p.kind[i]
        );
    }
    let mut ids = p.id.clone();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        anyhow::bail!("particle id {} appears more than once: each particle needs its own id", w[0]);
    }
    Ok(())
}
