//! The CPU solver: owns the particle state and every scratch buffer (allocated once, so the time loop
//! allocates nothing) and runs one kick-drift-kick step as the scene's plan (`step::Plan`) says.

use super::bin::bin;
use super::buoyancy::{BuoyancyInput, buoyancy};
use super::control::{control, locate};
use super::correction::correction;
use super::domain::{Domain, keep_range, split_state};
use super::eos::{DiffusionReference, EquationOfState, diffusion_density, eos};
use super::gather::{gather, gather_one, gather_strided};
use super::grid::Grid;
use super::inject::{Inflow, Predicted, base_excess, inject, leaves_at_top, number_alone, number_over_ranks, remove};
use super::integrate::{Wrap, drift, kick, predict};
use super::outlet::{Outlet, OutletInput, outlet, outlet_transfer};
use super::particles::{Neighbour, Particles, Rates};
use super::rates::{RatesInput, RatesParams, rates};
use super::scan::scan;
use super::scatter::scatter_order;
use super::shift::shift;
use super::sponge::{SpongeInput, SpongeParams, sponge};
use crate::output::{Field, Snapshot};
use crate::real::{Real, Vector};
use crate::scene::{Case, DtLimit};
use crate::step::guard::{self, BlowUp};
use crate::step::layout::{FLUID, Scalars};
use crate::step::plan::planned;
use crate::step::state::{SavedRates, State, Tally, initial_guard_message, restart_guard_message};
use crate::step::{Plan, Stage, StageClock, Stepper};

pub struct Solver<T: Real, const D: usize> {
    pub case: Case,
    /// The stages of a step, in order.
    plan: Plan,
    params: RatesParams<T, D>,
    eos: Option<EquationOfState<T>>,
    grid: Grid<T, D>,
    wrap: Wrap<T, D>,
    pub state: Particles<T, D>,
    sorted: Particles<T, D>,
    pub rates: Rates<T, D>,
    /// Which scalars the particles carry (buoyancy, tracer).
    pub scalars: Scalars,
    /// Predicted velocity, density and scalars for the rates pass, with their sorted copies.
    pred: Predicted<T, D>,
    pred_sorted: Predicted<T, D>,
    inflow: Option<Inflow<T, D>>,
    outlet: Option<Outlet<T>>,
    outlet_scratch: Vec<(usize, Vector<T, D>)>,
    /// Height of the open top (fluid at or above it is removed).
    open_top: Option<T>,
    keep: Vec<bool>,
    crossing: Vec<(u64, usize)>,
    /// The box fluid must stay in ([`Case::guard_box`]).
    guard_box: (Vector<T, D>, Vector<T, D>),
    /// Particles injected and removed since t = 0, and the id the next injected particle gets.
    pub injected: u64,
    pub removed: u64,
    pub next_id: u64,
    /// Mass injected and removed since this solver was built (not kept in snapshots): the mass balance
    /// is sum m = initial + injected - removed.
    pub injected_mass: f64,
    pub removed_mass: f64,
    /// Particles that entered through the outlet (where the flow comes down through the top) since
    /// t = 0, and their mass since this solver was built: they join the mass balance's injected side.
    pub entered: u64,
    pub entered_mass: f64,
    /// The density diffusion's reference profile rho_H, and rho - rho_H per particle (cell order).
    diffusion_reference: Option<DiffusionReference<T>>,
    diffusion_density: Vec<T>,
    /// Neighbour records (position, predicted velocity and density, mass, p/rho^2) from the `eos` stage.
    neighbours: Vec<Neighbour<T, D>>,
    /// Each particle's kernel gradient correction and diffusion normalisation, `correction::stride(D)`
    /// values in cell order (the `correction` stage).
    correction: Vec<T>,
    cell: Vec<u32>,
    count: Vec<u32>,
    start: Vec<u32>,
    next: Vec<u32>,
    order: Vec<u32>,
    pub time: f64,
    pub step: u64,
    /// The stable time step for the next step, and the limit that sets it.
    pub dt: f64,
    pub dt_limit: DtLimit,
    /// Largest fluid speed after the last step.
    pub max_speed: f64,
    /// Wall time per stage, when `bench --stages` asks for it.
    pub clock: StageClock,
    /// On one rank of several: its slab (`cpu::domain`); the counters above are this rank's.
    domain: Option<Domain>,
}

impl<T: Real, const D: usize> Solver<T, D> {
    /// A solver at t = 0 for the initial particles; computes the initial rates and time step.
    pub fn new(case: &Case, particles: Particles<T, D>) -> Result<Self, BlowUp> {
        Self::start(case, State::initial(particles))
    }

    /// The whole grid of a scene.
    fn whole_grid(case: &Case) -> Grid<T, D> {
        Grid::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h)
    }

    /// A solver continuing from a snapshot: state and rates exactly as they were saved.
    pub fn from_snapshot(case: &Case, snap: &Snapshot) -> anyhow::Result<Self> {
        Self::from_state(case, State::from_snapshot(case, snap)?)
    }

    /// A solver for a state: one without rates starts (its rates and time step evaluated), one with
    /// them continues, after the step guard has checked it.
    pub fn from_state(case: &Case, state: State<T, D>) -> anyhow::Result<Self> {
        let (domain, state) = split_state(case, state)?;
        let State { particles, tally, time, step, rates, cell_starts } = state;
        let Some(saved) = rates else {
            let state = State { particles, tally, time, step, rates: None, cell_starts };
            return Self::start_on(case, state, domain)
                .map_err(|b| anyhow::anyhow!("{}", initial_guard_message(case, &b)));
        };
        let mut s = Self::assemble(case, particles, time, step, domain);
        s.set_tally(tally);
        s.rates.acc = saved.acc;
        s.rates.drho = saved.drho;
        s.rates.dscalar = saved.dscalar;
        if let Some(starts) = cell_starts {
            s.start = starts;
        }
        s.control().map_err(|b| anyhow::anyhow!("{}", restart_guard_message(&b)))?;
        Ok(s)
    }

    /// The solver's state now, rates and last sort included (a GPU solver built from it continues
    /// exactly where this one is: `gpu::solver::GpuSolver::from_cpu`).
    pub fn state_now(&self) -> State<T, D> {
        State {
            particles: self.state.clone(),
            tally: self.tally(),
            time: self.time,
            step: self.step,
            rates: Some(SavedRates {
                acc: self.rates.acc.clone(),
                drho: self.rates.drho.clone(),
                dscalar: self.rates.dscalar.clone(),
            }),
            cell_starts: Some(self.start.clone()),
        }
    }

    pub fn tally(&self) -> Tally {
        Tally {
            next_id: self.next_id,
            injected: self.injected,
            removed: self.removed,
            entered: self.entered,
            injected_mass: self.injected_mass,
            removed_mass: self.removed_mass,
            entered_mass: self.entered_mass,
        }
    }

    fn set_tally(&mut self, t: Tally) {
        self.next_id = t.next_id;
        self.injected = t.injected;
        self.removed = t.removed;
        self.entered = t.entered;
        self.injected_mass = t.injected_mass;
        self.removed_mass = t.removed_mass;
        self.entered_mass = t.entered_mass;
    }

    /// At the state's time with its rates to evaluate: the plan's start (`Plan::start`).
    fn start(case: &Case, state: State<T, D>) -> Result<Self, BlowUp> {
        match split_state(case, state) {
            Ok((domain, state)) => Self::start_on(case, state, domain),
            Err(e) => Err(BlowUp { quantity: "count", particle_id: 0, detail: format!("{e:#}") }),
        }
    }

    fn start_on(case: &Case, state: State<T, D>, domain: Option<Domain>) -> Result<Self, BlowUp> {
        let mut s = Self::assemble(case, state.particles, state.time, state.step, domain);
        s.set_tally(state.tally);
        s.pred.vel.copy_from_slice(&s.state.vel);
        s.pred.rho.copy_from_slice(&s.state.rho);
        s.pred.scalars.copy_from_slice(&s.state.scalars);
        for stage in s.plan.clone().start() {
            s.run_stage(stage, 0.0)?;
        }
        Ok(s)
    }

    fn assemble(case: &Case, state: Particles<T, D>, time: f64, step: u64, domain: Option<Domain>) -> Self {
        let n = state.len();
        let whole = Self::whole_grid(case);
        let grid = match &domain {
            Some(d) => d.grid(whole),
            None => whole,
        };
        let cells = grid.cell_count();
        let e = &case.effects;
        let scalars = Scalars::of(case);
        let ns = scalars.count();
        let predicted =
            |n: usize| Predicted { vel: vec![[T::ZERO; D]; n], rho: vec![T::ZERO; n], scalars: vec![T::ZERO; n * ns] };
        Solver {
            plan: if domain.is_some() { Plan::over_ranks(case) } else { Plan::of(case) },
            params: RatesParams::of(case),
            eos: e.pressure.as_ref().map(|p| EquationOfState::new(p, case.rho0, case.c0)),
            wrap: Wrap { periodic: grid.periodic, lo: grid.lo, length: grid.length },
            grid,
            sorted: Particles::with_scalars(n, ns),
            rates: {
                let mut r = Rates::with_len(n, e.particle_shifting.is_some());
                r.dscalar = vec![T::ZERO; n * ns];
                r
            },
            scalars,
            pred: predicted(n),
            pred_sorted: predicted(n),
            inflow: Inflow::new(case, scalars),
            outlet: Outlet::new(case),
            outlet_scratch: Vec::new(),
            open_top: case.open_top.then(|| T::from_f64(case.hi[D - 1])),
            keep: Vec::new(),
            crossing: Vec::new(),
            guard_box: {
                let (lo, hi) = case.guard_box();
                (std::array::from_fn(|k| T::from_f64(lo[k])), std::array::from_fn(|k| T::from_f64(hi[k])))
            },
            injected: 0,
            removed: 0,
            next_id: 0,
            injected_mass: 0.0,
            removed_mass: 0.0,
            entered: 0,
            entered_mass: 0.0,
            clock: StageClock::default(),
            diffusion_reference: e.density_diffusion.map(|_| DiffusionReference::new(case)),
            diffusion_density: if e.density_diffusion.is_some() { vec![T::ZERO; n] } else { Vec::new() },
            neighbours: vec![Neighbour::default(); n],
            correction: Vec::new(),
            cell: vec![0; n],
            count: vec![0; cells],
            start: vec![0; cells + 1],
            next: vec![0; cells],
            order: vec![0; n],
            state,
            time,
            step,
            dt: 0.0,
            dt_limit: DtLimit::Acoustic,
            max_speed: 0.0,
            case: case.clone(),
            domain,
        }
    }

    /// The base's excess density that the inflow buffer adds (`inject::base_excess`), in a scene with a source.
    pub fn base_excess(&self) -> Option<T> {
        self.inflow.as_ref().map(|i| i.excess)
    }

    pub fn len(&self) -> usize {
        self.state.len()
    }

    pub fn is_empty(&self) -> bool {
        self.state.is_empty()
    }

    /// Where each cell's particles begin in the state after the last sort (and the count at the end).
    pub fn cell_starts(&self) -> &[u32] {
        &self.start
    }

    /// Matches every per-particle scratch array to the particle count, which injection and removal
    /// change (amortised: capacity is kept).
    fn resize_scratch(&mut self) {
        let n = self.state.len();
        if self.sorted.len() == n && self.rates.acc.len() == n {
            return;
        }
        let ns = self.scalars.count();
        let s = &mut self.sorted;
        s.pos.resize(n, [T::ZERO; D]);
        s.vel.resize(n, [T::ZERO; D]);
        s.rho.resize(n, T::ZERO);
        s.mass.resize(n, T::ZERO);
        s.kind.resize(n, FLUID);
        s.id.resize(n, 0);
        s.scalars.resize(n * ns, T::ZERO);
        let p = &mut self.pred_sorted;
        p.vel.resize(n, [T::ZERO; D]);
        p.rho.resize(n, T::ZERO);
        p.scalars.resize(n * ns, T::ZERO);
        self.rates.resize(n, ns);
        self.neighbours.resize(n, Neighbour::default());
        if self.diffusion_reference.is_some() {
            self.diffusion_density.resize(n, T::ZERO);
        }
        self.cell.resize(n, 0);
        self.order.resize(n, 0);
    }

    /// The stages of a step, in order.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// One kick-drift-kick step of length dt: the plan's stages in order.
    pub fn advance(&mut self, dt: f64) -> Result<(), BlowUp> {
        self.clock.begin_step();
        for k in 0..self.plan.stages().len() {
            let stage = self.plan.stages()[k];
            if stage == Stage::Control {
                // The step is taken: the guard judges the state at its end.
                self.time += dt;
                self.step += 1;
            }
            let result = self.run_stage(stage, dt);
            self.clock.lap(stage);
            result?;
        }
        Ok(())
    }

    /// Advances to time t exactly (the last step shortened to land on it: `step::advance_to`).
    pub fn advance_to(&mut self, t: f64) -> Result<(), BlowUp> {
        crate::step::advance_to(self, t).expect("the CPU solver has no device to fail")
    }

    /// Runs one stage of a step of length dt (the CPU twin of shaders/NAME.wgsl, `Stage::name`);
    /// `advance` runs the plan's, and the stage-by-stage twin tests one at a time.
    pub fn run_stage(&mut self, stage: Stage, dt: f64) -> Result<(), BlowUp> {
        let half = T::from_f64(0.5 * dt);
        match stage {
            Stage::KickDrift => {
                kick(&mut self.state, &self.rates, half);
                predict(&self.state, &self.rates, half, &mut self.pred);
                drift(&mut self.state, T::from_f64(dt), &self.wrap);
            }
            Stage::Migrate => self.migrate(),
            Stage::Inject => self.inject(),
            Stage::OutletTransfer => self.outlet_transfer(),
            Stage::Remove => self.remove(),
            Stage::Halo => {
                planned(&self.domain, stage);
                let mut d = self.domain.take().expect("planned");
                d.halo(&self.grid, &mut self.state, &mut self.pred, crate::ranks::world());
                self.domain = Some(d);
            }
            Stage::Trim => self.trim(),
            Stage::Bin => {
                self.resize_scratch();
                bin(&self.grid, &self.state.pos, &mut self.cell, &mut self.count);
            }
            Stage::Scan => scan(&self.count, &mut self.start),
            Stage::Scatter => scatter_order(&self.cell, &self.start, &mut self.next, &mut self.order),
            Stage::Gather => self.gather(),
            Stage::Outlet => self.outlet(),
            Stage::Eos => {
                eos(self.eos.as_ref(), &self.state, &self.pred.vel, &self.pred.rho, &mut self.neighbours);
                if let Some(reference) = &self.diffusion_reference {
                    diffusion_density(reference, &self.state.pos, &self.pred.rho, &mut self.diffusion_density);
                }
            }
            Stage::Correction => correction(
                &self.params.kernel,
                &self.grid,
                &self.start,
                &self.state.kind,
                &self.neighbours,
                &mut self.correction,
            ),
            Stage::Rates => {
                let input = RatesInput {
                    params: &self.params,
                    grid: &self.grid,
                    start: &self.start,
                    kind: &self.state.kind,
                    neighbours: &self.neighbours,
                    scalars: &self.pred.scalars,
                    diffusion_density: &self.diffusion_density,
                    correction: &self.correction,
                };
                rates(self.scalars.count(), &input, &mut self.rates);
            }
            Stage::Buoyancy => self.buoyancy(),
            Stage::Sponge => self.sponge(),
            Stage::Kick => kick(&mut self.state, &self.rates, half),
            Stage::Shift => {
                let a = *planned(&self.case.effects.particle_shifting, Stage::Shift);
                let h = self.params.kernel.h;
                let coefficient = T::from_f64(a * dt * self.max_speed) * h;
                shift(&mut self.state, &self.rates.shift, coefficient, h, &self.wrap);
            }
            Stage::Control => self.control()?,
        }
        Ok(())
    }

    /// How new particles are numbered: among this rank's, or among every rank's.
    fn numbering(&self) -> impl Fn(&[(u64, usize)]) -> (Vec<u64>, u64) + use<T, D> {
        let parallel = self.domain.is_some();
        move |c: &[(u64, usize)]| if parallel { number_over_ranks(crate::ranks::world(), c) } else { number_alone(c) }
    }

    /// Particles that crossed a slab face go to the rank that holds them (`cpu::domain`).
    fn migrate(&mut self) {
        planned(&self.domain, Stage::Migrate);
        let ranks = crate::ranks::world();
        let d = self.domain.as_mut().expect("planned");
        let window = d.window(d.rank);
        if self.step > 0 && self.step.is_multiple_of(super::domain::REBALANCE_EVERY) {
            d.rebalance(&self.case, &self.grid, &self.state.pos, ranks);
        }
        let (arrived, left) = d.migrate(&self.grid, &mut self.state, &mut self.pred, ranks);
        // The last sort's cell starts, which the outlet transfer reads in the cells under the top,
        // far above the faces: the particles there moved by what arrived below them less what left.
        let moved = |s: u32| (s as i64 + arrived as i64 - left as i64).max(0) as u32;
        if d.window(d.rank) == window {
            for s in self.start.iter_mut() {
                *s = moved(*s);
            }
            return;
        }
        // New slabs: this rank's grid is cut to its new window; the cells both windows hold keep
        // their starts (the others, away from the outlet, are left empty).
        let (old_first, new_first) = (window.0, d.window(d.rank).0);
        self.grid = d.grid(Self::whole_grid(&self.case));
        let cells = self.grid.cell_count();
        let layer = d.layer_cells as isize;
        let old = std::mem::take(&mut self.start);
        let mut start = vec![0u32; cells + 1];
        let mut last = 0;
        for (c, s) in start.iter_mut().enumerate() {
            let at = c as isize + (new_first - old_first) * layer;
            if at >= 0 && (at as usize) < old.len() {
                last = moved(old[at as usize]).max(last);
            }
            *s = last;
        }
        self.start = start;
        self.count = vec![0; cells];
        self.next = vec![0; cells];
    }

    /// A run over several ranks: the busiest rank's load over the mean above which the slabs are
    /// split again (`cpu::domain::Domain::rebalance`; ignored on one rank).
    pub fn set_rebalance_above(&mut self, ratio: f64) {
        if let Some(d) = self.domain.as_mut() {
            d.rebalance_above = ratio;
        }
    }

    /// How often the slabs were split again (0 on one rank).
    pub fn rebalanced(&self) -> u64 {
        self.domain.as_ref().map_or(0, |d| d.rebalanced)
    }

    /// Drops the halo's copies after the step: this rank's particles are its slab's cells, a
    /// contiguous range after the sort.
    fn trim(&mut self) {
        let d = planned(&self.domain, Stage::Trim);
        let range = d.owned(&self.start);
        let ns = self.scalars.count();
        let s = &mut self.state;
        keep_range(&mut s.pos, range, 1);
        keep_range(&mut s.vel, range, 1);
        keep_range(&mut s.rho, range, 1);
        keep_range(&mut s.mass, range, 1);
        keep_range(&mut s.kind, range, 1);
        keep_range(&mut s.id, range, 1);
        keep_range(&mut s.scalars, range, ns);
        keep_range(&mut self.pred.vel, range, 1);
        keep_range(&mut self.pred.rho, range, 1);
        keep_range(&mut self.pred.scalars, range, ns);
        let r = &mut self.rates;
        keep_range(&mut r.acc, range, 1);
        keep_range(&mut r.drho, range, 1);
        keep_range(&mut r.dscalar, range, ns);
        if !r.shift.is_empty() {
            keep_range(&mut r.shift, range, 1);
        }
        let own = (range.1 - range.0) as u32;
        for s in self.start.iter_mut() {
            *s = s.saturating_sub(range.0 as u32).min(own);
        }
    }

    fn inject(&mut self) {
        let inflow = planned(&self.inflow, Stage::Inject);
        let before = self.state.len();
        let numbering = self.numbering();
        self.injected +=
            inject(&mut self.state, &mut self.pred, inflow, &mut self.next_id, &mut self.crossing, &numbering) as u64;
        // Each injection appends one new inflow particle with the mass of the one that became fluid.
        self.injected_mass += self.state.mass[before..].iter().map(|m| m.to_f64()).sum::<f64>();
    }

    fn outlet_transfer(&mut self) {
        let o = planned(&self.outlet, Stage::OutletTransfer);
        let numbering = self.numbering();
        let entered = outlet_transfer(
            &mut self.state,
            &mut self.pred,
            o,
            (&self.grid, &self.start),
            &mut self.next_id,
            &mut self.crossing,
            &numbering,
        );
        self.entered += entered.count as u64;
        self.entered_mass += entered.mass;
    }

    fn remove(&mut self) {
        let top = *planned(&self.open_top, Stage::Remove);
        // The particles `remove` takes (fluid or outlet at or above the top), weighed before they go.
        let v = D - 1;
        let st = &self.state;
        let leaving: f64 = (0..st.len())
            .filter(|&i| leaves_at_top(st.kind[i]) && st.pos[i][v] >= top)
            .map(|i| st.mass[i].to_f64())
            .sum();
        let removed = remove(&mut self.state, &mut self.pred, top, &mut self.keep) as u64;
        self.removed += removed;
        if removed > 0 {
            self.removed_mass += leaving;
        }
    }

    /// The state and the predicted values into cell order.
    fn gather(&mut self) {
        gather(&self.state, &self.order, &mut self.sorted);
        std::mem::swap(&mut self.state, &mut self.sorted);
        let ns = self.scalars.count();
        gather_one(&self.pred.vel, &self.order, &mut self.pred_sorted.vel);
        gather_one(&self.pred.rho, &self.order, &mut self.pred_sorted.rho);
        gather_strided(&self.pred.scalars, ns, &self.order, &mut self.pred_sorted.scalars);
        std::mem::swap(&mut self.pred, &mut self.pred_sorted);
    }

    /// The outlet's buffer particles take the fluid's velocity one h below it and the ambient's
    /// density (`cpu::outlet`), before the rates use them.
    fn outlet(&mut self) {
        let o = planned(&self.outlet, Stage::Outlet);
        let input = OutletInput { outlet: o, kernel: &self.params.kernel, grid: &self.grid, start: &self.start };
        outlet(&input, &mut self.state, &mut self.pred, &mut self.outlet_scratch);
    }

    fn buoyancy(&mut self) {
        let index = *planned(&self.scalars.buoyancy, Stage::Buoyancy);
        let b = planned(&self.case.effects.buoyancy, Stage::Buoyancy);
        let input = BuoyancyInput {
            kind: &self.state.kind,
            vel: &self.pred.vel,
            scalars: &self.pred.scalars,
            stride: self.scalars.count(),
            index,
            n_squared: T::from_f64(b.stratification * b.stratification),
        };
        buoyancy(&input, &mut self.rates);
    }

    fn sponge(&mut self) {
        let sp = planned(&self.case.effects.sponge, Stage::Sponge);
        let top = self.case.hi[D - 1];
        let input = SpongeInput {
            params: SpongeParams {
                bottom: T::from_f64(top - sp.thickness),
                inv_thickness: T::from_f64(1.0 / sp.thickness),
                rate: T::from_f64(sp.rate),
            },
            kind: &self.state.kind,
            pos: &self.state.pos,
            vel: &self.pred.vel,
            scalars: &self.pred.scalars,
            stride: self.scalars.count(),
            buoyancy: self.scalars.buoyancy,
        };
        sponge(&input, &mut self.rates);
    }

    /// The step's reductions (`cpu::control`), the guard and the next time step (`step::guard`).
    fn control(&mut self) -> Result<(), BlowUp> {
        let reduction = control(&self.state, &self.rates, &self.guard_box, self.case.rho0);
        let mut lookup = |at| locate(&self.state, self.case.rho0, at);
        let (dt, limit, max_speed) = match self.domain {
            Some(_) => guard::check_over_ranks(&self.case, &reduction, &mut lookup, crate::ranks::world())?,
            None => guard::check(&self.case, &reduction, &mut lookup)?,
        };
        if let Some(inflow) = &mut self.inflow {
            inflow.excess = base_excess(&self.state, inflow);
        }
        self.dt = dt;
        self.max_speed = max_speed;
        self.dt_limit = limit;
        Ok(())
    }

    /// This rank's particles (the whole run's on one rank): over several ranks each writes its own
    /// part of a snapshot (`output::snapshot`), with its cell starts counted from its first particle.
    pub fn snapshot(&self) -> Snapshot {
        let mut own = self.own_snapshot();
        if let (Some(d), false) = (&self.domain, own.cell_starts.is_empty()) {
            own.cell_starts = d.own_cell_starts(&self.start);
            own.cell_starts.push(own.len() as u32);
        }
        own
    }

    /// The particles in the whole run (every rank's).
    pub fn whole_len(&self) -> usize {
        match &self.domain {
            Some(_) => crate::ranks::world().gather(&[self.len() as f64]).iter().map(|c| c[0] as usize).sum(),
            None => self.len(),
        }
    }

    fn own_snapshot(&self) -> Snapshot {
        let s = &self.state;
        let vec = |v: &[[T; D]]| v.iter().flat_map(|x| x.iter().map(|c| c.to_f64())).collect::<Vec<f64>>();
        let scalar = |v: &[T]| v.iter().map(|c| c.to_f64()).collect::<Vec<f64>>();
        let pressure: Vec<f64> = match &self.eos {
            Some(e) => s.rho.iter().map(|&r| e.pressure(r).to_f64()).collect(),
            None => vec![0.0; s.len()],
        };
        let field = |name: &str, components, data| Field { name: name.to_string(), components, data };
        let mut fields = vec![
            field("position", D, vec(&s.pos)),
            field("velocity", D, vec(&s.vel)),
            field("density", 1, scalar(&s.rho)),
            field("pressure", 1, pressure),
            field("mass", 1, scalar(&s.mass)),
            field("acceleration", D, vec(&self.rates.acc)),
            field("density_rate", 1, scalar(&self.rates.drho)),
        ];
        let ns = self.scalars.count();
        let column = |v: &[T], k: usize| v.iter().skip(k).step_by(ns).map(|c| c.to_f64()).collect::<Vec<f64>>();
        for (name, slot) in [("buoyancy", self.scalars.buoyancy), ("tracer", self.scalars.tracer)] {
            if let Some(k) = slot {
                fields.push(field(name, 1, column(&s.scalars, k)));
                fields.push(field(&format!("{name}_rate"), 1, column(&self.rates.dscalar, k)));
            }
        }
        Snapshot {
            dimension: D,
            time: self.time,
            step: self.step,
            scene: self.case.text.clone(),
            scene_file: self.case.file_name(),
            fields,
            kind: s.kind.clone(),
            id: s.id.clone(),
            counters: vec![
                ("injected".into(), self.injected),
                ("removed".into(), self.removed),
                ("entered".into(), self.entered),
                ("next_id".into(), self.next_id),
            ],
            cell_starts: if self.case.effects.outlet.is_some() { self.start.clone() } else { Vec::new() },
        }
    }
}

impl<T: Real, const D: usize> Stepper for Solver<T, D> {
    fn time(&self) -> f64 {
        self.time
    }
    fn step(&self) -> u64 {
        self.step
    }
    fn dt(&self) -> (f64, DtLimit) {
        (self.dt, self.dt_limit)
    }
    fn particles(&self) -> usize {
        self.whole_len()
    }
    fn advance(&mut self, dt: f64) -> anyhow::Result<Result<(), BlowUp>> {
        Ok(Solver::advance(self, dt))
    }
    fn snapshot(&self) -> anyhow::Result<Snapshot> {
        Ok(Solver::snapshot(self))
    }
    fn exchange_report(&self) -> Option<String> {
        let d = self.domain.as_ref()?;
        let record = super::domain::record_len::<D>(self.scalars.count()) * 8;
        let sent = super::domain::traffic_report(&d.sent, record, crate::ranks::world());
        Some(format!("{sent}; slabs split again {} times", d.rebalanced))
    }
}
