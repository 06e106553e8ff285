//! One compute pipeline with its bind group: how every stage host records a dispatch.

use super::{GpuContext, dispatch_size, shader};
use anyhow::{Result, bail};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

pub struct Dispatch {
    pipeline: wgpu::ComputePipeline,
    /// The bind group for each role of the ping-pong pairs (one when the dispatch binds none).
    binds: Vec<wgpu::BindGroup>,
    /// Which role is current (the solver's [`PingPong::parity`]), when there are two.
    parity: Option<Arc<AtomicUsize>>,
    groups: (u32, u32),
}

/// The particle arrays the sort's gather writes into a second set (pos and sorted pos, ...): after
/// each gather the second set is the particles, so nothing is copied back (ping-pong). A dispatch
/// made on this thread while a solver's pairs are set ([`PingPong::scope`]) that binds
/// either buffer of a pair gets a second bind group with every pair swapped, and records the one
/// `parity` selects.
pub struct PingPong {
    pub pairs: Vec<(wgpu::Buffer, wgpu::Buffer)>,
    /// 0: the first buffer of each pair holds the particles, 1: the second.
    pub parity: Arc<AtomicUsize>,
}

thread_local! {
    /// The pairs of the solver whose stages this thread is making (a thread's own: the tests build
    /// solvers on one device from several threads at once).
    static BUILDING: std::cell::RefCell<Option<Arc<PingPong>>> = const { std::cell::RefCell::new(None) };
}

/// While alive, the dispatches this thread makes bind the pairs in both roles.
pub struct PingPongScope(());

impl Drop for PingPongScope {
    fn drop(&mut self) {
        BUILDING.with(|b| *b.borrow_mut() = None);
    }
}

impl PingPong {
    /// Makes the dispatches made on this thread, until the scope ends, bind these pairs in both roles.
    pub fn scope(self: &Arc<Self>) -> PingPongScope {
        BUILDING.with(|b| *b.borrow_mut() = Some(self.clone()));
        PingPongScope(())
    }

    /// The buffer of `b`'s pair that holds the particles now (`b` itself when it is in no pair).
    pub fn current<'b>(&'b self, b: &'b wgpu::Buffer) -> &'b wgpu::Buffer {
        if self.parity.load(Ordering::Relaxed) == 0 {
            return b;
        }
        self.partner(b).unwrap_or(b)
    }

    /// The other buffer of `b`'s pair.
    fn partner(&self, b: &wgpu::Buffer) -> Option<&wgpu::Buffer> {
        self.pairs.iter().find_map(|(x, y)| {
            if x == b {
                Some(y)
            } else if y == b {
                Some(x)
            } else {
                None
            }
        })
    }

    /// Swaps the roles: the gather's outputs become the particles.
    pub fn flip(&self) {
        self.parity.fetch_xor(1, Ordering::Relaxed);
    }
}

impl Dispatch {
    /// Entry point `main` of shaders/STAGE.wgsl with `buffers` at bindings 0, 1, ..., over `items` in
    /// workgroups of 64.
    pub fn new(ctx: &GpuContext, stage: &str, buffers: &[&wgpu::Buffer], items: u32) -> Result<Dispatch> {
        let bindings: Vec<(u32, &wgpu::Buffer)> = buffers.iter().enumerate().map(|(i, b)| (i as u32, *b)).collect();
        Dispatch::entry(ctx, stage, "main", &bindings, items, &[])
    }

    /// An entry point with the buffers it uses at the bindings given (pipelines use automatic
    /// layouts, which hold only the bindings an entry point reads or writes), and values for the
    /// shader's override constants (how a stage is specialised to a scene's effects).
    /// Refuses, naming the limit and the excess, a stage that binds more storage buffers than the
    /// adapter allows per shader stage, or needs more workgroups than a 2-D dispatch can hold.
    pub fn entry(
        ctx: &GpuContext,
        stage: &str,
        entry: &str,
        bindings: &[(u32, &wgpu::Buffer)],
        items: u32,
        constants: &[(&str, f64)],
    ) -> Result<Dispatch> {
        let storage = bindings.iter().filter(|(_, b)| b.usage().contains(wgpu::BufferUsages::STORAGE)).count() as u32;
        let max_storage = ctx.limits.max_storage_buffers_per_shader_stage;
        if storage > max_storage {
            bail!(
                "stage `{stage}` ({entry}) binds {storage} storage buffers, but {} allows {max_storage} per shader stage (max_storage_buffers_per_shader_stage): {} too many; run this scene with --backend cpu",
                ctx.info.name,
                storage - max_storage
            );
        }
        let max_groups = ctx.limits.max_compute_workgroups_per_dimension;
        let groups = dispatch_size(items, 64, max_groups);
        if groups.1 > max_groups {
            bail!(
                "stage `{stage}` ({entry}) needs {} workgroups of 64 for {items} items, more than a 2-D dispatch holds on {} ({max_groups}^2, max_compute_workgroups_per_dimension)",
                items.div_ceil(64),
                ctx.info.name
            );
        }
        let module = shader::module(&ctx.device, &format!("{stage}.wgsl"));
        let pipeline = ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module: &module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
            cache: None,
        });
        let layout = pipeline.get_bind_group_layout(0);
        let bind_group = |pick: &dyn Fn(&wgpu::Buffer) -> wgpu::Buffer| {
            let buffers: Vec<wgpu::Buffer> = bindings.iter().map(|(_, b)| pick(b)).collect();
            let entries: Vec<wgpu::BindGroupEntry> = bindings
                .iter()
                .zip(&buffers)
                .map(|((i, _), b)| wgpu::BindGroupEntry { binding: *i, resource: b.as_entire_binding() })
                .collect();
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(entry),
                layout: &layout,
                entries: &entries,
            })
        };
        let mut binds = vec![bind_group(&|b| b.clone())];
        let scope = BUILDING.with(|b| b.borrow().clone());
        let paired = scope.as_ref().filter(|pp| bindings.iter().any(|(_, b)| pp.partner(b).is_some()));
        let parity = paired.map(|pp| {
            binds.push(bind_group(&|b| pp.partner(b).unwrap_or(b).clone()));
            pp.parity.clone()
        });
        Ok(Dispatch { pipeline, binds, parity, groups })
    }

    /// The same for a shader whose workgroups hold `size` invocations, or a fixed grid of them.
    pub fn with_groups(mut self, groups: (u32, u32)) -> Dispatch {
        self.groups = groups;
        self
    }

    /// Records this dispatch in a compute pass of its own.
    pub fn record_pass(&self, encoder: &mut wgpu::CommandEncoder, label: &str) {
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(label), timestamp_writes: None });
        self.record(&mut pass);
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_pipeline(&self.pipeline);
        let role = self.parity.as_ref().map_or(0, |p| p.load(Ordering::Relaxed));
        pass.set_bind_group(0, &self.binds[role], &[]);
        pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
    }
}
