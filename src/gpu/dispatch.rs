//! One compute pipeline with its bind group: how every stage host records a dispatch.

use super::{GpuContext, dispatch_size, shader};
use anyhow::{Result, bail};

pub struct Dispatch {
    pipeline: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    groups: (u32, u32),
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
        let entries: Vec<wgpu::BindGroupEntry> = bindings
            .iter()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: *i, resource: b.as_entire_binding() })
            .collect();
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(entry),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        Ok(Dispatch { pipeline, bind, groups })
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
        pass.set_bind_group(0, &self.bind, &[]);
        pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
    }
}
