//! The wgpu device: which adapter, with the adapter's own limits requested (the WebGPU defaults are
//! far below what real GPUs and lavapipe offer).

use anyhow::{Context, Result, bail};
use std::sync::{Arc, Mutex};

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "GpuContext({})", self.describe())
    }
}

pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    /// Whether the device writes timestamps between the commands of an encoder (`bench --stages`
    /// times each stage inside one submission with them).
    pub timestamps: bool,
    /// The first error the device raised outside an error scope (wgpu's default is to panic): kept
    /// here and returned by the next read-back, so a failing run stops with a message and its last
    /// good snapshot.
    uncaptured: Arc<Mutex<Option<String>>>,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter wgpu finds, on every backend.
pub fn adapters() -> Vec<(wgpu::AdapterInfo, wgpu::Limits)> {
    let all = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()));
    all.iter().map(|a| (a.get_info(), a.limits())).collect()
}

/// Which adapter a context opens.
enum Pick<'a> {
    /// The first whose name contains this (case-insensitive), or the default one.
    Named(Option<&'a str>),
    /// A node's local rank: its hardware GPU.
    Local(usize),
}

impl GpuContext {
    /// The first adapter whose name contains `name` (case-insensitive), or the default one.
    pub fn new(name: Option<&str>) -> Result<GpuContext> {
        Self::with_limits(name, |limits| limits)
    }

    /// The same with the adapter's limits adjusted before the device is requested (lower limits show
    /// how a scene fares on a smaller GPU, and let the tests reach the refusals).
    pub fn with_limits(name: Option<&str>, adjust: impl FnOnce(wgpu::Limits) -> wgpu::Limits) -> Result<GpuContext> {
        Self::open(Pick::Named(name), adjust)
    }

    /// On one of several ranks on a node: the hardware GPU of its place among the node's ranks
    /// (`local` modulo how many there are: ranks beyond the GPUs share them), or the default adapter
    /// (lavapipe) where the node has none.
    pub fn for_local_rank(local: usize) -> Result<GpuContext> {
        Self::open(Pick::Local(local), |limits| limits)
    }

    fn open(pick: Pick<'_>, adjust: impl FnOnce(wgpu::Limits) -> wgpu::Limits) -> Result<GpuContext> {
        let instance = instance();
        let name = match pick {
            Pick::Named(name) => name,
            Pick::Local(_) => None,
        };
        let hardware = |a: &wgpu::Adapter| {
            matches!(a.get_info().device_type, wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu)
        };
        let local = match pick {
            Pick::Local(local) => {
                let gpus: Vec<wgpu::Adapter> = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
                    .into_iter()
                    .filter(hardware)
                    .collect();
                let count = gpus.len();
                gpus.into_iter().nth(local % count.max(1))
            }
            Pick::Named(_) => None,
        };
        let adapter = match (local, name) {
            (Some(a), _) => a,
            (None, name) => match name {
                Some(name) => {
                    let wanted = name.trim().to_lowercase();
                    if wanted.is_empty() {
                        bail!(
                            "--adapter {name:?} is empty and would match any adapter; give part of one's name (plumesph adapters lists them)"
                        );
                    }
                    let all = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
                    let names: Vec<String> = all.iter().map(|a| a.get_info().name).collect();
                    match all.into_iter().find(|a| a.get_info().name.to_lowercase().contains(&wanted)) {
                        Some(a) => a,
                        None => bail!("no GPU adapter matches `{name}`; found: {}", names.join(", ")),
                    }
                }
                None => pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                    .context("no GPU adapter found (install mesa-vulkan-drivers for the software adapter lavapipe)")?,
            },
        };
        let info = adapter.get_info();
        let limits = adjust(adapter.limits());
        let timestamp_features = wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS;
        let timestamps = adapter.features().contains(timestamp_features);
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("plumesph"),
            required_limits: limits.clone(),
            required_features: if timestamps { timestamp_features } else { wgpu::Features::empty() },
            ..Default::default()
        }))
        .with_context(|| format!("cannot open the GPU device {}", info.name))?;
        let uncaptured = Arc::new(Mutex::new(None));
        let first = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = first.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| e.to_string());
        }));
        Ok(GpuContext { device, queue, info, limits, timestamps, uncaptured })
    }

    /// The error the device raised outside any scope since it was opened, if it raised one.
    pub fn check_device(&self) -> Result<()> {
        match self.uncaptured.lock().unwrap_or_else(|p| p.into_inner()).as_ref() {
            Some(e) => bail!("the GPU device {} failed: {e}", self.info.name),
            None => Ok(()),
        }
    }

    /// Runs `make` (buffers, pipelines) and turns an out-of-memory or validation error the device
    /// raises meanwhile into an error naming `what`.
    pub fn guarded<R>(&self, what: &str, make: impl FnOnce() -> Result<R>) -> Result<R> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let invalid = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let made = make();
        let invalid = pollster::block_on(invalid.pop());
        let oom = pollster::block_on(oom.pop());
        if oom.is_some() {
            bail!(
                "{what}: the GPU {} ran out of memory; use fewer particles (a larger particles.spacing or a smaller domain) or --backend cpu",
                self.info.name
            );
        }
        if let Some(e) = invalid {
            bail!("{what}: the GPU {} refused the buffers or shaders: {e}", self.info.name);
        }
        made
    }

    /// Refuses `bytes` of buffers where the adapter cannot hold them. A software adapter (lavapipe)
    /// keeps its buffers in host memory, as much again passes through host copies while they are
    /// uploaded, and the system's out-of-memory killer would end the process without a message, so
    /// host memory is checked first; a hardware GPU does not say how much it has free, so its
    /// out-of-memory error is caught when the buffers are made ([`GpuContext::guarded`]).
    pub fn ensure_memory(&self, what: &str, bytes: u64) -> Result<()> {
        if self.info.device_type == wgpu::DeviceType::Cpu {
            crate::memory::ensure_fits(
                2 * bytes as usize,
                &format!("{what} needs about {{}} of host memory on the software adapter {}", self.info.name),
                "use fewer particles (a larger particles.spacing or a smaller domain) or --backend cpu, the faster path without a GPU",
            )?;
        }
        Ok(())
    }

    pub fn describe(&self) -> String {
        format!("{} ({:?}, {:?})", self.info.name, self.info.backend, self.info.device_type)
    }

    pub fn storage_buffer(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    /// A uniform buffer holding `value`, laid out by encase (WGSL's uniform layout rules, checked).
    pub fn uniform<U: encase::ShaderType + encase::internal::WriteInto>(&self, label: &str, value: &U) -> wgpu::Buffer {
        self.uniform_buffer(label, &uniform_bytes(value))
    }

    /// Rewrites a uniform buffer made by [`GpuContext::uniform`].
    pub fn write_uniform<U: encase::ShaderType + encase::internal::WriteInto>(&self, buffer: &wgpu::Buffer, value: &U) {
        self.queue.write_buffer(buffer, 0, &uniform_bytes(value));
    }

    pub fn uniform_buffer(&self, label: &str, data: &[u8]) -> wgpu::Buffer {
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: data.len() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.queue.write_buffer(&buffer, 0, data);
        buffer
    }

    /// Copies `bytes` of a buffer back to the host (for tests, snapshots and small reductions).
    pub fn read_back(&self, buffer: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read back"),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes);
        self.queue.submit([encoder.finish()]);
        self.map_read(&staging, bytes)
    }

    /// Maps a MAP_READ buffer once the submitted work is done and copies out its first `bytes`.
    pub fn map_read(&self, staging: &wgpu::Buffer, bytes: u64) -> Result<Vec<u8>> {
        self.map_read_with(staging, bytes, <[u8]>::to_vec)
    }

    /// Waits for the GPU, maps the first `bytes` of `staging` and hands them to `read` (no copy of
    /// the whole read-back where the caller only takes what it needs from it).
    pub fn map_read_with<R>(&self, staging: &wgpu::Buffer, bytes: u64, read: impl FnOnce(&[u8]) -> R) -> Result<R> {
        let slice = staging.slice(..bytes);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).context("waiting for the GPU")?;
        self.check_device()?;
        rx.recv().context("the GPU read-back was dropped")?.context("cannot map the read-back buffer")?;
        let data = read(&slice.get_mapped_range().context("cannot read the mapped buffer")?);
        staging.unmap();
        Ok(data)
    }

    /// Checks a buffer size against the adapter's limits, naming the limit and the excess.
    pub fn check_binding(&self, what: &str, bytes: u64) -> Result<()> {
        let max = self.limits.max_storage_buffer_binding_size as u64;
        if bytes > max {
            bail!(
                "{what} needs a {:.1} MiB storage buffer, but {} allows {:.1} MiB per binding (max_storage_buffer_binding_size): {:.1}x too large",
                bytes as f64 / 1048576.0,
                self.info.name,
                max as f64 / 1048576.0,
                bytes as f64 / max as f64
            );
        }
        Ok(())
    }
}

/// The bytes of a uniform value in WGSL's uniform layout.
pub fn uniform_bytes<U: encase::ShaderType + encase::internal::WriteInto>(value: &U) -> Vec<u8> {
    let mut buffer = encase::UniformBuffer::new(Vec::new());
    buffer.write(value).expect("a uniform value always encodes into a growable buffer");
    buffer.into_inner()
}
