//! Host of stage `control` (shaders/control.wgsl; CPU twin `cpu::control`): the per-step
//! reductions for the guard, the next time step chosen on the device, and the particles the guard
//! would name, copied with the run's counters into one slot of a ring of mappable buffers, so that
//! the host reads a step's [`READ_BACK_BYTES`] while later steps run.

use super::dispatch::Dispatch;
use super::{GpuContext, dispatch_size};
use crate::scene::{DtLimit, DtRule};
use crate::step::layout::{DT_LIMITS, counter};
use anyhow::{Context, Result};
use glam::{UVec4, Vec4};

/// Steps the host may have submitted and not yet read back: the ring's slots. Four keep a GPU busy
/// for three steps while the host reads the oldest; more only delay the report of a blow-up.
pub const RING: usize = 4;

/// Where each part lies in a read-back: the maxima (16 B), the run's counters (4 B each), the clock
/// the step chose for the next (16 B; the one it ran with is the step before's, or the host's), the
/// three particles the guard may name (32 B each).
const COUNTERS_AT: u64 = 16;
const NEXT_AT: u64 = COUNTERS_AT + 4 * counter::COUNT as u64;
const FOUND_AT: u64 = NEXT_AT + 16;
/// What a step reads back.
pub const READ_BACK_BYTES: u64 = FOUND_AT + 96;

/// A step's time step as the device holds it (shaders/control.wgsl `clock`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clock {
    pub dt: f32,
    /// The largest speed of the step before (particle shifting's speed).
    pub max_speed: f32,
    pub limit: DtLimit,
}

impl Clock {
    /// As shaders/control.wgsl lays it out.
    pub fn words(&self) -> [f32; 4] {
        [0.5 * self.dt, self.dt, self.max_speed, limit_code(self.limit) as f32]
    }

    fn from_words(w: &[f32]) -> Clock {
        let code = w[3] as usize;
        Clock { dt: w[1], max_speed: w[2], limit: DT_LIMITS.get(code).map_or(DtLimit::Acoustic, |l| l.1) }
    }
}

fn limit_code(limit: DtLimit) -> u32 {
    DT_LIMITS.iter().position(|l| l.1 == limit).expect("every limit has a code") as u32
}

/// A particle the guard may name, as the step left it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    pub slot: u32,
    pub id: u32,
    pub position: [f32; 3],
    pub density: f32,
}

/// What one step's reduction found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlResult {
    pub max_speed_sq: f32,
    pub max_accel_sq: f32,
    pub max_density: f32,
    pub max_density_deviation: f32,
    /// The particle with a non-finite value (lowest index), the fluid particle outside the guard box
    /// (lowest index) and the fluid particle farthest from rho0.
    pub non_finite: Option<Found>,
    pub outside: Option<Found>,
    pub deviation: Option<Found>,
    /// The run's counters (src/gpu/inject.rs: next id, injected, removed, live, slots needed).
    pub counters: [u32; counter::COUNT],
    /// The time step the device chose for the next step.
    pub next: Clock,
}

impl ControlResult {
    fn parse(bytes: &[u8]) -> ControlResult {
        let word = |at: u64| {
            let at = at as usize;
            u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
        };
        let float = |at: u64| f32::from_bits(word(at));
        let clock = |at: u64| Clock::from_words(&[float(at), float(at + 4), float(at + 8), float(at + 12)]);
        let found = |k: u64| {
            let at = FOUND_AT + 32 * k;
            let slot = word(at + 20);
            (slot != u32::MAX).then(|| Found {
                slot,
                id: word(at + 16),
                position: [float(at), float(at + 4), float(at + 8)],
                density: float(at + 12),
            })
        };
        ControlResult {
            max_speed_sq: float(0),
            max_accel_sq: float(4),
            max_density: float(8),
            max_density_deviation: float(12),
            non_finite: found(0),
            outside: found(1),
            deviation: found(2),
            counters: std::array::from_fn(|k| word(COUNTERS_AT + 4 * k as u64)),
            next: clock(NEXT_AT),
        }
    }
}

#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub(crate) struct ControlUniform {
    rho0: Vec4,
    counts: UVec4,
    box_lo: Vec4,
    box_hi: Vec4,
    layer: Vec4,
    ambient: Vec4,
    rule: Vec4,
    limits: Vec4,
    fixed: Vec4,
}

/// Where the base's excess density is measured (scenes with a source; `cpu::inject::base_excess`).
pub struct BaseLayer {
    /// The lowest height of the base's top layer.
    pub bottom: f32,
    pub vertical: u32,
    /// The ambient's density law (`cpu::ambient::AmbientDensity::power_law`).
    pub ambient: [f64; 3],
}

/// How the next time step is chosen: the scene's rule, or its fixed step.
pub struct TimeStepRule {
    pub rule: DtRule,
    pub fixed: Option<f64>,
}

pub struct GpuControl {
    partials: Dispatch,
    finish: Dispatch,
    /// Over ranks: the clock from every rank's maxima.
    choose: Dispatch,
    locate: Dispatch,
    bad: wgpu::Buffer,
    /// 0xffffffff twice: copied over `bad` before each reduction.
    no_index: wgpu::Buffer,
    result: wgpu::Buffer,
    found: wgpu::Buffer,
    /// The time step the next step runs with (the host writes it for a step whose dt it chooses).
    clock: wgpu::Buffer,
    /// Mappable read-backs, one per step in flight: the step's own commands fill them, so a step
    /// allocates nothing.
    staging: Vec<wgpu::Buffer>,
    counters: wgpu::Buffer,
    _buffers: [wgpu::Buffer; 3],
}

/// The particle buffers the reduction reads (layout in shaders/common/particle.wgsl).
pub struct ControlBuffers<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    pub acc: &'a wgpu::Buffer,
    pub kind: &'a wgpu::Buffer,
    pub id: &'a wgpu::Buffer,
    pub counters: &'a wgpu::Buffer,
}

/// f32 has no infinity a shader may rely on: a limit the scene does not have is this long.
const NO_LIMIT: f32 = 3.0e38;

fn finite(x: f64) -> f32 {
    if x.is_finite() { x as f32 } else { NO_LIMIT }
}

impl GpuControl {
    /// `guard_box`: the box fluid must stay in (`Case::guard_box`); `base`: where the base's excess is
    /// measured, for the inflow buffer (written into the counters).
    pub fn new(
        ctx: &GpuContext,
        n: u32,
        guard_box: &(Vec<f64>, Vec<f64>),
        base: Option<&BaseLayer>,
        time_step: &TimeStepRule,
        b: &ControlBuffers<'_>,
    ) -> Result<GpuControl> {
        let (lo, hi) = guard_box;
        let r = &time_step.rule;
        let rho0 = r.rho0 as f32;
        let corner =
            |v: &[f64], fill: f32| Vec4::from_array(std::array::from_fn(|k| v.get(k).map_or(fill, |&x| x as f32)));
        let groups = dispatch_size(n, 256, ctx.limits.max_compute_workgroups_per_dimension);
        let blocks = n.div_ceil(256).max(1);
        let uniform = ControlUniform {
            rho0: Vec4::new(1.0 / rho0, 0.0, 0.0, 0.0),
            counts: UVec4::new(n, blocks, base.map_or(0, |l| l.vertical), base.is_some() as u32),
            box_lo: corner(lo, -1e30),
            box_hi: corner(hi, 1e30),
            layer: Vec4::new(base.map_or(0.0, |l| l.bottom), rho0, 0.0, 0.0),
            ambient: base.map_or(Vec4::ZERO, |l| super::inject::ambient_law(l.ambient)),
            rule: Vec4::new(r.cfl_h as f32, r.c0 as f32, r.h as f32, r.sound_exponent as f32),
            limits: Vec4::new(finite(r.viscous), finite(r.density_diffusion), finite(r.buoyancy), finite(r.sponge)),
            fixed: Vec4::new(time_step.fixed.unwrap_or(0.0) as f32, time_step.fixed.is_some() as u32 as f32, 0.0, 0.0),
        };
        let params = ctx.uniform("control params", &uniform);
        let partial = ctx.storage_buffer("control partials", blocks as u64 * 32);
        let partial_slot = ctx.storage_buffer("control partial slots", blocks as u64 * 4);
        let bad = ctx.storage_buffer("control guard indices", 8);
        let no_index = ctx.storage_buffer("control no index", 8);
        ctx.queue.write_buffer(&no_index, 0, bytemuck::cast_slice(&[u32::MAX; 2]));
        let result = ctx.storage_buffer("control result", 16);
        let found = ctx.storage_buffer("control found", 96);
        let clock = ctx.storage_buffer("control clock", 16);
        let partials = Dispatch::entry(
            ctx,
            "control",
            "partials",
            &[
                (0, &params),
                (1, b.pos),
                (2, b.vel),
                (3, b.acc),
                (4, b.kind),
                (5, &partial),
                (6, &bad),
                (11, &partial_slot),
            ],
            n,
            &[],
        )?
        .with_groups(groups);
        let finish = Dispatch::entry(
            ctx,
            "control",
            "finish",
            &[
                (0, &params),
                (5, &partial),
                (7, &result),
                (8, b.counters),
                (9, &clock),
                (11, &partial_slot),
                (12, &found),
            ],
            1,
            &[],
        )?
        .with_groups((1, 1));
        let locate = Dispatch::entry(
            ctx,
            "control",
            "locate",
            &[(0, &params), (1, b.pos), (2, b.vel), (6, &bad), (10, b.id), (12, &found)],
            1,
            &[],
        )?
        .with_groups((1, 1));
        let choose = Dispatch::entry(ctx, "control", "choose", &[(0, &params), (7, &result), (9, &clock)], 1, &[])?
            .with_groups((1, 1));
        let staging = (0..RING)
            .map(|_| {
                ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("control read-back"),
                    size: READ_BACK_BYTES,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            })
            .collect();
        Ok(GpuControl {
            partials,
            finish,
            choose,
            locate,
            bad,
            no_index,
            result,
            found,
            clock,
            staging,
            counters: b.counters.clone(),
            _buffers: [params, partial, partial_slot],
        })
    }

    /// Bytes of the buffers this stage allocated, the mappable read-backs included.
    pub fn bytes(&self) -> u64 {
        let own = [&self.bad, &self.no_index, &self.result, &self.found, &self.clock];
        self._buffers.iter().chain(own).chain(&self.staging).map(wgpu::Buffer::size).sum()
    }

    /// The time step the next step runs with (dt / 2, dt, the largest speed, the limit; `Clock::words`).
    pub fn clock(&self) -> &wgpu::Buffer {
        &self.clock
    }

    /// Sets the next step's time step from the host (a step that lands on a snapshot or the end,
    /// or a twin test's): written before the next submission's commands run.
    pub fn set_clock(&self, ctx: &GpuContext, clock: &Clock) {
        ctx.queue.write_buffer(&self.clock, 0, bytemuck::cast_slice(&clock.words()));
    }

    /// The reductions, the next time step and the particles found, copied into read-back `ring`.
    pub fn record(&self, encoder: &mut wgpu::CommandEncoder, ring: usize) {
        encoder.copy_buffer_to_buffer(&self.no_index, 0, &self.bad, 0, 8);
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("control"), timestamp_writes: None });
        self.partials.record(&mut pass);
        self.finish.record(&mut pass);
        self.locate.record(&mut pass);
        drop(pass);
        let staging = &self.staging[ring];
        encoder.copy_buffer_to_buffer(&self.result, 0, staging, 0, 16);
        encoder.copy_buffer_to_buffer(&self.counters, 0, staging, COUNTERS_AT, 4 * counter::COUNT as u64);
        encoder.copy_buffer_to_buffer(&self.clock, 0, staging, NEXT_AT, 16);
        encoder.copy_buffer_to_buffer(&self.found, 0, staging, FOUND_AT, 96);
    }

    /// On one rank of several: the next step's clock chosen on this device from every rank's maxima
    /// (speed^2, acceleration^2, density, deviation), as one rank holding all the particles chooses it
    /// (`finish`), read back.
    pub fn choose(&self, ctx: &GpuContext, maxima: [f32; 4]) -> Result<Clock> {
        ctx.queue.write_buffer(&self.result, 0, bytemuck::cast_slice(&maxima));
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        self.choose.record_pass(&mut encoder, "control: choose");
        ctx.queue.submit([encoder.finish()]);
        let words: Vec<f32> = bytemuck::cast_slice(&ctx.read_back(&self.clock, 16)?).to_vec();
        Ok(Clock::from_words(&words))
    }

    /// Asks for read-back `ring` once the submission that fills it is done; `read` takes it.
    pub fn request(&self, ring: usize) -> std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>> {
        let (tx, rx) = std::sync::mpsc::channel();
        self.staging[ring].slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        rx
    }

    /// Read-back `ring` after `request` (waits for its submission only if it is not done yet).
    pub fn read(
        &self,
        ctx: &GpuContext,
        ring: usize,
        submission: wgpu::SubmissionIndex,
        mapped: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
    ) -> Result<ControlResult> {
        let wait = wgpu::PollType::Wait { submission_index: Some(submission), timeout: None };
        ctx.device.poll(wait).context("waiting for the GPU")?;
        ctx.check_device()?;
        mapped.recv().context("the GPU read-back was dropped")?.context("cannot map the read-back buffer")?;
        let staging = &self.staging[ring];
        let result =
            ControlResult::parse(&staging.slice(..).get_mapped_range().context("cannot read the mapped buffer")?);
        staging.unmap();
        Ok(result)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_read_back_is_188_bytes() {
        // docs/performance.md and docs/stability.md quote this size.
        assert_eq!(super::READ_BACK_BYTES, 188);
    }
}
