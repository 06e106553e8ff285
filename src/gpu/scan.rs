//! Host of stage `scan` (shaders/scan.wgsl; CPU twin src/cpu/scan.rs): an exclusive prefix sum of
//! any length as a multi-level scan, its passes and buffers built once for fixed buffers, so a step
//! only records them.

use super::{GpuContext, dispatch_size, shader};
use anyhow::Result;

struct Pass {
    pipeline: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    groups: (u32, u32),
}

pub struct GpuScan {
    passes: Vec<Pass>,
    _buffers: Vec<wgpu::Buffer>,
}

const BLOCK: u32 = 256;

struct Builder<'a> {
    ctx: &'a GpuContext,
    blocks: wgpu::ComputePipeline,
    add: wgpu::ComputePipeline,
    passes: Vec<Pass>,
    buffers: Vec<wgpu::Buffer>,
}

impl Builder<'_> {
    fn params(&mut self, n: u32) -> wgpu::Buffer {
        self.ctx.uniform("scan params", &glam::UVec4::new(n, 0, 0, 0))
    }

    fn pass(&mut self, pipeline: &wgpu::ComputePipeline, buffers: &[&wgpu::Buffer], groups: (u32, u32)) {
        let layout = pipeline.get_bind_group_layout(0);
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect();
        let bind = self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scan"),
            layout: &layout,
            entries: &entries,
        });
        self.passes.push(Pass { pipeline: pipeline.clone(), bind, groups });
    }

    /// Exclusive scan of `n` elements of `input` into `output`.
    fn level(&mut self, input: &wgpu::Buffer, output: &wgpu::Buffer, n: u32) {
        let max = self.ctx.limits.max_compute_workgroups_per_dimension;
        let blocks = n.div_ceil(BLOCK).max(1);
        let groups = dispatch_size(n, BLOCK, max);
        let params = self.params(n);
        let sums = self.ctx.storage_buffer("scan block sums", blocks as u64 * 4);
        let blocks_pipeline = self.blocks.clone();
        self.pass(&blocks_pipeline, &[&params, input, output, &sums], groups);
        if blocks > 1 {
            let scanned = self.ctx.storage_buffer("scan block offsets", blocks as u64 * 4);
            self.level(&sums, &scanned, blocks);
            let add = self.add.clone();
            self.pass(&add, &[&params, &scanned, output], groups);
            self.buffers.push(scanned);
        }
        self.buffers.push(sums);
        self.buffers.push(params);
    }
}

impl GpuScan {
    /// Passes that write the exclusive scan of `count` (n values) into `start` (n + 1 values, the
    /// last the total).
    pub fn new(ctx: &GpuContext, count: &wgpu::Buffer, start: &wgpu::Buffer, n: u32) -> Result<GpuScan> {
        ctx.check_binding("the cell counts", n as u64 * 4)?;
        let module = shader::module(&ctx.device, "scan.wgsl");
        let pipeline = |entry: &str| {
            ctx.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let total = pipeline("write_total");
        let mut b = Builder {
            ctx,
            blocks: pipeline("scan_blocks"),
            add: pipeline("add_offsets"),
            passes: Vec::new(),
            buffers: Vec::new(),
        };
        b.level(count, start, n);
        let params = b.params(n);
        b.pass(&total, &[&params, count, start], (1, 1));
        b.buffers.push(params);
        Ok(GpuScan { passes: b.passes, _buffers: b.buffers })
    }

    /// Bytes of the buffers this stage allocated (the block sums of every level and the parameters).
    pub fn bytes(&self) -> u64 {
        self._buffers.iter().map(wgpu::Buffer::size).sum()
    }

    pub fn record(&self, encoder: &mut wgpu::CommandEncoder) {
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("scan"), timestamp_writes: None });
        for p in &self.passes {
            pass.set_pipeline(&p.pipeline);
            pass.set_bind_group(0, &p.bind, &[]);
            pass.dispatch_workgroups(p.groups.0, p.groups.1, 1);
        }
    }
}
