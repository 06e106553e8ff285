//! The GPU solver: the particles stay in GPU buffers for the whole run; one step records the stages
//! in the order of the CPU solver's `advance` (src/cpu/solver.rs) and reads back only the control
//! reduction (20 bytes). Snapshots read the particle buffers back.

use super::GpuContext;
use super::control::{ControlBuffers, ControlResult, GpuControl};
use super::integrate::{GpuIntegrate, ParticleBuffers, StepUniform};
use super::rates::{GpuRates, RatesBuffers};
use super::scan::GpuScan;
use super::shift::{GpuShift, ShiftUniform};
use super::sort::{GpuBin, GpuGather, GpuScatter, GridUniform};
use crate::cpu::Solver;
use crate::cpu::eos::EquationOfState;
use crate::cpu::grid::Grid;
use crate::cpu::solver::{BlowUp, MAX_DENSITY_DEVIATION};
use crate::output::{Field, Snapshot};
use crate::scene::{Case, DtLimit};
use anyhow::{Result, ensure};
use glam::{UVec4, Vec4};

pub struct GpuSolver<'a, const D: usize> {
    ctx: &'a GpuContext,
    pub case: Case,
    n: u32,
    // Primary particle buffers, and the sorted copies the gathers write.
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    acc: wgpu::Buffer,
    pred: wgpu::Buffer,
    kind: wgpu::Buffer,
    id: wgpu::Buffer,
    sorted: [wgpu::Buffer; 5],
    /// Cell key, cell count, cell start, sort order and p/rho^2: only the stages' bind groups use
    /// them, but the solver keeps them so that `buffer_bytes` can count them.
    work: [wgpu::Buffer; 5],
    integrate: GpuIntegrate,
    bin: GpuBin,
    scan: GpuScan,
    scatter: GpuScatter,
    gathers: Vec<GpuGather>,
    rates: GpuRates,
    shift: Option<(GpuShift, wgpu::Buffer)>,
    control: GpuControl,
    /// Largest fluid speed after the last step (sets the shifting distance, as on the CPU).
    max_speed: f64,
    pub time: f64,
    pub step: u64,
    pub dt: f64,
    pub dt_limit: DtLimit,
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
    /// Uploads a CPU f32 solver's state (sorted, with its rates) and builds every stage once.
    pub fn from_cpu(ctx: &'a GpuContext, cpu: &Solver<f32, D>) -> Result<Self> {
        let case = cpu.case.clone();
        if let Some(why) = crate::plan::gpu_unsupported(&case) {
            anyhow::bail!("{}: {why}; use --backend cpu", case.path.display());
        }
        let st = &cpu.state;
        let n = st.len() as u32;
        ensure!(st.id.iter().all(|&i| i <= u32::MAX as u64), "particle ids beyond u32 are not on the GPU path");
        let upload = |label: &str, data: &[u8]| {
            let b = ctx.storage_buffer(label, data.len() as u64);
            ctx.queue.write_buffer(&b, 0, data);
            b
        };
        let pos4: Vec<[f32; 4]> = (0..st.len()).map(|i| vec4(&st.pos[i], st.mass[i])).collect();
        let vel4: Vec<[f32; 4]> = (0..st.len()).map(|i| vec4(&st.vel[i], st.rho[i])).collect();
        let acc4: Vec<[f32; 4]> = (0..st.len()).map(|i| vec4(&cpu.rates.acc[i], cpu.rates.drho[i])).collect();
        let kinds: Vec<u32> = st.kind.iter().map(|&k| k as u32).collect();
        let ids: Vec<u32> = st.id.iter().map(|&i| i as u32).collect();
        let bytes4 = n as u64 * 16;
        let (pos, vel, acc) = (
            upload("pos", bytemuck::cast_slice(&pos4)),
            upload("vel", bytemuck::cast_slice(&vel4)),
            upload("acc", bytemuck::cast_slice(&acc4)),
        );
        let pred = ctx.storage_buffer("pred", bytes4);
        let (kind, id) = (upload("kind", bytemuck::cast_slice(&kinds)), upload("id", bytemuck::cast_slice(&ids)));
        let sorted = [
            ctx.storage_buffer("pos sorted", bytes4),
            ctx.storage_buffer("vel sorted", bytes4),
            ctx.storage_buffer("pred sorted", bytes4),
            ctx.storage_buffer("kind sorted", n as u64 * 4),
            ctx.storage_buffer("id sorted", n as u64 * 4),
        ];
        let grid = Grid::<f32, D>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
        let cells = grid.cell_count() as u32;
        let grid_u = GridUniform::new(&grid, n);
        let cell = ctx.storage_buffer("cell", n as u64 * 4);
        let count = ctx.storage_buffer("count", cells as u64 * 4);
        let start = ctx.storage_buffer("start", (cells as u64 + 1) * 4);
        let order = ctx.storage_buffer("order", n as u64 * 4);
        let p_term = ctx.storage_buffer("p_term", n as u64 * 4);
        let step_u = StepUniform {
            dt: Vec4::ZERO,
            lo: grid_u.lo,
            length: grid_u.length,
            counts: UVec4::new(n, grid_u.counts[2], 0, 0),
        };
        let integrate = GpuIntegrate::new(
            ctx,
            step_u,
            &ParticleBuffers { pos: &pos, vel: &vel, acc: &acc, pred: &pred, kind: &kind },
        )?;
        let bin = GpuBin::new(ctx, grid_u, &pos, &cell, &count)?;
        let scan = GpuScan::new(ctx, &count, &start, cells)?;
        let scatter = GpuScatter::new(ctx, n, cells, &cell, &start, &order)?;
        let gathers = vec![
            GpuGather::new(ctx, n, &order, &pos, &sorted[0])?,
            GpuGather::new(ctx, n, &order, &vel, &sorted[1])?,
            GpuGather::new(ctx, n, &order, &pred, &sorted[2])?,
            GpuGather::new_u32(ctx, n, &order, &kind, &sorted[3])?,
            GpuGather::new_u32(ctx, n, &order, &id, &sorted[4])?,
        ];
        let shift_grad = case.effects.particle_shifting.map(|_| ctx.storage_buffer("shift gradients", n as u64 * 80));
        let rates = GpuRates::new(
            ctx,
            &case,
            grid_u,
            &RatesBuffers {
                start: &start,
                pos: &pos,
                pred: &pred,
                p_term: &p_term,
                kind: &kind,
                acc: &acc,
                shift_grad: shift_grad.as_ref(),
            },
        )?;
        let shift = match shift_grad {
            Some(grad) => {
                let base = ShiftUniform {
                    coefficient: Vec4::new(0.0, (0.1 * case.h) as f32, 0.0, 0.0),
                    lo: grid_u.lo,
                    length: grid_u.length,
                    counts: UVec4::new(n, grid_u.counts[2], 0, 0),
                };
                Some((GpuShift::new(ctx, base, &pos, &vel, &kind, &grad)?, grad))
            }
            None => None,
        };
        let control = GpuControl::new(
            ctx,
            n,
            case.rho0 as f32,
            &case.guard_box(),
            &ControlBuffers { pos: &pos, vel: &vel, acc: &acc, kind: &kind },
        )?;
        Ok(GpuSolver {
            ctx,
            n,
            pos,
            vel,
            acc,
            pred,
            kind,
            id,
            sorted,
            work: [cell, count, start, order, p_term],
            integrate,
            bin,
            scan,
            scatter,
            gathers,
            rates,
            shift,
            control,
            max_speed: cpu.max_speed,
            time: cpu.time,
            step: cpu.step,
            dt: cpu.dt,
            dt_limit: cpu.dt_limit,
            case,
        })
    }

    /// One kick-drift-kick step of length dt, as `Solver::advance`.
    pub fn advance(&mut self, dt: f64) -> Result<Result<(), BlowUp>> {
        let ctx = self.ctx;
        self.integrate.set_dt(ctx, dt as f32);
        let mut e = ctx.device.create_command_encoder(&Default::default());
        self.integrate.record_first_half(&mut e);
        self.bin.record(&mut e);
        self.scan.record(&mut e);
        self.scatter.record(&mut e);
        for g in &self.gathers {
            g.record(&mut e);
        }
        for (src, dst) in self.sorted.iter().zip([&self.pos, &self.vel, &self.pred, &self.kind, &self.id]) {
            e.copy_buffer_to_buffer(src, 0, dst, 0, src.size());
        }
        self.rates.record(&mut e);
        self.integrate.record_kick(&mut e);
        if let (Some((shift, _)), Some(a)) = (&self.shift, self.case.effects.particle_shifting) {
            shift.set_coefficient(ctx, (a * dt * self.max_speed * self.case.h) as f32);
            shift.record(&mut e);
        }
        self.control.record(ctx, &mut e);
        ctx.queue.submit([e.finish()]);
        self.time += dt;
        self.step += 1;
        let c = self.control.read(ctx)?;
        Ok(self.apply_control(c))
    }

    fn apply_control(&mut self, c: ControlResult) -> Result<(), BlowUp> {
        if let Some(i) = c.outside {
            let (lo, hi) = self.case.guard_box();
            return Err(BlowUp {
                quantity: "position",
                particle_id: i as u64,
                detail: format!(
                    "outside the domain and its base (index in GPU order; the guard box is {lo:?} to {hi:?}): it went through the base or a closed side; lower the time step (cfl) or raise the sound speed"
                ),
            });
        }
        if let Some(i) = c.non_finite {
            return Err(BlowUp {
                quantity: "a value",
                particle_id: i as u64,
                detail: "that is not finite (index in GPU order)".into(),
            });
        }
        if c.max_density_deviation as f64 > MAX_DENSITY_DEVIATION {
            return Err(BlowUp {
                quantity: "density",
                particle_id: 0,
                detail: format!(
                    "{:.0} % from rho0 (the guard allows {:.0} %): raise the sound speed",
                    100.0 * c.max_density_deviation,
                    100.0 * MAX_DENSITY_DEVIATION
                ),
            });
        }
        let (dt, limit) = match self.case.fixed_dt {
            Some(dt) => (dt, DtLimit::Fixed),
            None => self.case.stable_dt(
                (c.max_speed_sq as f64).sqrt(),
                (c.max_accel_sq as f64).sqrt(),
                c.max_density as f64,
            ),
        };
        self.dt = dt;
        self.dt_limit = limit;
        self.max_speed = (c.max_speed_sq as f64).sqrt();
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// Bytes of every buffer this solver allocated on the device (particle arrays, sorted copies, grid
    /// arrays, scan levels, shifting gradients, uniforms, the control reduction and its staging copy):
    /// what a run of this scene holds on the GPU, bar the transient read-backs of snapshots.
    pub fn buffer_bytes(&self) -> u64 {
        let particles = [&self.pos, &self.vel, &self.acc, &self.pred, &self.kind, &self.id];
        let own: u64 = particles.into_iter().chain(&self.sorted).chain(&self.work).map(wgpu::Buffer::size).sum();
        let shift = self.shift.as_ref().map_or(0, |(stage, grad)| stage.bytes() + grad.size());
        own + shift
            + self.integrate.bytes()
            + self.bin.bytes()
            + self.scan.bytes()
            + self.scatter.bytes()
            + self.gathers.iter().map(GpuGather::bytes).sum::<u64>()
            + self.rates.bytes()
            + self.control.bytes()
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// A snapshot of the GPU state (the particle buffers read back; pressure from the density).
    pub fn snapshot(&self) -> Result<Snapshot> {
        let (pos, vel, id) = self.read_state()?;
        let n = self.n as u64;
        let acc: Vec<[f32; 4]> = bytemuck::cast_slice(&self.ctx.read_back(&self.acc, n * 16)?).to_vec();
        let kind: Vec<u32> = bytemuck::cast_slice(&self.ctx.read_back(&self.kind, n * 4)?).to_vec();
        let eos =
            self.case.effects.pressure.as_ref().map(|p| EquationOfState::<f64>::new(p, self.case.rho0, self.case.c0));
        let xyz = |v: &[[f32; 4]]| v.iter().flat_map(|x| x[..D].iter().map(|&c| c as f64)).collect::<Vec<f64>>();
        let w = |v: &[[f32; 4]]| v.iter().map(|x| x[3] as f64).collect::<Vec<f64>>();
        let density = w(&vel);
        let pressure = density.iter().map(|&r| eos.as_ref().map_or(0.0, |e| e.pressure(r))).collect();
        let field = |name: &str, components, data| Field { name: name.to_string(), components, data };
        Ok(Snapshot {
            dimension: D,
            time: self.time,
            step: self.step,
            scene: self.case.text.clone(),
            fields: vec![
                field("position", D, xyz(&pos)),
                field("velocity", D, xyz(&vel)),
                field("density", 1, density),
                field("pressure", 1, pressure),
                field("mass", 1, w(&pos)),
                field("acceleration", D, xyz(&acc)),
                field("density_rate", 1, w(&acc)),
            ],
            kind: kind.iter().map(|&k| k as u8).collect(),
            counters: vec![
                ("injected".into(), 0),
                ("removed".into(), 0),
                ("next_id".into(), id.iter().max().map_or(0, |&m| m as u64 + 1)),
            ],
            id: id.iter().map(|&i| i as u64).collect(),
        })
    }

    /// Positions, velocities, densities and ids read back (for snapshots and comparisons).
    pub fn read_state(&self) -> Result<(Vec<[f32; 4]>, Vec<[f32; 4]>, Vec<u32>)> {
        let bytes4 = self.n as u64 * 16;
        let pos = bytemuck::cast_slice(&self.ctx.read_back(&self.pos, bytes4)?).to_vec();
        let vel = bytemuck::cast_slice(&self.ctx.read_back(&self.vel, bytes4)?).to_vec();
        let id = bytemuck::cast_slice(&self.ctx.read_back(&self.id, self.n as u64 * 4)?).to_vec();
        Ok((pos, vel, id))
    }
}
