//! Hosts of stages `migrate`, `halo` and `trim` on the GPU (shaders/migrate.wgsl, halo.wgsl,
//! trim.wgsl; their CPU twins are in src/cpu/domain.rs): a run over MPI ranks with one device per
//! rank. The slabs, windows and neighbours are the CPU's (`cpu::domain::Domain`); here the device
//! packs the particles that leave and the halo's copies into records, and only those records cross
//! to the host and the network, never the particle arrays.
//!
//! The ranks give one rank's bits, as the CPU path does (src/cpu/domain.rs's notes): the window's
//! cells are stored with the rank's own first (shaders/common/grid.wgsl), so after the sort its
//! particles are the first slots, in one rank's order; `migrate` packs in slot order and puts what
//! arrives from lower ranks in slots the sort orders first (shaders/scatter.wgsl, `order_key`);
//! `halo` packs in that same order; and the time step is chosen on the device from every rank's
//! maxima, as one rank would choose it (shaders/control.wgsl, `choose`).

use super::GpuContext;
use super::dispatch::Dispatch;
use super::grid::GridUniform;
use super::inject::InjectBuffers;
use super::scan::GpuScan;
use crate::cpu::domain::{Domain, Traffic};
use crate::ranks::Ranks;
use anyhow::{Result, ensure};
use glam::{IVec4, UVec4};

/// u32 words in a record (shaders/common/record.wgsl): as f64 for the exchange, half as many.
pub const RECORD_WORDS: usize = 20;
const RECORD_F64: usize = RECORD_WORDS / 2;
/// Where the read-back holds the packed total (4 B), the run's counters, and the records.
const COUNTERS_AT: u64 = 16;
const RECORDS_AT: u64 = 128;
/// The word of a record that says where it goes (`migrate`: the rank; `halo`: a bit per neighbour).
const DEST_WORD: usize = 18;

#[derive(Clone, Copy, Debug, encase::ShaderType)]
struct MigrateUniform {
    counts: UVec4,
    arrivals: UVec4,
}

#[derive(Clone, Copy, Debug, encase::ShaderType)]
struct HaloUniform {
    counts: UVec4,
    windows: IVec4,
    order: UVec4,
    numbering: UVec4,
}

/// Which exchange a pack is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exchange {
    Migrate,
    Halo,
}

/// A pack's header: how many records it holds (still on the device) and the run's counters.
pub struct Packed {
    pub total: u32,
    pub counters: [u32; crate::step::layout::counter::COUNT],
}

pub struct GpuDomain {
    /// The slabs, this rank's window and its neighbours (the CPU path's).
    pub geometry: Domain,
    slots: u32,
    /// Records the `records` buffer (and the read-back) holds.
    capacity: u32,
    /// This rank's cells (the window's first) and the window's.
    own_cells: u32,
    records: wgpu::Buffer,
    rank: wgpu::Buffer,
    /// The pack's total and the run's counters, then (a second read-back, of the total's size) its
    /// records: a step copies only the records it sends.
    header: wgpu::Buffer,
    staging: wgpu::Buffer,
    migrate_params: wgpu::Buffer,
    halo_params: wgpu::Buffer,
    scan: GpuScan,
    migrate_mark: Dispatch,
    migrate_pack: Dispatch,
    migrate_free: Dispatch,
    migrate_unpack: Dispatch,
    halo_mark: Dispatch,
    halo_pack: Dispatch,
    halo_unpack: Dispatch,
    halo_renumber: Dispatch,
    trim: Dispatch,
    trim_starts: Dispatch,
    /// This step's arrivals from lower ranks: slots [a, b) (the sort orders them first).
    pub arrivals: (u32, u32),
    /// The copies the last `halo` received.
    pub ghosts: u32,
    /// Records this rank sent, per exchange, and the steps.
    pub sent: Traffic,
    /// The exchanges' host buffers, kept from step to step: the migrants' (destination, record) order,
    /// the records to send and those received, as f64 words for MPI.
    order: Vec<(u32, usize)>,
    send: Vec<f64>,
    send_counts: Vec<usize>,
    recv: Vec<f64>,
    recv_counts: Vec<usize>,
    _buffers: Vec<wgpu::Buffer>,
}

impl GpuDomain {
    /// The three stages' buffers and dispatches for `slots` particle slots on the windowed grid
    /// `grid`; `capacity` records per exchange to begin with (more are refused, naming the need). The
    /// particle buffers are the ping-pong pairs' first (the dispatches bind both roles); `start` the
    /// cell starts.
    pub fn new(
        ctx: &GpuContext,
        geometry: Domain,
        grid: &GridUniform,
        slots: u32,
        capacity: u32,
        b: &InjectBuffers<'_>,
        start: &wgpu::Buffer,
    ) -> Result<GpuDomain> {
        let cells = grid.counts[1];
        let own_cells = ((geometry.end() - geometry.first()) * geometry.layer_cells) as u32;
        let grid_buffer = ctx.uniform("domain grid", grid);
        let flags = ctx.storage_buffer("domain flags", slots as u64 * 4);
        let dest = ctx.storage_buffer("domain destinations", slots as u64 * 4);
        let rank = ctx.storage_buffer("domain ranks", (slots as u64 + 1) * 4);
        let scan = GpuScan::new(ctx, &flags, &rank, slots)?;
        let record_bytes = capacity as u64 * 4 * RECORD_WORDS as u64;
        ctx.check_binding("the exchanged particle records", record_bytes)?;
        let records = ctx.storage_buffer("domain records", record_bytes);
        let mappable = |label, size| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let header = mappable("domain read-back header", RECORDS_AT);
        let staging = mappable("domain read-back records", record_bytes);
        // The slabs' first layers, one per rank, then the whole grid's layers.
        let first_layers: Vec<u32> = geometry.slabs.starts.iter().map(|&s| s as u32).collect();
        let starts = ctx.storage_buffer("slab starts", first_layers.len() as u64 * 4);
        ctx.queue.write_buffer(&starts, 0, bytemuck::cast_slice(&first_layers));
        let ranks = geometry.slabs.ranks() as u32;
        let faces = (geometry.first() as u32, geometry.end() as u32);
        let migrate_params = ctx.uniform(
            "migrate params",
            &MigrateUniform {
                counts: UVec4::new(slots, faces.0, faces.1, ranks),
                arrivals: UVec4::new(0, 0, capacity, 0),
            },
        );
        let (near, count) = geometry.neighbours();
        let window = |k: usize| if k < count { geometry.window(near[k]) } else { (0, 0) };
        let ((w0, w1), (w2, w3)) = (window(0), window(1));
        let halo_params = ctx.uniform(
            "halo params",
            &HaloUniform {
                counts: UVec4::new(slots, faces.0, faces.1, count as u32),
                windows: IVec4::new(w0 as i32, w1 as i32, w2 as i32, w3 as i32),
                order: UVec4::new(0, 0, capacity, 0),
                numbering: UVec4::ZERO,
            },
        );
        let trim_params = ctx.uniform("trim params", &UVec4::new(slots, own_cells, cells, 0));
        let placeholder = ctx.storage_buffer("no scalars", 16);
        let scal = b.scal.unwrap_or(&placeholder);
        let constants = [("SCALARS", if b.scal.is_some() { 1.0 } else { 0.0 })];
        let particles = [(2, b.pos), (3, b.vel), (4, b.pred), (5, b.kind), (6, b.id), (7, scal)];
        let with = |extra: &[(u32, &wgpu::Buffer)]| -> Vec<(u32, wgpu::Buffer)> {
            particles.iter().chain(extra).map(|(k, b)| (*k, (*b).clone())).collect()
        };
        let entry = |stage: &str, entry: &str, bindings: Vec<(u32, wgpu::Buffer)>, items: u32| {
            let refs: Vec<(u32, &wgpu::Buffer)> = bindings.iter().map(|(k, b)| (*k, b)).collect();
            Dispatch::entry(ctx, stage, entry, &refs, items, &constants)
        };
        let own = |v: &[(u32, &wgpu::Buffer)]| -> Vec<(u32, wgpu::Buffer)> {
            v.iter().map(|(k, b)| (*k, (*b).clone())).collect()
        };
        let migrate_mark = entry(
            "migrate",
            "mark",
            own(&[
                (0, &migrate_params),
                (1, &grid_buffer),
                (2, b.pos),
                (5, b.kind),
                (8, &flags),
                (9, &dest),
                (12, &starts),
            ]),
            slots,
        )?;
        let migrate_pack =
            entry("migrate", "pack", with(&[(0, &migrate_params), (9, &dest), (10, &rank), (11, &records)]), slots)?;
        let migrate_free = entry("migrate", "free", own(&[(0, &migrate_params), (5, b.kind), (8, &flags)]), slots)?;
        let migrate_unpack = entry("migrate", "unpack", with(&[(0, &migrate_params), (11, &records)]), capacity)?;
        let halo_mark = entry(
            "halo",
            "mark",
            own(&[(0, &halo_params), (1, &grid_buffer), (2, b.pos), (5, b.kind), (8, &flags), (9, &dest)]),
            slots,
        )?;
        let halo_pack =
            entry("halo", "pack", with(&[(0, &halo_params), (9, &dest), (10, &rank), (11, &records)]), slots)?;
        let halo_unpack =
            entry("halo", "unpack", with(&[(0, &halo_params), (11, &records), (12, b.counters)]), capacity)?;
        let halo_renumber = Dispatch::entry(ctx, "halo", "renumber", &[(0, &halo_params), (6, b.id)], slots, &[])?;
        let trim = Dispatch::entry(
            ctx,
            "trim",
            "main",
            &[(0, &trim_params), (1, b.kind), (2, start), (3, b.counters)],
            slots,
            &[],
        )?;
        let trim_starts =
            Dispatch::entry(ctx, "trim", "starts", &[(0, &trim_params), (2, start)], cells - own_cells, &[])?;
        let size = geometry.slabs.ranks();
        Ok(GpuDomain {
            geometry,
            slots,
            capacity,
            own_cells,
            records,
            rank,
            header,
            staging,
            migrate_params,
            halo_params,
            scan,
            migrate_mark,
            migrate_pack,
            migrate_free,
            migrate_unpack,
            halo_mark,
            halo_pack,
            halo_unpack,
            halo_renumber,
            trim,
            trim_starts,
            arrivals: (0, 0),
            ghosts: 0,
            sent: Traffic::default(),
            order: Vec::new(),
            send: Vec::new(),
            send_counts: vec![0; size],
            recv: Vec::new(),
            recv_counts: vec![0; size],
            _buffers: vec![grid_buffer, flags, dest, starts, trim_params, placeholder],
        })
    }

    /// This rank's own cells: the first of its window's (the snapshot's cell starts).
    pub fn own_cells(&self) -> u32 {
        self.own_cells
    }

    /// Bytes of the buffers these stages allocated.
    pub fn bytes(&self) -> u64 {
        let own = [&self.records, &self.rank, &self.header, &self.staging, &self.migrate_params, &self.halo_params];
        self._buffers.iter().chain(own).map(wgpu::Buffer::size).sum::<u64>() + self.scan.bytes()
    }

    /// Records the pack of `which` (mark, scan, pack) and the copy of its total, the counters and its
    /// records into the read-back.
    pub fn record_pack(&self, which: Exchange, counters: &wgpu::Buffer, e: &mut wgpu::CommandEncoder) {
        let (mark, pack) = match which {
            Exchange::Migrate => (&self.migrate_mark, &self.migrate_pack),
            Exchange::Halo => (&self.halo_mark, &self.halo_pack),
        };
        mark.record_pass(e, "domain: mark");
        self.scan.record(e);
        pack.record_pass(e, "domain: pack");
        e.copy_buffer_to_buffer(&self.rank, self.slots as u64 * 4, &self.header, 0, 4);
        e.copy_buffer_to_buffer(counters, 0, &self.header, COUNTERS_AT, 4 * crate::step::layout::counter::COUNT as u64);
    }

    /// The pack's header, once its submission is done: how many records it holds and the counters.
    pub fn read_pack(&self, ctx: &GpuContext) -> Result<Packed> {
        let mut counters = [0; crate::step::layout::counter::COUNT];
        let total = ctx.map_read_with(&self.header, RECORDS_AT, |bytes| {
            let words: &[u32] = bytemuck::cast_slice(bytes);
            counters.copy_from_slice(&words[COUNTERS_AT as usize / 4..][..crate::step::layout::counter::COUNT]);
            words[0]
        })?;
        ensure!(
            total <= self.capacity,
            "rank {}: {total} particle records to send in one step, more than the {} the exchange buffer holds (a slab's faces crossed by far more particles than a step moves; run on fewer ranks)",
            self.geometry.rank,
            self.capacity
        );
        Ok(Packed { total, counters })
    }

    /// Reads the pack's `total` records back (exactly those) and hands them, mapped, to `take`.
    fn with_records(&mut self, ctx: &GpuContext, total: u32, take: impl FnOnce(&mut Self, &[u32])) -> Result<()> {
        let bytes = total as u64 * 4 * RECORD_WORDS as u64;
        if bytes == 0 {
            take(self, &[]);
            return Ok(());
        }
        let mut e = ctx.device.create_command_encoder(&Default::default());
        e.copy_buffer_to_buffer(&self.records, 0, &self.staging, 0, bytes);
        ctx.queue.submit([e.finish()]);
        // A handle of its own, so that `take` may change the rest of `self` while the buffer is mapped.
        let staging = self.staging.clone();
        ctx.map_read_with(&staging, bytes, |b| take(self, bytemuck::cast_slice(b)))
    }

    /// Sends the pack's migrating particles to their ranks (records in slot order, grouped by rank in
    /// that order) and receives this rank's arrivals; returns how many arrived from lower ranks and in all.
    pub fn exchange_migrants(&mut self, ctx: &GpuContext, packed: &Packed, ranks: &Ranks) -> Result<(u32, u32)> {
        let size = self.geometry.slabs.ranks();
        self.send.clear();
        self.send_counts.clear();
        self.send_counts.resize(size, 0);
        self.with_records(ctx, packed.total, |d, records| {
            d.order.clear();
            d.order.extend(records.chunks(RECORD_WORDS).enumerate().map(|(k, r)| (r[DEST_WORD], k)));
            d.order.sort_unstable();
            for &(to, k) in &d.order {
                push_record(&mut d.send, &records[k * RECORD_WORDS..(k + 1) * RECORD_WORDS]);
                d.send_counts[to as usize] += RECORD_F64;
            }
        })?;
        self.sent.migrated += (self.send.len() / RECORD_F64) as u64;
        self.sent.steps += 1;
        ranks.exchange_into(&self.send, &self.send_counts, &mut self.recv, &mut self.recv_counts);
        let below = self.recv_counts[..self.geometry.rank].iter().sum::<usize>() / RECORD_F64;
        Ok((below as u32, (self.recv.len() / RECORD_F64) as u32))
    }

    /// Sends the pack's halo copies to the neighbours that need them (records in one rank's order;
    /// the first neighbour's, then the second's) and receives theirs; returns how many arrived.
    pub fn exchange_halo(&mut self, ctx: &GpuContext, packed: &Packed, ranks: &Ranks) -> Result<u32> {
        let size = self.geometry.slabs.ranks();
        self.send.clear();
        self.send_counts.clear();
        self.send_counts.resize(size, 0);
        self.with_records(ctx, packed.total, |d, records| {
            let (near, count) = d.geometry.neighbours();
            for (k, &r) in near[..count].iter().enumerate() {
                let at = d.send.len();
                for record in records.chunks(RECORD_WORDS).filter(|x| x[DEST_WORD] & (1 << k) != 0) {
                    push_record(&mut d.send, record);
                }
                d.send_counts[r] = d.send.len() - at;
            }
        })?;
        self.sent.halo += (self.send.len() / RECORD_F64) as u64;
        ranks.exchange_into(&self.send, &self.send_counts, &mut self.recv, &mut self.recv_counts);
        Ok((self.recv.len() / RECORD_F64) as u32)
    }

    /// Puts the received records in the device's record buffer.
    fn upload_received(&self, ctx: &GpuContext) -> Result<()> {
        let n = (self.recv.len() / RECORD_F64) as u32;
        ensure!(
            n <= self.capacity,
            "rank {}: {n} particle records received in one step, more than the {} the exchange buffer holds; run on fewer ranks",
            self.geometry.rank,
            self.capacity
        );
        if n > 0 {
            ctx.queue.write_buffer(&self.records, 0, bytemuck::cast_slice(&self.recv));
        }
        Ok(())
    }

    /// After the migrants' exchange: frees the leavers' slots and puts the `arrived` particles in
    /// the slots from `live` (this rank's particles after its last sort), those from lower ranks
    /// (`below`) first.
    pub fn record_arrivals(
        &mut self,
        ctx: &GpuContext,
        live: u32,
        (below, arrived): (u32, u32),
        e: &mut wgpu::CommandEncoder,
    ) -> Result<()> {
        ensure!(
            live + arrived <= self.slots,
            "rank {}: {} particles after the migration, more than its {} slots; run on fewer ranks",
            self.geometry.rank,
            live + arrived,
            self.slots
        );
        self.upload_received(ctx)?;
        let (faces, ranks) = ((self.geometry.first() as u32, self.geometry.end() as u32), self.geometry.slabs.ranks());
        let u = MigrateUniform {
            counts: UVec4::new(self.slots, faces.0, faces.1, ranks as u32),
            arrivals: UVec4::new(live, arrived, self.capacity, 0),
        };
        ctx.write_uniform(&self.migrate_params, &u);
        self.arrivals = (live, live + below);
        self.migrate_free.record_pass(e, "migrate: free");
        self.migrate_unpack.record_pass(e, "migrate: unpack");
        Ok(())
    }

    /// The halo pack's parameters for this step: the arrivals' slots, which it packs first.
    pub fn prepare_halo(&self, ctx: &GpuContext, received: u32) {
        self.write_halo_params(ctx, received, UVec4::ZERO);
    }

    fn write_halo_params(&self, ctx: &GpuContext, received: u32, numbering: UVec4) {
        let (near, count) = self.geometry.neighbours();
        let window = |k: usize| if k < count { self.geometry.window(near[k]) } else { (0, 0) };
        let ((w0, w1), (w2, w3)) = (window(0), window(1));
        let u = HaloUniform {
            counts: UVec4::new(self.slots, self.geometry.first() as u32, self.geometry.end() as u32, count as u32),
            windows: IVec4::new(w0 as i32, w1 as i32, w2 as i32, w3 as i32),
            order: UVec4::new(self.arrivals.0, self.arrivals.1, self.capacity, received),
            numbering,
        };
        ctx.write_uniform(&self.halo_params, &u);
    }

    /// After the halo's exchange: the copies into the last slots, and this rank's new particles of
    /// the step (`taken` of them, in the slots from `first`) numbered after the lower ranks' (`offset`).
    pub fn record_copies(
        &mut self,
        ctx: &GpuContext,
        received: u32,
        (first, taken, offset): (u32, u32, u32),
        e: &mut wgpu::CommandEncoder,
    ) -> Result<()> {
        self.upload_received(ctx)?;
        let renumber = taken > 0 && offset > 0;
        self.write_halo_params(ctx, received, if renumber { UVec4::new(first, taken, offset, 0) } else { UVec4::ZERO });
        self.ghosts = received;
        self.halo_unpack.record_pass(e, "halo: unpack");
        if renumber {
            self.halo_renumber.record_pass(e, "halo: renumber");
        }
        Ok(())
    }

    /// Stage `trim`: the copies dropped, this rank's particles the live ones.
    pub fn record_trim(&mut self, e: &mut wgpu::CommandEncoder) {
        self.trim.record_pass(e, "trim");
        self.trim_starts.record_pass(e, "trim: starts");
        self.ghosts = 0;
        self.arrivals = (0, 0);
    }
}

fn push_record(out: &mut Vec<f64>, record: &[u32]) {
    out.extend(record.chunks(2).map(|w| f64::from_bits(w[0] as u64 | (w[1] as u64) << 32)));
}
