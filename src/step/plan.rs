//! The step plan: the stages one kick-drift-kick step runs for a scene's effects, as data. Both
//! backends run this list in order (`cpu::Solver::advance`, `gpu::solver::GpuSolver::advance`), the
//! stage clock names its laps by it, and `check --plan` prints it, so a test of the plan is a test of
//! what runs.

use crate::scene::Case;

/// One stage of a step. Each has a WGSL shader and a CPU twin of the same name
/// (shaders/NAME.wgsl, src/cpu/NAME.rs; `Stage::name`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Half kick (velocity, density, scalars), the predictions the rates use, and the drift.
    KickDrift,
    /// A run over several ranks: particles that crossed a slab face go to the rank that holds them.
    Migrate,
    /// The source's inflow buffer: particles crossing the base's top become fluid.
    Inject,
    /// Fluid rising into the outlet joins it; outlet particles coming down out of it become fluid.
    OutletTransfer,
    /// Particles above the open top leave.
    Remove,
    /// A run over several ranks: copies of the neighbouring ranks' particles within reach of the slab.
    Halo,
    /// Counting sort by cell: cell index and count, prefix sum, order, and the gather into cell order.
    Bin,
    Scan,
    Scatter,
    Gather,
    /// The outlet's buffer particles take the fluid's velocity below them and the ambient's density.
    Outlet,
    /// Equation of state: the neighbour records the rates pass reads.
    Eos,
    /// Kernel gradient correction: each particle's correction matrix (for the pressure and continuity
    /// terms) and normalisation of Morris's diffusion operator.
    Correction,
    /// The fused neighbour pass: every pair term of the scene's effects.
    Rates,
    /// Buoyancy along the vertical and -w N^2.
    Buoyancy,
    /// Relaxation towards rest in the layer under the top.
    Sponge,
    /// The second half kick.
    Kick,
    /// Particle shifting.
    Shift,
    /// A run over several ranks: the halo's copies are dropped.
    Trim,
    /// The reductions for the next time step and the step guard.
    Control,
}

impl Stage {
    /// The stage's name: its shader's and CPU twin's file stem (spaces for the composite ones), and
    /// the stage clock's lap.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::KickDrift => "kick, drift",
            Stage::Migrate => "migrate",
            Stage::Halo => "halo",
            Stage::Trim => "trim",
            Stage::Inject => "inject",
            Stage::OutletTransfer => "outlet transfer",
            Stage::Remove => "remove",
            Stage::Bin => "bin",
            Stage::Scan => "scan",
            Stage::Scatter => "scatter",
            Stage::Gather => "gather",
            Stage::Outlet => "outlet",
            Stage::Eos => "eos",
            Stage::Correction => "correction",
            Stage::Rates => "rates",
            Stage::Buoyancy => "buoyancy",
            Stage::Sponge => "sponge",
            Stage::Kick => "kick",
            Stage::Shift => "shift",
            Stage::Control => "control",
        }
    }

    /// The stages that sort the particles and evaluate the rates from the current state: they also
    /// run once, followed by `Control`, when a solver starts at t = 0.
    pub const fn evaluates_rates(self) -> bool {
        matches!(
            self,
            Stage::Halo
                | Stage::Bin
                | Stage::Scan
                | Stage::Scatter
                | Stage::Gather
                | Stage::Outlet
                | Stage::Eos
                | Stage::Correction
                | Stage::Rates
                | Stage::Buoyancy
                | Stage::Sponge
        )
    }

    /// What the stage does for this scene, as `check --plan` prints it.
    pub fn describe(self, case: &Case) -> String {
        let e = &case.effects;
        let scalars = super::terms::scalar_names(case);
        match self {
            Stage::KickDrift => {
                let mut quantities = "velocity, density".to_string();
                for name in &scalars {
                    quantities.push_str(", ");
                    quantities.push_str(name);
                }
                let wrap = if case.periodic.iter().any(|&p| p) { " + periodic wrap" } else { "" };
                format!("kick (half step: {quantities}), then drift{wrap}")
            }
            Stage::Inject => "inject (inflow buffer: particles crossing the base top become fluid)".into(),
            Stage::OutletTransfer => "outlet transfer (fluid rising into the outlet joins it; outlet particles descending out of it become fluid and are replaced at its top)".into(),
            Stage::Remove if e.outlet.is_some() => "remove (outlet particles above the open top)".into(),
            Stage::Remove => "remove (fluid above the open top)".into(),
            Stage::Bin => "bin (cell index and count)".into(),
            Stage::Scan => "scan (exclusive prefix sum over cells)".into(),
            Stage::Scatter => "scatter (each particle's place in cell order)".into(),
            Stage::Gather => "gather (the particle arrays into cell order)".into(),
            Stage::Outlet => "outlet (buffer particles take the fluid's velocity one h below the buffer, straight under them, and the ambient's density)".into(),
            Stage::Eos => {
                let mut s = if e.pressure.is_some() {
                    "eos (neighbour records with the pressure term p/rho^2".to_string()
                } else {
                    "eos (neighbour records, no pressure".to_string()
                };
                s.push_str(match &e.density_diffusion {
                    Some(dd) if dd.hydrostatic => "; rho - rho_H for density diffusion)",
                    Some(_) => "; rho for density diffusion)",
                    None => ")",
                });
                s
            }
            Stage::Correction if e.gradient_correction.is_some_and(|g| g.laplacian) => "correction (each fluid particle's kernel gradient correction, the inverse of sum_j V_j x_ji (x) grad_i W_ij, and the normalisation of Morris's diffusion operator)".into(),
            Stage::Correction => "correction (each fluid particle's kernel gradient correction, the inverse of sum_j V_j x_ji (x) grad_i W_ij)".into(),
            Stage::Rates => format!("rates, one neighbour pass ({})", super::terms::describe(case)),
            Stage::Buoyancy => match &e.buoyancy {
                Some(b) if b.stratification > 0.0 => "buoyancy (b along the vertical, -w N^2)".into(),
                _ => "buoyancy (b along the vertical)".into(),
            },
            Stage::Sponge if e.buoyancy.is_some() => {
                "sponge (relax w and b towards rest in the layer under the top)".into()
            }
            Stage::Sponge => "sponge (relax w towards rest in the layer under the top)".into(),
            Stage::Kick if e.body_force.is_some() => "kick (half step) + body force".into(),
            Stage::Kick => "kick (half step)".into(),
            Stage::Shift => "shift (Fickian particle shifting with Taylor correction)".into(),
            Stage::Control => "control (the next time step and the step guard)".into(),
            Stage::Migrate => "migrate (particles that crossed a slab face go to the rank that holds them)".into(),
            Stage::Halo if e.gradient_correction.is_some() => {
                "halo (copies of the neighbouring ranks' particles within two kernel supports of the slab: their correction matrices need their own supports)".into()
            }
            Stage::Halo => "halo (copies of the neighbouring ranks' particles within a kernel support of the slab)".into(),
            Stage::Trim => "trim (the halo's copies are dropped)".into(),
        }
    }
}

/// The stages of a step for one scene, in the order they run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    stages: Vec<Stage>,
}

impl Plan {
    /// The plan of a scene: the fixed skeleton of a kick-drift-kick step with the stages its
    /// effects call for, and only those.
    pub fn of(case: &Case) -> Plan {
        let e = &case.effects;
        let mut stages = vec![Stage::KickDrift];
        let optional = |on: bool, stage: Stage| on.then_some(stage);
        stages.extend(optional(case.source.is_some(), Stage::Inject));
        stages.extend(optional(e.outlet.is_some(), Stage::OutletTransfer));
        stages.extend(optional(case.open_top, Stage::Remove));
        stages.extend([Stage::Bin, Stage::Scan, Stage::Scatter, Stage::Gather]);
        stages.extend(optional(e.outlet.is_some(), Stage::Outlet));
        stages.push(Stage::Eos);
        stages.extend(optional(e.gradient_correction.is_some(), Stage::Correction));
        stages.push(Stage::Rates);
        stages.extend(optional(e.buoyancy.is_some(), Stage::Buoyancy));
        stages.extend(optional(e.sponge.is_some(), Stage::Sponge));
        stages.push(Stage::Kick);
        stages.extend(optional(e.particle_shifting.is_some(), Stage::Shift));
        stages.push(Stage::Control);
        Plan { stages }
    }

    /// The plan of a scene run over several ranks (`cpu::domain`): the particles that crossed a
    /// face move after the drift, before anything creates or removes particles; the halo arrives
    /// before the sort, and leaves before the reductions.
    pub fn over_ranks(case: &Case) -> Plan {
        let mut stages = Plan::of(case).stages;
        stages.insert(1, Stage::Migrate);
        let bin = stages.iter().position(|&s| s == Stage::Bin).expect("every plan sorts");
        stages.insert(bin, Stage::Halo);
        let control = stages.len() - 1;
        stages.insert(control, Stage::Trim);
        Plan { stages }
    }

    /// The stages of a step, in order.
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    pub fn contains(&self, stage: Stage) -> bool {
        self.stages.contains(&stage)
    }

    /// What a solver starting at t = 0 runs once: the stages that evaluate the rates, then `Control`.
    pub fn start(&self) -> impl Iterator<Item = Stage> + '_ {
        self.stages.iter().copied().filter(|s| s.evaluates_rates() || matches!(s, Stage::Trim | Stage::Control))
    }

    /// The stages' names in order (the stage clock's laps of one step).
    pub fn names(&self) -> Vec<&'static str> {
        self.stages.iter().map(|s| s.name()).collect()
    }

    /// One line per stage, as `check --plan` prints them.
    pub fn describe(&self, case: &Case) -> Vec<String> {
        self.stages.iter().map(|s| s.describe(case)).collect()
    }
}

/// The state a solver holds for a stage of its plan. A solver builds that state from the same effects
/// as `Plan::of`, so a stage without it is a solver out of step with its plan: it stops here instead of
/// skipping the stage unseen.
pub fn planned<X>(state: &Option<X>, stage: Stage) -> &X {
    state.as_ref().unwrap_or_else(|| panic!("the plan runs `{}` but the solver holds none of its state", stage.name()))
}
