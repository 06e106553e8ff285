//! The GPU solver: the particles stay in GPU buffers for the whole run; one step records the stages
//! of the scene's plan (`step::Plan`, the list the CPU solver runs too) into one submission. The
//! control stage chooses the next time step on the device, so the host submits several steps ahead
//! (`Stepper::advance_towards`) and reads each step's reduction, counters and time step back
//! afterwards from a ring of mappable buffers (`control::READ_BACK_BYTES`); it waits for the device
//! only when the ring is full, and takes the last steps before a snapshot or the end one at a time to
//! land on it. Snapshots read the particle buffers back.
//! The buffers hold a fixed number of slots (`Case::capacity`): injection fills free slots, removal
//! frees them, and the sort keeps the particles in the first slots (shaders/common/particle.wgsl).

use super::GpuContext;
use super::bin::GpuBin;
use super::buoyancy::{BuoyancyBuffers, GpuBuoyancy};
use super::control::{self, BaseLayer, Clock, ControlBuffers, ControlResult, GpuControl, TimeStepRule};
use super::correction::{CorrectionBuffers, GpuCorrection};
use super::dispatch::PingPong;
use super::domain::{Exchange, GpuDomain};
use super::eos::{EosBuffers, GpuEos};
use super::gather::GpuGather;
use super::grid::GridUniform;
use super::inject::{self as tally, GpuInject, GpuRemove, InflowSpec, InjectBuffers};
use super::integrate::{GpuIntegrate, ParticleBuffers, StepUniform};
use super::outlet::{GpuOutlet, OutletBuffers, OutletSpec};
use super::rates::{GpuRates, RatesBuffers};
use super::rebalance;
use super::scan::GpuScan;
use super::scatter::GpuScatter;
use super::shift::{GpuShift, ShiftUniform};
use super::sponge::{GpuSponge, SpongeBuffers};
use crate::cpu::Solver;
use crate::cpu::domain::{Domain, split_state};
use crate::cpu::eos::EquationOfState;
use crate::cpu::grid::Grid;
use crate::output::{Field, Snapshot};
use crate::scene::{Case, DtLimit};
use crate::step::guard::{self, BlowUp, Locate, NonFinite, Particle, Reduction};
use crate::step::layout::{FREE_SLOT, INFLOW, OUTLET, Scalars, counter};
use crate::step::plan::planned;
use crate::step::state::{Particles, State, Tally, initial_guard_message, restart_guard_message};
use crate::step::{Plan, Stage, StageClock, Stepper};
use crate::step::{StepDone, end_slack, reached, step_towards};
use anyhow::{Context, Result, ensure};
use glam::{UVec4, Vec4};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;
use std::sync::mpsc::Receiver;

pub struct GpuSolver<'a, const D: usize> {
    ctx: &'a GpuContext,
    pub case: Case,
    /// The stages of a step, in order.
    plan: Plan,
    /// Particle slots in every particle buffer.
    slots: u32,
    /// The run's counters as last read back (next id, injected, removed, live particles, slots needed).
    counters: [u32; counter::COUNT],
    counters_buffer: wgpu::Buffer,
    /// The unit of the mass tallies in the counters (`inject::mass_unit`).
    mass_unit: f64,
    inject: Option<GpuInject>,
    remove: Option<GpuRemove>,
    buoyancy: Option<GpuBuoyancy>,
    sponge: Option<GpuSponge>,
    outlet: Option<GpuOutlet>,
    /// Offset of start[cells] (the first free slot after the sort) in the cell-start buffer.
    live_offset: u64,
    /// Which of `pos` and `sorted[0]` (and each such pair) holds the particles: the gather writes the
    /// other, and the roles swap.
    ping_pong: Arc<PingPong>,
    /// The particle buffers as uploaded, and the second set the gathers write (`ping_pong`).
    arrays: Arrays,
    sorted: Vec<wgpu::Buffer>,
    /// Cell key, cell count, cell start, sort order and p/rho^2: only the stages' bind groups use
    /// them, but the solver keeps them so that `buffer_bytes` can count them.
    work: [wgpu::Buffer; 5],
    integrate: GpuIntegrate,
    bin: GpuBin,
    scan: GpuScan,
    scatter: GpuScatter,
    gathers: Vec<GpuGather>,
    eos: GpuEos,
    correction: Option<GpuCorrection>,
    rates: GpuRates,
    shift: Option<(GpuShift, wgpu::Buffer)>,
    control: GpuControl,
    /// Largest fluid speed after the last step (sets the shifting distance, as on the CPU).
    max_speed: f64,
    /// The read-back slot of the next step submitted (`control::RING`).
    ring: usize,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub dt_limit: DtLimit,
    /// Time per stage, when `bench --stages` asks for it.
    pub clock: StageClock,
    /// The stage clock's timestamps, on a device that writes them inside an encoder.
    timestamps: Option<Timestamps>,
    /// On one rank of several: its slab and the stages `migrate`, `halo` and `trim` (src/gpu/domain.rs).
    domain: Option<GpuDomain>,
    /// Over ranks: the next id when this step began (the step's new ids are numbered over the ranks).
    step_first_id: Option<u32>,
    /// The time the slots hold the inflow to (a rebalancing sizes the new slabs' slots for it).
    t_end: f64,
}

/// One timestamp before the step's first stage and one after each stage (`bench --stages`).
struct Timestamps {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    read: wgpu::Buffer,
    count: u32,
}

impl Timestamps {
    fn new(ctx: &GpuContext, stages: usize) -> Timestamps {
        let count = stages as u32 + 1;
        let bytes = 8 * count as u64;
        let buffer = |label, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage,
                mapped_at_creation: false,
            })
        };
        Timestamps {
            queries: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("stage timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count,
            }),
            resolved: buffer("stage timestamps", wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC),
            read: buffer("stage timestamps read-back", wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST),
            count,
        }
    }
}

/// A step submitted and not yet read back: its read-back slot, its submission, the map request, and
/// the dt the host chose for it (none: the device's).
struct InFlight {
    ring: usize,
    submission: wgpu::SubmissionIndex,
    mapped: Receiver<Result<(), wgpu::BufferAsyncError>>,
    host_dt: Option<f64>,
    /// Whether the step wrote stage timestamps.
    timed: bool,
}

/// Snapshot fields of the particles in slot order, free slots left out.
pub(super) struct Live {
    pub(super) pos: Vec<[f32; 4]>,
    pub(super) vel: Vec<[f32; 4]>,
    pub(super) acc: Vec<[f32; 4]>,
    pub(super) kind: Vec<u32>,
    pub(super) id: Vec<u32>,
    pub(super) scal: Vec<[f32; 4]>,
    pub(super) dscal: Vec<[f32; 2]>,
}

/// The particle buffers as uploaded (the first of each ping-pong pair), each of `slots` entries.
struct Arrays {
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    acc: wgpu::Buffer,
    pred: wgpu::Buffer,
    kind: wgpu::Buffer,
    id: wgpu::Buffer,
    /// Scalars (vec4: state, predictions), their sorted copy and their rates (vec2), when carried.
    scalars: Option<[wgpu::Buffer; 3]>,
}

/// A buffer holding `data`.
fn upload(ctx: &GpuContext, label: &str, data: &[u8]) -> wgpu::Buffer {
    let b = ctx.storage_buffer(label, data.len() as u64);
    ctx.queue.write_buffer(&b, 0, data);
    b
}

/// The state's particles (and rates, when it has them) in `slots` slots, the free ones after them.
fn upload_particles<const D: usize>(ctx: &GpuContext, state: &State<f32, D>, slots: u32) -> Arrays {
    let st = &state.particles;
    let n = st.len();
    let upload = |label: &str, data: &[u8]| upload(ctx, label, data);
    let pad = |mut v: Vec<[f32; 4]>| {
        v.resize(slots as usize, [0.0; 4]);
        v
    };
    let pos4 = pad((0..n).map(|i| vec4(&st.pos[i], st.mass[i])).collect());
    let vel4 = pad((0..n).map(|i| vec4(&st.vel[i], st.rho[i])).collect());
    let acc4 = match &state.rates {
        Some(r) => pad((0..n).map(|i| vec4(&r.acc[i], r.drho[i])).collect()),
        None => pad(Vec::new()),
    };
    let mut kinds: Vec<u32> = st.kind.iter().map(|&k| k as u32).collect();
    kinds.resize(slots as usize, FREE_SLOT as u32);
    let mut ids: Vec<u32> = st.id.iter().map(|&i| i as u32).collect();
    ids.resize(slots as usize, u32::MAX);
    let ns = st.scalar_count;
    let scalars = (ns > 0).then(|| {
        let scal: Vec<[f32; 4]> = (0..slots as usize)
            .map(|i| {
                // xy the state, zw its prediction (the state until the first kick-drift).
                let mut v = [0.0; 4];
                if i < n {
                    v[..ns].copy_from_slice(&st.scalars[i * ns..(i + 1) * ns]);
                    v[2..2 + ns].copy_from_slice(&st.scalars[i * ns..(i + 1) * ns]);
                }
                v
            })
            .collect();
        let dscal: Vec<[f32; 2]> = (0..slots as usize)
            .map(|i| {
                std::array::from_fn(|k| match &state.rates {
                    Some(r) if i < n && k < ns => r.dscalar[i * ns + k],
                    _ => 0.0,
                })
            })
            .collect();
        [
            upload("scalars", bytemuck::cast_slice(&scal)),
            ctx.storage_buffer("scalars sorted", slots as u64 * 16),
            upload("scalar rates", bytemuck::cast_slice(&dscal)),
        ]
    });
    Arrays {
        pos: upload("pos", bytemuck::cast_slice(&pos4)),
        vel: upload("vel", bytemuck::cast_slice(&vel4)),
        acc: upload("acc", bytemuck::cast_slice(&acc4)),
        // The predictions are the state until the first kick-drift: the start's sort and rates read them.
        pred: upload("pred", bytemuck::cast_slice(&vel4)),
        kind: upload("kind", bytemuck::cast_slice(&kinds)),
        id: upload("id", bytemuck::cast_slice(&ids)),
        scalars,
    }
}

/// The run's counters at the state's tally, with `n` live particles.
fn initial_counters(tally: &crate::step::state::Tally, n: usize, mass_unit: f64) -> [u32; counter::COUNT] {
    let mut counters = [0u32; counter::COUNT];
    counters[counter::NEXT_ID] = tally.next_id as u32;
    counters[counter::INJECTED] = tally.injected as u32;
    counters[counter::REMOVED] = tally.removed as u32;
    counters[counter::LIVE] = n as u32;
    counters[counter::ENTERED] = tally.entered as u32;
    for (at, mass) in [
        (counter::INJECTED_MASS, tally.injected_mass),
        (counter::REMOVED_MASS, tally.removed_mass),
        (counter::ENTERED_MASS, tally.entered_mass),
    ] {
        counters[at..at + 2].copy_from_slice(&tally::mass_words(mass, mass_unit));
    }
    counters
}

/// The host of stage `inject` for a scene with a source.
fn inject_host<const D: usize>(
    ctx: &GpuContext,
    case: &Case,
    st: &Particles<f32, D>,
    slots: u32,
    mass_unit: f64,
    buffers: &InjectBuffers,
) -> Result<Option<GpuInject>> {
    let vertical = (D - 1) as u32;
    Ok(match &case.source {
        Some(src) => {
            let inflow_ids: Vec<u32> =
                (0..st.len()).filter(|&i| st.kind[i] == INFLOW).map(|i| st.id[i] as u32).collect();
            let first = inflow_ids.iter().copied().min().unwrap_or(0);
            let last = inflow_ids.iter().copied().max().unwrap_or(0);
            ensure!(
                !inflow_ids.is_empty() && (last - first) as usize + 1 == inflow_ids.len(),
                "{}: the inflow particles' ids are not one contiguous range (a snapshot from an older plumesph?), which the GPU's injection needs; use --backend cpu",
                case.path.display()
            );
            let record = Scalars::of(case);
            let mut values = [0.0f32; 2];
            if let Some(b) = record.buoyancy {
                values[b] = src.buoyancy as f32;
            }
            if let Some(c) = record.tracer {
                values[c] = 1.0;
            }
            let spec = InflowSpec {
                base_top: case.lo[D - 1] as f32,
                depth: case.base_depth() as f32,
                speed: src.velocity as f32,
                rho0: case.rho0 as f32,
                ambient: crate::cpu::ambient::AmbientDensity::new(case).power_law(),
                scalars: values,
                first_id: first,
                particles: inflow_ids.len() as u32,
            };
            Some(GpuInject::new(ctx, slots, vertical, &spec, mass_unit, buffers)?)
        }
        None => None,
    })
}

/// The host of stages `outlet_transfer` and `outlet` for a scene with an outlet.
fn outlet_host<const D: usize>(
    ctx: &GpuContext,
    case: &Case,
    st: &Particles<f32, D>,
    slots: u32,
    grid_u: GridUniform,
    mass_unit: f64,
    buffers: &OutletBuffers,
) -> Result<Option<GpuOutlet>> {
    let vertical = (D - 1) as u32;
    Ok(match (&case.effects.outlet, crate::cpu::outlet::Outlet::<f64>::new(case)) {
        (Some(_), Some(o)) => {
            let rates_u = super::rates::RatesUniform::new(case);
            let spec = OutletSpec {
                bottom: o.bottom as f32,
                depth: o.depth as f32,
                sample_height: o.sample_height as f32,
                rho0: case.rho0 as f32,
                ambient: o.ambient.power_law(),
                kernel: rates_u.h,
                // Under the CFL limit a step moves a particle by far less than the buffer's depth,
                // so a step's crossings are a small part of the buffer.
                list: st.kind.iter().filter(|&&k| k == OUTLET).count() as u32 + 64,
                clearance_sq: o.clearance_sq as f32,
            };
            Some(GpuOutlet::new(ctx, slots, vertical, grid_u, &spec, mass_unit, buffers)?)
        }
        _ => None,
    })
}

fn vec4<const D: usize>(v: &[f32; D], w: f32) -> [f32; 4] {
    std::array::from_fn(|k| {
        if k < D {
            v[k]
        } else if k == 3 {
            w
        } else {
            0.0
        }
    })
}

impl<'a, const D: usize> GpuSolver<'a, D> {
    /// A solver for the scene's initial particles (`init::initial_particles`) at t = 0, with slots
    /// enough to run to `t_end`: the device sorts them and evaluates their rates and first time step
    /// itself (`Plan::start`), as the CPU solver does.
    pub fn new(ctx: &'a GpuContext, case: &Case, particles: Particles<f32, D>, t_end: f64) -> Result<Self> {
        Self::from_state(ctx, case, State::initial(particles), t_end)
    }

    /// A solver for a state (the initial one, or a snapshot's: `State::from_snapshot`) with slots
    /// enough to run to `t_end`. A state without rates starts as at t = 0; one with rates continues,
    /// after the device's step guard has checked it and set the next time step.
    /// Every size is checked against the adapter before the first buffer is made, and an
    /// out-of-memory or validation error the device raises while the buffers and pipelines are made
    /// comes back as an error naming the scene, not as wgpu's panic.
    pub fn from_state(ctx: &'a GpuContext, case: &Case, state: State<f32, D>, t_end: f64) -> Result<Self> {
        let n = state.particles.len();
        let next_id = state.tally.next_id;
        let capacity = case.capacity(n, t_end - state.time);
        ensure!(
            capacity < u32::MAX as usize && next_id + (capacity - n) as u64 <= u32::MAX as u64,
            "{}: the run needs {capacity} particle slots and ids up to {}, beyond the GPU path's u32; use --backend cpu",
            case.path.display(),
            next_id + (capacity - n) as u64
        );
        let whole = Grid::<f32, D>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
        let layers: Vec<u64> = layer_counts(&whole, &state.particles);
        let (domain, state) = split_state(case, state)?;
        Self::from_part(ctx, case, domain, state, &layers, capacity - n, t_end)
    }

    /// The solver of one rank's part of a state (the whole state on one rank: no `domain`), with
    /// slots for the part, `inflow` more for what the run injects to `t_end`, and on ranks for the
    /// halo and the migrations (`rank_slots`, from the whole run's particles per layer, `layers`).
    fn from_part(
        ctx: &'a GpuContext,
        case: &Case,
        domain: Option<Domain>,
        state: State<f32, D>,
        layers: &[u64],
        inflow: usize,
        t_end: f64,
    ) -> Result<Self> {
        let n = state.particles.len();
        let slots = match &domain {
            None => n + inflow,
            Some(d) => rank_slots(d, layers, n, inflow),
        };
        let what = format!(
            "{}: {slots} particle slots ({n} particles + inflow to t = {})",
            case.path.display(),
            crate::scene::Num(t_end)
        );
        ctx.check_binding(&what, crate::step::resources::gpu_largest_buffer(case, slots as u64).0)?;
        let per_slot = crate::step::resources::bytes_per_particle(&crate::step::resources::gpu_arrays(case), 4);
        ctx.ensure_memory(&what, slots as u64 * per_slot as u64 + 12 * case.cell_count() as u64)?;
        let restart = state.rates.is_some();
        let mut solver = ctx.guarded(&what, || Self::build(ctx, case, &state, slots as u32, domain))?;
        solver.t_end = t_end;
        if restart {
            let verdict = match solver.domain {
                Some(_) => solver.run_over_ranks(&[Stage::Control])?,
                None => solver.run_stage(Stage::Control, 0.0)?,
            };
            verdict.map_err(|b| anyhow::anyhow!("{}", restart_guard_message(&b)))?;
        } else {
            solver.start()?.map_err(|b| anyhow::anyhow!("{}", initial_guard_message(case, &b)))?;
        }
        Ok(solver)
    }

    /// Runs the plan's start on the device: the sort, the rates and the control that sets the first
    /// time step.
    fn start(&mut self) -> Result<Result<(), BlowUp>> {
        let ctx = self.ctx;
        if self.domain.is_some() {
            let stages: Vec<Stage> = self.plan.start().collect();
            return self.run_over_ranks(&stages);
        }
        let mut e = ctx.device.create_command_encoder(&Default::default());
        for stage in self.plan.start() {
            self.record(stage, 0, &mut e);
        }
        let submission = ctx.queue.submit([e.finish()]);
        let mapped = self.control.request(0);
        let c = self.control.read(ctx, 0, submission, mapped)?;
        self.apply_control(c)
    }

    /// A solver continuing exactly where a CPU f32 solver is (its state sorted, its rates, its last
    /// sort's cell starts, its time step): the twin tests' start.
    pub fn from_cpu(ctx: &'a GpuContext, cpu: &Solver<f32, D>) -> Result<Self> {
        Self::from_cpu_until(ctx, cpu, cpu.case.t_end)
    }

    /// The same with slots enough to run to `t_end`.
    pub fn from_cpu_until(ctx: &'a GpuContext, cpu: &Solver<f32, D>, t_end: f64) -> Result<Self> {
        let mut s = Self::from_state(ctx, &cpu.case, cpu.state_now(), t_end)?;
        // The CPU's own next step (the device's reduction in f32 may round its last digit otherwise),
        // as the device holds it, so that a step the device times and one the host times agree.
        s.dt = cpu.dt as f32 as f64;
        s.dt_limit = cpu.dt_limit;
        s.max_speed = cpu.max_speed;
        s.set_clock(s.dt);
        Ok(s)
    }

    fn build(
        ctx: &'a GpuContext,
        case: &Case,
        state: &State<f32, D>,
        slots: u32,
        domain: Option<Domain>,
    ) -> Result<Self> {
        let case = case.clone();
        let st = &state.particles;
        let tally = state.tally;
        let n = st.len();
        let bytes4 = slots as u64 * 16;
        let Arrays { pos, vel, acc, pred, kind, id, scalars } = upload_particles(ctx, state, slots);
        let mut sorted = vec![
            ctx.storage_buffer("pos sorted", bytes4),
            ctx.storage_buffer("vel sorted", bytes4),
            ctx.storage_buffer("pred sorted", bytes4),
            ctx.storage_buffer("kind sorted", slots as u64 * 4),
            ctx.storage_buffer("id sorted", slots as u64 * 4),
        ];
        let mut pairs: Vec<(wgpu::Buffer, wgpu::Buffer)> =
            [&pos, &vel, &pred, &kind, &id].into_iter().cloned().zip(sorted.iter().cloned()).collect();
        if let Some([scal, scal_sorted, _]) = &scalars {
            pairs.push((scal.clone(), scal_sorted.clone()));
        }
        let ping_pong = Arc::new(PingPong { pairs, parity: Arc::new(AtomicUsize::new(0)) });
        // Every stage made from here on binds the particle arrays in both roles.
        let _scope = ping_pong.scope();
        let whole = Grid::<f32, D>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
        // On one rank of several: its window, its own layers stored first.
        let (grid, below) = match &domain {
            Some(d) => (d.grid(whole), d.first() - d.window(d.rank).0 as usize),
            None => (whole, 0),
        };
        let cells = grid.cell_count() as u32;
        let grid_u = GridUniform::new(&grid, slots, below);
        let cell = ctx.storage_buffer("cell", slots as u64 * 4);
        // One more cell than the grid has: the free slots' sentinel.
        let count = ctx.storage_buffer("count", (cells as u64 + 1) * 4);
        // The last sort's cell starts (the same grid as the CPU's), and the free slots' sentinel cell
        // after them: the first step's outlet transfer looks up buffer particles through them before
        // any GPU sort. Unknown (a snapshot's state), none: the start's sort, or the first step's, makes them.
        let mut starts = match (&state.cell_starts, &domain) {
            (Some(cpu), Some(d)) => own_first(cpu, d),
            (Some(starts), None) => starts.clone(),
            (None, _) => vec![0; cells as usize + 1],
        };
        ensure!(
            starts.len() == cells as usize + 1,
            "the state's grid has {} cells, the GPU's {cells}",
            starts.len() - 1
        );
        starts.push(slots);
        let start = upload(ctx, "start", bytemuck::cast_slice(&starts));
        let order = ctx.storage_buffer("order", slots as u64 * 4);
        let p_term = ctx.storage_buffer("p_term", slots as u64 * 4);
        let mass_unit = tally::mass_unit(st.mass.iter().map(|m| *m as f64).fold(0.0, f64::max));
        let counters = initial_counters(&tally, n, mass_unit);
        let counters_buffer = upload(ctx, "counters", bytemuck::cast_slice(&counters));
        let step_u = StepUniform {
            dt: Vec4::ZERO,
            lo: grid_u.lo,
            length: grid_u.length,
            counts: UVec4::new(slots, grid_u.counts[2], (D - 1) as u32, 0),
        };
        let scal_pair = scalars.as_ref().map(|[s, _, d]| (s, d));
        let integrate = GpuIntegrate::new(
            ctx,
            step_u,
            &ParticleBuffers { pos: &pos, vel: &vel, acc: &acc, pred: &pred, kind: &kind, scalars: scal_pair },
        )?;
        let vertical = (D - 1) as u32;
        let inject_buffers = InjectBuffers {
            pos: &pos,
            vel: &vel,
            pred: &pred,
            kind: &kind,
            id: &id,
            scal: scalars.as_ref().map(|[s, _, _]| s),
            counters: &counters_buffer,
        };
        // Over ranks the source and the base are rank 0's, the outlet the last rank's (cpu::domain).
        let rank = domain.as_ref().map(|d| (d.rank, d.slabs.ranks()));
        let holds_source = rank.is_none_or(|(r, _)| r == 0);
        let holds_outlet = rank.is_none_or(|(r, size)| r + 1 == size);
        let inject = if holds_source { inject_host(ctx, &case, st, slots, mass_unit, &inject_buffers)? } else { None };
        let remove = match case.open_top {
            true => Some(GpuRemove::new(ctx, slots, vertical, case.hi[D - 1] as f32, mass_unit, &inject_buffers)?),
            false => None,
        };
        let bin = GpuBin::new(ctx, grid_u, &pos, &kind, &cell, &count)?;
        let scan = GpuScan::new(ctx, &count, &start, cells + 1)?;
        let scatter = GpuScatter::new(ctx, slots, cells, &cell, &start, &order)?;
        let mut gathers = vec![
            GpuGather::new(ctx, slots, &order, &pos, &sorted[0])?,
            GpuGather::new(ctx, slots, &order, &vel, &sorted[1])?,
            GpuGather::new(ctx, slots, &order, &pred, &sorted[2])?,
            GpuGather::new_u32(ctx, slots, &order, &kind, &sorted[3])?,
            GpuGather::new_u32(ctx, slots, &order, &id, &sorted[4])?,
        ];
        if let Some([scal, scal_sorted, _]) = &scalars {
            gathers.push(GpuGather::new(ctx, slots, &order, scal, scal_sorted)?);
            sorted.push(scal_sorted.clone());
        }
        let shift_grad =
            case.effects.particle_shifting.map(|_| ctx.storage_buffer("shift gradients", slots as u64 * 80));
        let eos = GpuEos::new(ctx, &case, slots, &EosBuffers { pred: &pred, p_term: &p_term, pos: &pos })?;
        let correction = match case.effects.gradient_correction.is_some() {
            true => Some(GpuCorrection::new(
                ctx,
                &case,
                grid_u,
                &CorrectionBuffers { start: &start, pos: &pos, pred: &pred, kind: &kind },
            )?),
            false => None,
        };
        let rates = GpuRates::new(
            ctx,
            &case,
            grid_u,
            &RatesBuffers {
                diffusion: &eos.diffusion,
                start: &start,
                pos: &pos,
                pred: &pred,
                p_term: &p_term,
                kind: &kind,
                acc: &acc,
                shift_grad: shift_grad.as_ref(),
                scalars: scal_pair,
                correction: correction.as_ref().map(|c| &c.matrices),
            },
        )?;
        let buoyancy = match (&case.effects.buoyancy, &scalars, Scalars::of(&case).buoyancy) {
            (Some(b), Some([scal, _, dscal]), Some(slot)) => Some(GpuBuoyancy::new(
                ctx,
                slots,
                vertical,
                slot as u32,
                (b.stratification * b.stratification) as f32,
                &BuoyancyBuffers { kind: &kind, pred: &pred, scal, acc: &acc, dscal },
            )?),
            _ => None,
        };
        let sponge = match &case.effects.sponge {
            Some(sp) => Some(GpuSponge::new(
                ctx,
                slots,
                vertical,
                case.hi[D - 1],
                sp,
                Scalars::of(&case).buoyancy,
                &SpongeBuffers { kind: &kind, pos: &pos, pred: &pred, acc: &acc, scalars: scal_pair },
            )?),
            None => None,
        };
        let outlet = match holds_outlet {
            true => outlet_host(
                ctx,
                &case,
                st,
                slots,
                grid_u,
                mass_unit,
                &OutletBuffers { particles: &inject_buffers, start: &start },
            )?,
            false => None,
        };
        let base = case.source.as_ref().map(|_| BaseLayer {
            bottom: (case.lo[D - 1] - case.dx) as f32,
            vertical,
            ambient: crate::cpu::ambient::AmbientDensity::new(&case).power_law(),
        });
        let control = GpuControl::new(
            ctx,
            slots,
            &case.guard_box(),
            base.as_ref(),
            &TimeStepRule { rule: case.dt_rule(), fixed: case.fixed_dt },
            &ControlBuffers { pos: &pos, vel: &vel, acc: &acc, kind: &kind, id: &id, counters: &counters_buffer },
        )?;
        let shift = match shift_grad {
            Some(grad) => {
                let a = case.effects.particle_shifting.unwrap_or(0.0);
                let base = ShiftUniform {
                    coefficient: Vec4::new((a * case.h) as f32, (0.1 * case.h) as f32, 0.0, 0.0),
                    lo: grid_u.lo,
                    length: grid_u.length,
                    counts: UVec4::new(slots, grid_u.counts[2], 0, 0),
                };
                Some((GpuShift::new(ctx, base, &pos, &vel, &kind, &grad, control.clock())?, grad))
            }
            None => None,
        };
        let domain = match domain {
            Some(d) => {
                let capacity = exchange_capacity(&d);
                Some(GpuDomain::new(ctx, d, &grid_u, slots, capacity, &inject_buffers, &start)?)
            }
            None => None,
        };
        let solver = GpuSolver {
            ctx,
            plan: if domain.is_some() { Plan::over_ranks(&case) } else { Plan::of(&case) },
            slots,
            counters,
            counters_buffer,
            mass_unit,
            inject,
            remove,
            buoyancy,
            sponge,
            outlet,
            live_offset: cells as u64 * 4,
            ping_pong,
            arrays: Arrays { pos, vel, acc, pred, kind, id, scalars },
            sorted,
            work: [cell, count, start, order, p_term],
            integrate,
            bin,
            scan,
            scatter,
            gathers,
            eos,
            correction,
            rates,
            shift,
            control,
            // Until the start's control or the restart's guard sets them.
            max_speed: 0.0,
            ring: 0,
            time: state.time,
            step: state.step,
            dt: 0.0,
            dt_limit: DtLimit::Acoustic,
            case,
            clock: StageClock::default(),
            timestamps: None,
            domain,
            step_first_id: None,
            // `from_part` sets it.
            t_end: f64::INFINITY,
        };
        Ok(solver)
    }

    /// A run over several ranks: the busiest rank's load over the mean above which the slabs are
    /// split again (`cpu::domain::Domain::rebalance`; ignored on one rank).
    pub fn set_rebalance_above(&mut self, ratio: f64) {
        if let Some(d) = self.domain.as_mut() {
            d.geometry.rebalance_above = ratio;
        }
    }

    /// How often the slabs were split again (0 on one rank).
    pub fn rebalanced(&self) -> u64 {
        self.domain.as_ref().map_or(0, |d| d.geometry.rebalanced)
    }

    /// The stages of a step, in order.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// One kick-drift-kick step of length dt, waited for: the plan's stages recorded in order into one
    /// submission, then the control reduction read back (the twin tests' and probes' step;
    /// `advance_towards` runs ahead).
    pub fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>> {
        if self.domain.is_some() {
            if self.step > 0 && self.step.is_multiple_of(crate::cpu::domain::REBALANCE_EVERY) {
                self.rebalance()?;
            }
            self.set_clock(dt);
            let stages = self.plan.stages().to_vec();
            let verdict = self.run_over_ranks(&stages)?;
            self.time += dt;
            self.step += 1;
            return Ok(verdict);
        }
        let f = self.submit(Some(dt))?;
        Ok(self.complete(f)?.1)
    }

    /// Records and submits one step into the next read-back slot: with the dt the host gives, or
    /// (None) with the one the device's control chose at the end of the step before.
    fn submit(&mut self, host_dt: Option<f64>) -> Result<InFlight> {
        let ctx = self.ctx;
        let ring = self.ring;
        self.ring = (ring + 1) % control::RING;
        if let Some(dt) = host_dt {
            self.set_clock(dt);
        }
        self.clock.begin_step();
        let timed = self.clock.is_on() && ctx.timestamps;
        if timed && self.timestamps.is_none() {
            self.timestamps = Some(Timestamps::new(ctx, self.plan.stages().len()));
            self.clock.device_timed = true;
        }
        let mut e = ctx.device.create_command_encoder(&Default::default());
        match self.timestamps.as_ref().filter(|_| timed) {
            Some(t) => {
                e.write_timestamp(&t.queries, 0);
                for (k, stage) in self.plan.stages().iter().enumerate() {
                    self.record(*stage, ring, &mut e);
                    e.write_timestamp(&t.queries, k as u32 + 1);
                }
                e.resolve_query_set(&t.queries, 0..t.count, &t.resolved, 0);
                e.copy_buffer_to_buffer(&t.resolved, 0, &t.read, 0, t.resolved.size());
            }
            None => {
                for k in 0..self.plan.stages().len() {
                    let stage = self.plan.stages()[k];
                    self.record(stage, ring, &mut e);
                    self.lap(&mut e, stage)?;
                }
            }
        }
        let submission = ctx.queue.submit([e.finish()]);
        Ok(InFlight { ring, submission, mapped: self.control.request(ring), host_dt, timed })
    }

    /// Reads a submitted step back (waiting for it if it is not done), advances the time and applies
    /// the step guard; returns the step's dt. Steps are read back in order, so a step the device
    /// timed ran with the dt the step before chose, which `self.dt` still holds.
    fn complete(&mut self, f: InFlight) -> Result<(f64, Result<(), BlowUp>)> {
        let c = self.control.read(self.ctx, f.ring, f.submission, f.mapped)?;
        if f.timed {
            self.read_timestamps()?;
        }
        let dt = f.host_dt.unwrap_or(self.dt);
        self.time += dt;
        self.step += 1;
        Ok((dt, self.apply_control(c)?))
    }

    /// The stages' device times of the step just read back, into the stage clock.
    fn read_timestamps(&mut self) -> Result<()> {
        let Some(t) = &self.timestamps else { return Ok(()) };
        let bytes = self.ctx.map_read(&t.read, t.read.size())?;
        let ticks: &[u64] = bytemuck::cast_slice(&bytes);
        let tick = self.ctx.queue.get_timestamp_period() as f64 * 1e-9;
        for (k, stage) in self.plan.stages().iter().enumerate() {
            // A device may reset its counter between two stamps: such a lap counts as none.
            let seconds = ticks[k + 1].saturating_sub(ticks[k]) as f64 * tick;
            self.clock.add(*stage, seconds);
        }
        Ok(())
    }

    /// The next step's time step, set from the host.
    fn set_clock(&self, dt: f64) {
        let clock = Clock { dt: dt as f32, max_speed: self.max_speed as f32, limit: self.dt_limit };
        self.control.set_clock(self.ctx, &clock);
    }

    /// Waits for the steps still in flight after a stop, leaving their read-backs unmapped.
    fn drain(&self, in_flight: VecDeque<InFlight>) {
        for f in in_flight {
            let _ = self.control.read(self.ctx, f.ring, f.submission, f.mapped);
        }
    }

    /// Runs one stage of a step of length dt on its own and waits for it (the stage-by-stage twin
    /// tests; `advance` records a whole step into one submission).
    pub fn run_stage(&mut self, stage: Stage, dt: f64) -> Result<Result<(), BlowUp>> {
        let ctx = self.ctx;
        self.set_clock(dt);
        let mut e = ctx.device.create_command_encoder(&Default::default());
        self.record(stage, 0, &mut e);
        let submission = ctx.queue.submit([e.finish()]);
        if stage == Stage::Control {
            let mapped = self.control.request(0);
            let c = self.control.read(ctx, 0, submission, mapped)?;
            return self.apply_control(c);
        }
        ctx.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
        Ok(Ok(()))
    }

    /// Records one stage of a step (shaders/NAME.wgsl, `Stage::name`) whose read-back goes to slot
    /// `ring`. The step's dt comes from the control stage's clock, copied into the parameters of the
    /// stages that use it.
    fn record(&self, stage: Stage, ring: usize, e: &mut wgpu::CommandEncoder) {
        let clock = self.control.clock();
        match stage {
            Stage::KickDrift => {
                e.copy_buffer_to_buffer(clock, 0, self.integrate.params(), 0, 8);
                self.integrate.record_first_half(e)
            }
            // Over ranks, the ranks that do not hold the source or the outlet skip their stages.
            Stage::Inject if self.domain.is_some() && self.inject.is_none() => {}
            Stage::OutletTransfer | Stage::Outlet if self.domain.is_some() && self.outlet.is_none() => {}
            Stage::Inject => planned(&self.inject, stage).record(e),
            Stage::OutletTransfer => planned(&self.outlet, stage).record_transfer(e),
            Stage::Remove => planned(&self.remove, stage).record(e),
            Stage::Bin => self.bin.record(e),
            Stage::Scan => {
                self.scan.record(e);
                // The first free slot after this sort: where the next step's injections go.
                e.copy_buffer_to_buffer(
                    &self.work[2],
                    self.live_offset,
                    &self.counters_buffer,
                    4 * counter::LIVE as u64,
                    4,
                );
            }
            Stage::Scatter => self.scatter.record(e),
            Stage::Gather => {
                for g in &self.gathers {
                    g.record(e);
                }
                // The sorted arrays are the particles from here on.
                self.ping_pong.flip();
            }
            Stage::Outlet => planned(&self.outlet, stage).record(e),
            Stage::Eos => self.eos.record(e),
            Stage::Correction => planned(&self.correction, Stage::Correction).record(e),
            Stage::Rates => self.rates.record(e),
            Stage::Buoyancy => planned(&self.buoyancy, stage).record(e),
            Stage::Sponge => planned(&self.sponge, stage).record(e),
            Stage::Kick => {
                e.copy_buffer_to_buffer(clock, 0, self.integrate.params(), 0, 8);
                self.integrate.record_kick(e)
            }
            Stage::Shift => {
                planned(&self.shift, stage).0.record(e);
            }
            Stage::Control => self.control.record(e, ring),
            // `build` refuses a run over several ranks, whose plan alone has these.
            Stage::Trim => {
                // Recorded only by `run_over_ranks`, which holds the domain mutably.
                unreachable!("`trim` is recorded by run_over_ranks")
            }
            Stage::Migrate | Stage::Halo => {
                unreachable!("`{}` exchanges with other ranks: run_over_ranks", stage.name())
            }
        }
    }

    /// On one rank of several: runs `stages` (a step's, or the start's) with the host between the
    /// submissions where the ranks exchange (the pack read back, the records sent, the unpack
    /// recorded), and the control's reduction over the ranks at the end.
    fn run_over_ranks(&mut self, stages: &[Stage]) -> Result<Result<(), BlowUp>> {
        let ctx = self.ctx;
        let mut e = ctx.device.create_command_encoder(&Default::default());
        for &stage in stages {
            match stage {
                Stage::Migrate => self.exchange(Exchange::Migrate, &mut e)?,
                Stage::Halo => self.exchange(Exchange::Halo, &mut e)?,
                Stage::Trim => self.domain.as_mut().expect("over ranks").record_trim(&mut e),
                Stage::Control => {
                    self.control.record(&mut e, 0);
                    let submission = ctx.queue.submit([e.finish()]);
                    let mapped = self.control.request(0);
                    let c = self.control.read(ctx, 0, submission, mapped)?;
                    return self.apply_control_over_ranks(c);
                }
                _ => self.record(stage, 0, &mut e),
            }
        }
        unreachable!("every plan ends with `control`")
    }

    /// Over ranks, at a step's start: the slabs split again where the load has drifted, and this
    /// rank's solver built again for its new slab (src/gpu/rebalance.rs). The old solver's particle,
    /// sorted, grid and shifting buffers (most of its memory) are freed before the new ones are made;
    /// the smaller ones live until it is replaced. A rank that fails here stops every rank (main's
    /// error path aborts the job, naming the rank).
    fn rebalance(&mut self) -> Result<()> {
        let ranks = crate::ranks::world();
        let d = self.domain.as_ref().expect("over ranks");
        let starts: Vec<u32> =
            bytemuck::cast_slice(&self.ctx.read_back(&self.work[2], (d.own_cells() as u64 + 1) * 4)?).to_vec();
        let mine = rebalance::own_layer_counts(&d.geometry, &starts);
        let whole = Grid::<f32, D>::new(&self.case.grid_lo(), &self.case.hi, &self.case.periodic, 2.0 * self.case.h);
        let mut geometry = d.geometry.clone();
        let Some(layers) = geometry.rebalance_by_counts(&self.case, &whole, &mine, ranks) else {
            return Ok(());
        };
        let live = self.read_live()?;
        let tally = Tally {
            next_id: self.next_id(),
            injected: self.injected(),
            removed: self.removed(),
            entered: self.entered(),
            injected_mass: self.injected_mass(),
            removed_mass: self.removed_mass(),
            entered_mass: self.entered_mass(),
        };
        let window_cells = geometry.grid(whole).cell_count();
        let part = rebalance::exchange_part::<D>(
            &self.case,
            &d.geometry.slabs,
            &geometry,
            &live,
            &starts,
            (tally, self.time, self.step),
            window_cells,
            ranks,
        );
        let sent = d.sent;
        drop(live);
        let whole_count = layers.iter().sum::<u64>() as usize;
        let inflow = self.case.capacity(whole_count, self.t_end - self.time) - whole_count;
        self.release_buffers();
        let case = self.case.clone();
        let mut rebuilt = Self::from_part(self.ctx, &case, Some(geometry), part, &layers, inflow, self.t_end)
            .with_context(|| format!("rank {}: the slabs split again at step {}", ranks.rank(), self.step))?;
        rebuilt.domain.as_mut().expect("over ranks").sent = sent;
        rebuilt.clock = std::mem::take(&mut self.clock);
        *self = rebuilt;
        Ok(())
    }

    /// Frees the particle, grid and shifting buffers now (the solver is rebuilt after it).
    fn release_buffers(&self) {
        let a = &self.arrays;
        let particles = [&a.pos, &a.vel, &a.acc, &a.pred, &a.kind, &a.id];
        let scalars = a.scalars.iter().flatten();
        let shift = self.shift.iter().map(|(_, grad)| grad);
        for b in particles.into_iter().chain(scalars).chain(&self.sorted).chain(&self.work).chain(shift) {
            b.destroy();
        }
    }

    /// Stages `migrate` and `halo` over ranks: the pack recorded after what `e` holds and submitted
    /// with it, its records read back and exchanged, and the unpack recorded into a fresh `e`.
    fn exchange(&mut self, which: Exchange, e: &mut wgpu::CommandEncoder) -> Result<()> {
        let ctx = self.ctx;
        let ranks = crate::ranks::world();
        let d = self.domain.as_mut().expect("over ranks");
        if which == Exchange::Halo {
            d.prepare_halo(ctx, 0);
        }
        d.record_pack(which, &self.counters_buffer, e);
        let done = std::mem::replace(e, ctx.device.create_command_encoder(&Default::default()));
        ctx.queue.submit([done.finish()]);
        let packed = d.read_pack(ctx)?;
        match which {
            Exchange::Migrate => {
                let live = packed.counters[counter::LIVE];
                self.step_first_id = Some(packed.counters[counter::NEXT_ID]);
                let arrived = d.exchange_migrants(ctx, &packed, ranks)?;
                d.record_arrivals(ctx, live, arrived, e)?;
                // The step's injections take the slots after the arrivals.
                let live = live + arrived.1;
                ctx.queue.write_buffer(&self.counters_buffer, 4 * counter::LIVE as u64, &live.to_le_bytes());
                self.scatter.set_arrivals(ctx, d.arrivals);
            }
            Exchange::Halo => {
                // The step's new ids (rank 0's injections, the last rank's outlet entries), numbered
                // in rank order as one rank numbers them, and the next id every rank's.
                let first_id = self.step_first_id.take().unwrap_or(packed.counters[counter::NEXT_ID]);
                let taken = packed.counters[counter::NEXT_ID] - first_id;
                let all = ranks.gather(&[taken as f64]);
                let offset: f64 = all[..d.geometry.rank].iter().map(|t| t[0]).sum();
                let total: f64 = all.iter().map(|t| t[0]).sum();
                let received = d.exchange_halo(ctx, &packed, ranks)?;
                let first_new = packed.counters[counter::LIVE];
                d.record_copies(ctx, received, (first_new, taken, offset as u32), e)?;
                let next = first_id + total as u32;
                ctx.queue.write_buffer(&self.counters_buffer, 4 * counter::NEXT_ID as u64, &next.to_le_bytes());
            }
        }
        Ok(())
    }

    /// The step guard over the ranks (`step::guard::check_over_ranks`) on this rank's reduction, and
    /// the next time step chosen on the device from every rank's maxima, rank 0's taken by all.
    fn apply_control_over_ranks(&mut self, c: ControlResult) -> Result<Result<(), BlowUp>> {
        let ranks = crate::ranks::world();
        let needed = c.counters[counter::NEEDED];
        if needed == 0 {
            self.counters = c.counters;
        }
        let reduction = self.reduction(&c);
        let found = [c.non_finite, c.outside, c.deviation];
        let mut lookup = |at| {
            let hit = match at {
                Locate::Slot(i) => found.iter().flatten().find(|f| f.slot as usize == i),
                Locate::LargestDensityDeviation => c.deviation.as_ref(),
            };
            hit.map_or(Particle::default(), found_particle::<D>)
        };
        if let Err(b) = guard::check_over_ranks(&self.case, &reduction, &mut lookup, ranks) {
            return Ok(Err(b));
        }
        let mut maxima = [c.max_speed_sq, c.max_accel_sq, c.max_density, c.max_density_deviation].map(|x| x as f64);
        ranks.max(&mut maxima);
        let clock = self.control.choose(self.ctx, maxima.map(|x| x as f32))?;
        let agreed = ranks.gather(&[clock.dt as f64, clock.max_speed as f64]);
        self.dt = agreed[0][0];
        self.max_speed = agreed[0][1];
        self.dt_limit = clock.limit;
        Ok(Ok(()))
    }

    /// With the stage clock on: submits what `e` holds, waits for the device and ends the stage's lap.
    fn lap(&mut self, e: &mut wgpu::CommandEncoder, stage: Stage) -> Result<()> {
        if self.clock.is_on() {
            let done = std::mem::replace(e, self.ctx.device.create_command_encoder(&Default::default()));
            self.ctx.queue.submit([done.finish()]);
            self.ctx.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
            self.clock.lap(stage);
        }
        Ok(())
    }

    /// The step guard (`step::guard::check`) on the step's reduction, and the next time step the
    /// device chose. The particles a stop names come with the read-back (the control stage's
    /// `locate`), as they were after the step.
    fn apply_control(&mut self, c: ControlResult) -> Result<Result<(), BlowUp>> {
        let needed = c.counters[counter::NEEDED];
        if needed == 0 {
            self.counters = c.counters;
        }
        let reduction = self.reduction(&c);
        let found = [c.non_finite, c.outside, c.deviation];
        let particle = found_particle::<D>;
        let verdict = guard::check(&self.case, &reduction, &mut |at| {
            let hit = match at {
                Locate::Slot(i) => found.iter().flatten().find(|f| f.slot as usize == i),
                Locate::LargestDensityDeviation => c.deviation.as_ref(),
            };
            hit.map_or(Particle::default(), particle)
        });
        Ok(verdict.map(|_| {
            self.dt = c.next.dt as f64;
            self.dt_limit = c.next.limit;
            self.max_speed = c.next.max_speed as f64;
        }))
    }

    /// The step guard's view of a read-back.
    fn reduction(&self, c: &ControlResult) -> Reduction {
        Reduction {
            max_speed_sq: c.max_speed_sq as f64,
            max_accel_sq: c.max_accel_sq as f64,
            max_density: c.max_density as f64,
            max_density_deviation: c.max_density_deviation as f64,
            deviation_slot: c.deviation.map(|f| f.slot as usize),
            outside: c.outside.map(|f| f.slot as usize),
            non_finite: c.non_finite.map(|f| (f.slot as usize, NonFinite::Unknown)),
            slots_needed: c.counters[counter::NEEDED] as u64,
            slots: self.slots as u64,
        }
    }

    /// The buffer of the ping-pong pair of `b` that holds the particles now.
    fn now<'b>(&'b self, b: &'b wgpu::Buffer) -> &'b wgpu::Buffer {
        self.ping_pong.current(b)
    }

    /// Particles (the slots in use).
    pub fn len(&self) -> usize {
        self.counters[counter::LIVE] as usize
    }

    /// Particle slots in every particle buffer.
    pub fn slots(&self) -> usize {
        self.slots as usize
    }

    /// Particles injected and removed since t = 0, and the id the next injected particle gets.
    pub fn injected(&self) -> u64 {
        self.counters[counter::INJECTED] as u64
    }

    pub fn removed(&self) -> u64 {
        self.counters[counter::REMOVED] as u64
    }

    /// Mass injected and removed since t = 0 (the GPU's integer tallies: each particle's mass to 2^-21
    /// of the largest initial mass).
    pub fn injected_mass(&self) -> f64 {
        tally::mass_tally(&self.counters, counter::INJECTED_MASS, self.mass_unit)
    }

    pub fn removed_mass(&self) -> f64 {
        tally::mass_tally(&self.counters, counter::REMOVED_MASS, self.mass_unit)
    }

    /// Particles that entered through the outlet since t = 0, and their mass (as `Solver::entered`).
    pub fn entered(&self) -> u64 {
        self.counters[counter::ENTERED] as u64
    }

    pub fn entered_mass(&self) -> f64 {
        tally::mass_tally(&self.counters, counter::ENTERED_MASS, self.mass_unit)
    }

    pub fn next_id(&self) -> u64 {
        self.counters[counter::NEXT_ID] as u64
    }

    /// Bytes of every buffer this solver allocated on the device (particle arrays, sorted copies, grid
    /// arrays, scan levels, shifting gradients, uniforms, the control reduction and its staging copy):
    /// what a run of this scene holds on the GPU, bar the transient read-backs of snapshots.
    pub fn buffer_bytes(&self) -> u64 {
        let particles = [
            &self.arrays.pos,
            &self.arrays.vel,
            &self.arrays.acc,
            &self.arrays.pred,
            &self.arrays.kind,
            &self.arrays.id,
            &self.counters_buffer,
        ];
        let scalars = self.arrays.scalars.iter().flat_map(|[s, _, d]| [s, d]);
        let own: u64 =
            particles.into_iter().chain(scalars).chain(&self.sorted).chain(&self.work).map(wgpu::Buffer::size).sum();
        let shift = self.shift.as_ref().map_or(0, |(stage, grad)| stage.bytes() + grad.size());
        own + shift
            + self.inject.as_ref().map_or(0, GpuInject::bytes)
            + self.remove.as_ref().map_or(0, GpuRemove::bytes)
            + self.buoyancy.as_ref().map_or(0, GpuBuoyancy::bytes)
            + self.sponge.as_ref().map_or(0, GpuSponge::bytes)
            + self.outlet.as_ref().map_or(0, GpuOutlet::bytes)
            + self.integrate.bytes()
            + self.bin.bytes()
            + self.scan.bytes()
            + self.scatter.bytes()
            + self.gathers.iter().map(GpuGather::bytes).sum::<u64>()
            + self.eos.bytes()
            + self.correction.as_ref().map_or(0, GpuCorrection::bytes)
            + self.rates.bytes()
            + self.control.bytes()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A snapshot of the GPU state (the particle buffers read back; pressure from the density).
    pub fn snapshot(&self) -> Result<Snapshot> {
        let p = self.read_live()?;
        let eos =
            self.case.effects.pressure.as_ref().map(|e| EquationOfState::<f64>::new(e, self.case.rho0, self.case.c0));
        let xyz = |v: &[[f32; 4]]| v.iter().flat_map(|x| x[..D].iter().map(|&c| c as f64)).collect::<Vec<f64>>();
        let w = |v: &[[f32; 4]]| v.iter().map(|x| x[3] as f64).collect::<Vec<f64>>();
        let density = w(&p.vel);
        let pressure = density.iter().map(|&r| eos.as_ref().map_or(0.0, |e| e.pressure(r))).collect();
        let field = |name: &str, components, data| Field { name: name.to_string(), components, data };
        let mut fields = vec![
            field("position", D, xyz(&p.pos)),
            field("velocity", D, xyz(&p.vel)),
            field("density", 1, density),
            field("pressure", 1, pressure),
            field("mass", 1, w(&p.pos)),
            field("acceleration", D, xyz(&p.acc)),
            field("density_rate", 1, w(&p.acc)),
        ];
        let record = Scalars::of(&self.case);
        for (name, slot) in [("buoyancy", record.buoyancy), ("tracer", record.tracer)] {
            if let Some(k) = slot {
                fields.push(field(name, 1, p.scal.iter().map(|s| s[k] as f64).collect()));
                fields.push(field(&format!("{name}_rate"), 1, p.dscal.iter().map(|s| s[k] as f64).collect()));
            }
        }
        Ok(Snapshot {
            dimension: D,
            time: self.time,
            step: self.step,
            scene: self.case.text.clone(),
            scene_file: self.case.file_name(),
            fields,
            kind: p.kind.iter().map(|&k| k as u8).collect(),
            counters: vec![
                ("injected".into(), self.injected()),
                ("removed".into(), self.removed()),
                ("entered".into(), self.entered()),
                ("next_id".into(), self.next_id()),
            ],
            id: p.id.iter().map(|&i| i as u64).collect(),
            cell_starts: self.snapshot_cell_starts()?,
        })
    }

    /// The step's sort's cell starts, for a snapshot of a scene with an outlet (`Snapshot::cell_starts`).
    /// After a step the live particles hold the first slots in the sort's order (removal and injection
    /// come before it), so the snapshot's order is the sort's.
    fn snapshot_cell_starts(&self) -> Result<Vec<u32>> {
        if self.case.effects.outlet.is_none() {
            return Ok(Vec::new());
        }
        // Over ranks, this rank's own cells: the window's first (common/grid.wgsl), and where they end.
        let bytes = match &self.domain {
            Some(d) => (d.own_cells() as u64 + 1) * 4,
            None => self.live_offset + 4,
        };
        Ok(bytemuck::cast_slice(&self.ctx.read_back(&self.work[2], bytes)?).to_vec())
    }

    /// Every particle buffer read back, free slots left out.
    fn read_live(&self) -> Result<Live> {
        let slots = self.slots as u64;
        let ctx = self.ctx;
        let vec4s = |b: &wgpu::Buffer| -> Result<Vec<[f32; 4]>> {
            Ok(bytemuck::cast_slice(&ctx.read_back(b, slots * 16)?).to_vec())
        };
        let u32s =
            |b: &wgpu::Buffer| -> Result<Vec<u32>> { Ok(bytemuck::cast_slice(&ctx.read_back(b, slots * 4)?).to_vec()) };
        let kind = u32s(self.now(&self.arrays.kind))?;
        let (scal, dscal) = match &self.arrays.scalars {
            Some([s, _, d]) => (
                in_use(vec4s(self.now(s))?, &kind),
                in_use(bytemuck::cast_slice::<u8, [f32; 2]>(&ctx.read_back(d, slots * 8)?).to_vec(), &kind),
            ),
            None => (Vec::new(), Vec::new()),
        };
        Ok(Live {
            pos: in_use(vec4s(self.now(&self.arrays.pos))?, &kind),
            vel: in_use(vec4s(self.now(&self.arrays.vel))?, &kind),
            acc: in_use(vec4s(&self.arrays.acc)?, &kind),
            id: in_use(u32s(self.now(&self.arrays.id))?, &kind),
            scal,
            dscal,
            kind: in_use(kind.clone(), &kind),
        })
    }

    /// Positions (mass in w), kinds and ids of the particles, free slots left out: the three buffers a
    /// per-step probe needs, not the whole state a snapshot reads.
    pub fn read_positions(&self) -> Result<(Vec<[f32; 4]>, Vec<u32>, Vec<u32>)> {
        let slots = self.slots as u64;
        let kind: Vec<u32> =
            bytemuck::cast_slice(&self.ctx.read_back(self.now(&self.arrays.kind), slots * 4)?).to_vec();
        let pos: Vec<[f32; 4]> =
            bytemuck::cast_slice(&self.ctx.read_back(self.now(&self.arrays.pos), slots * 16)?).to_vec();
        let id: Vec<u32> = bytemuck::cast_slice(&self.ctx.read_back(self.now(&self.arrays.id), slots * 4)?).to_vec();
        Ok((in_use(pos, &kind), in_use(kind.clone(), &kind), in_use(id, &kind)))
    }

    /// Positions, velocities, densities and ids of the particles (free slots left out), for
    /// comparisons.
    pub fn read_state(&self) -> Result<(Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<u32>)> {
        let p = self.read_live()?;
        Ok((p.pos, p.vel, p.id))
    }
}

/// A particle the guard names, as the read-back found it.
fn found_particle<const D: usize>(f: &control::Found) -> Particle {
    Particle {
        id: f.id as u64,
        position: f.position[..D].iter().map(|&x| x as f64).collect(),
        density: f.density as f64,
    }
}

/// The particles in each layer of the whole grid along the last axis.
fn layer_counts<const D: usize>(grid: &Grid<f32, D>, p: &Particles<f32, D>) -> Vec<u64> {
    let mut counts = vec![0u64; grid.global_layers()];
    for x in &p.pos {
        counts[grid.layer_of(x)] += 1;
    }
    counts
}

/// A rank's slots: its particles, the whole run's inflow (the source is rank 0's, and what it injects
/// rises through the others), the halo's copies twice over (the window's layers beyond the slab,
/// from the whole state's counts) and a layer's worth for the migrations of a step.
fn rank_slots(d: &Domain, layers: &[u64], own: usize, inflow: usize) -> usize {
    let (w0, w1) = d.window(d.rank);
    let n = layers.len() as isize;
    let count = |l: isize| layers[l.rem_euclid(n) as usize] as usize;
    let halo: usize = (w0..w1).filter(|&l| !d.owns(l.rem_euclid(n) as usize) || l < 0 || l >= n).map(count).sum();
    let layer = layers.iter().copied().max().unwrap_or(0) as usize;
    own + inflow + 2 * halo + layer + 64
}

/// Records an exchange holds: the halo's layers of cells at each of two faces, 8 particles a cell
/// (a cell is h wide: 2.2 particles at h/dx = 1.3 in 3-D, 4.1 at 1.6; the rest for compression and
/// for the particles a rebalancing moves).
fn exchange_capacity(d: &Domain) -> u32 {
    (2 * d.halo_layers * d.layer_cells * 8 + 1024) as u32
}

/// The CPU's cell starts of a rank's window (cpu::domain::split_state: the window's cells in layer
/// order) as the GPU stores them: the rank's own cells first, the halo's after them, empty.
fn own_first(cpu: &[u32], d: &Domain) -> Vec<u32> {
    let (w0, _) = d.window(d.rank);
    let at = (d.first() as isize - w0) as usize * d.layer_cells;
    let own_cells = (d.end() - d.first()) * d.layer_cells;
    let own = cpu[at + own_cells];
    let mut starts = cpu[at..at + own_cells].to_vec();
    starts.resize(cpu.len(), own);
    starts
}

/// The entries of a per-slot array whose slots hold a particle.
fn in_use<V>(v: Vec<V>, kind: &[u32]) -> Vec<V> {
    v.into_iter().zip(kind).filter(|(_, k)| **k != FREE_SLOT as u32).map(|(x, _)| x).collect()
}

impl<const D: usize> Stepper for GpuSolver<'_, D> {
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
        match &self.domain {
            Some(_) => crate::ranks::world().gather(&[self.len() as f64]).iter().map(|c| c[0] as usize).sum(),
            None => self.len(),
        }
    }
    fn exchange_report(&self) -> Option<String> {
        let d = self.domain.as_ref()?;
        let sent = crate::cpu::domain::traffic_report(&d.sent, 4 * super::domain::RECORD_WORDS, crate::ranks::world());
        Some(format!("{sent}; slabs split again {} times", d.geometry.rebalanced))
    }
    fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>> {
        GpuSolver::advance(self, dt)
    }
    /// Steps towards `target` as `Stepper::advance_towards` asks, several in flight: a step the
    /// device times itself is submitted while no step in flight, nor it, can reach the target
    /// (each is at most `Case::longest_dt` long); the ones that could are taken one at a time, with
    /// the host's landing dt. A blow-up found in a step's read-back stops the run there: the steps
    /// after it have run, but the state the host reports (time, step, the particle named) is the
    /// failing step's, and no snapshot is taken after it.
    fn advance_towards(
        &mut self,
        target: f64,
        t_end: f64,
        max_steps: u64,
        each: &mut dyn FnMut(StepDone),
    ) -> Result<Result<(), BlowUp>> {
        if self.domain.is_some() {
            // Over ranks every step waits for the exchanges and the reduction anyway.
            return crate::step::advance::one_step_at_a_time(self, target, t_end, max_steps, each);
        }
        let reach = self.case.longest_dt() * (1.0 + 1e-6);
        let before_target = target - end_slack(t_end);
        let mut in_flight: VecDeque<InFlight> = VecDeque::new();
        let mut submitted = 0;
        loop {
            while in_flight.len() < control::RING
                && submitted < max_steps
                && !self.clock.is_on()
                && self.time + (in_flight.len() + 1) as f64 * reach < before_target
            {
                in_flight.push_back(self.submit(None)?);
                submitted += 1;
            }
            let (f, stable) = match in_flight.pop_front() {
                Some(f) => (f, None),
                None if submitted >= max_steps => return Ok(Ok(())),
                None => {
                    let stable = self.dt;
                    submitted += 1;
                    (self.submit(Some(step_towards(self.time, stable, target, t_end)))?, Some(stable))
                }
            };
            let limit = self.dt_limit;
            let host_timed = f.host_dt.is_some();
            let (dt, verdict) = match self.complete(f) {
                Ok(done) => done,
                Err(e) => {
                    self.drain(in_flight);
                    return Err(e);
                }
            };
            let stable = stable.unwrap_or(dt);
            each(StepDone { time: self.time, step: self.step, dt, stable, limit, next: (self.dt, self.dt_limit) });
            if let Err(b) = verdict {
                self.drain(in_flight);
                return Ok(Err(b));
            }
            if host_timed && reached(self.time, stable, target, t_end) {
                return Ok(Ok(()));
            }
        }
    }
    fn snapshot(&self) -> Result<Snapshot> {
        GpuSolver::snapshot(self)
    }
}
