//! GPU stages against their CPU twins on the same input (issue 3, in progress): binning and scan
//! must agree exactly. Runs on any adapter, lavapipe in CI; where there is none, each test says that
//! it did not run.

use plumesph::cpu::bin::bin;
use plumesph::cpu::grid::Grid;
use plumesph::cpu::scan::scan;
use plumesph::gpu::GpuContext;
use plumesph::gpu::bin::GpuBin;
use plumesph::gpu::compare::field_differences;
use plumesph::gpu::grid::GridUniform;
use plumesph::gpu::scan::GpuScan;
use std::sync::OnceLock;

/// One device for all tests (opening one costs up to a second on lavapipe).
fn gpu() -> Option<&'static GpuContext> {
    static GPU: OnceLock<Option<GpuContext>> = OnceLock::new();
    GPU.get_or_init(|| match GpuContext::new(None) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) => {
            eprintln!("GPU TEST DID NOT RUN: {e:#}");
            None
        }
    })
    .as_ref()
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn gpu_scan(g: &GpuContext, counts: &[u32]) -> Vec<u32> {
    let n = counts.len() as u32;
    let count = g.storage_buffer("counts", n as u64 * 4);
    let start = g.storage_buffer("start", (n as u64 + 1) * 4);
    g.queue.write_buffer(&count, 0, bytemuck::cast_slice(counts));
    let scan = GpuScan::new(g, &count, &start, n).unwrap();
    let mut encoder = g.device.create_command_encoder(&Default::default());
    scan.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    bytemuck::cast_slice(&g.read_back(&start, (n as u64 + 1) * 4).unwrap()).to_vec()
}

#[test]
fn scan_matches_cpu_at_every_level_count() {
    let Some(g) = gpu() else { return };
    let mut rng = Rng(0x9E3779B97F4A7C15);
    // 1 level, 2 levels (> 256), 3 levels (> 65536) and sizes that are not multiples of 256.
    for n in [1usize, 255, 256, 257, 70_001, 300_000] {
        let counts: Vec<u32> = (0..n).map(|_| (rng.next() % 9) as u32).collect();
        let mut expected = vec![0; n + 1];
        scan(&counts, &mut expected);
        assert_eq!(gpu_scan(g, &counts), expected, "scan of {n} elements");
    }
}

#[test]
fn scan_with_more_than_65535_workgroups() {
    let Some(g) = gpu() else { return };
    // 65536 blocks of 256 need a 2-D dispatch and three scan levels.
    let n = 65_536 * 256 + 1000;
    if (n as u64 + 1) * 4 > g.limits.max_storage_buffer_binding_size as u64 {
        eprintln!("GPU TEST DID NOT RUN: {} cannot bind {} MiB", g.info.name, n * 4 >> 20);
        return;
    }
    let counts: Vec<u32> = (0..n as u32).map(|i| i % 5).collect();
    let mut expected = vec![0; n + 1];
    scan(&counts, &mut expected);
    assert!(gpu_scan(g, &counts) == expected, "scan of {n} elements differs");
}

fn check_bin<const D: usize>(g: &GpuContext, n: usize, periodic: [bool; D]) {
    let mut rng = Rng(12345 + n as u64);
    // Positions over a box and a little outside it (clamped on non-periodic axes).
    let lo = [0.0; D];
    let hi: Vec<f64> = (0..D).map(|k| 1.0 + 0.5 * k as f64).collect();
    let grid = Grid::<f32, D>::new(&lo, &hi, &periodic, 0.013);
    let pos: Vec<[f32; D]> =
        (0..n).map(|_| std::array::from_fn(|k| (rng.unit() * 1.1 - 0.05) * hi[k] as f32)).collect();
    let mut cell = vec![0; n];
    let mut count = vec![0; grid.cell_count()];
    bin(&grid, &pos, &mut cell, &mut count);

    let pos4: Vec<[f32; 4]> = pos.iter().map(|p| std::array::from_fn(|k| if k < D { p[k] } else { 0.0 })).collect();
    let pos_buf = g.storage_buffer("pos", n as u64 * 16);
    g.queue.write_buffer(&pos_buf, 0, bytemuck::cast_slice(&pos4));
    let cell_buf = g.storage_buffer("cell", n as u64 * 4);
    let cells = grid.cell_count();
    // One more count for the free slots' sentinel cell (none here: every slot holds a fluid particle).
    let count_buf = g.storage_buffer("count", (cells as u64 + 1) * 4);
    let kind_buf = g.storage_buffer("kind", n as u64 * 4);
    let stage =
        GpuBin::new(g, GridUniform::new(&grid, n as u32, 0), &pos_buf, &kind_buf, &cell_buf, &count_buf).unwrap();
    let mut encoder = g.device.create_command_encoder(&Default::default());
    stage.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    let gpu_cell: Vec<u32> = bytemuck::cast_slice(&g.read_back(&cell_buf, n as u64 * 4).unwrap()).to_vec();
    let gpu_count: Vec<u32> = bytemuck::cast_slice(&g.read_back(&count_buf, cells as u64 * 4 + 4).unwrap()).to_vec();
    assert!(gpu_cell == cell, "{D}-D bin of {n}: cell indices differ");
    assert!(gpu_count[..cells] == count[..], "{D}-D bin of {n}: counts differ");
    assert_eq!(gpu_count[cells], 0, "no free slots");

    // Free slots (kind 3) go to the sentinel cell, whatever their position; the others stay.
    let kinds: Vec<u32> = (0..n).map(|i| if i % 7 == 3 { plumesph::step::FREE_SLOT as u32 } else { 0 }).collect();
    g.queue.write_buffer(&kind_buf, 0, bytemuck::cast_slice(&kinds));
    let mut encoder = g.device.create_command_encoder(&Default::default());
    stage.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    let gpu_cell: Vec<u32> = bytemuck::cast_slice(&g.read_back(&cell_buf, n as u64 * 4).unwrap()).to_vec();
    let gpu_count: Vec<u32> = bytemuck::cast_slice(&g.read_back(&count_buf, cells as u64 * 4 + 4).unwrap()).to_vec();
    for i in 0..n {
        let expected = if kinds[i] == 0 { cell[i] } else { cells as u32 };
        assert_eq!(gpu_cell[i], expected, "{D}-D bin with free slots: particle {i}");
    }
    assert_eq!(gpu_count[cells] as usize, kinds.iter().filter(|&&k| k != 0).count(), "sentinel count");
}

#[test]
fn bin_matches_cpu_2d_and_3d() {
    let Some(g) = gpu() else { return };
    check_bin::<2>(g, 10_000, [true, false]);
    check_bin::<3>(g, 50_000, [true, true, false]);
}

#[test]
fn bin_with_more_than_65535_workgroups() {
    let Some(g) = gpu() else { return };
    // 65536 workgroups of 64 particles need a 2-D dispatch.
    check_bin::<2>(g, 65_536 * 64 + 77, [true, false]);
}

#[test]
fn bin_scan_scatter_sort_like_the_cpu() {
    let Some(g) = gpu() else { return };
    use plumesph::cpu::scatter::scatter_order;
    use plumesph::gpu::scatter::GpuScatter;
    let n = 100_000usize;
    let mut rng = Rng(777);
    let grid = Grid::<f32, 2>::new(&[0.0, 0.0], &[1.0, 1.0], &[true, true], 0.02);
    let cells = grid.cell_count();
    let pos: Vec<[f32; 2]> = (0..n).map(|_| [rng.unit(), rng.unit()]).collect();
    let (mut cell, mut count, mut start, mut next, mut order) =
        (vec![0; n], vec![0; cells], vec![0; cells + 1], vec![0; cells], vec![0; n]);
    bin(&grid, &pos, &mut cell, &mut count);
    scan(&count, &mut start);
    scatter_order(&cell, &start, &mut next, &mut order);

    let pos4: Vec<[f32; 4]> = pos.iter().map(|p| [p[0], p[1], 0.0, 0.0]).collect();
    let pos_buf = g.storage_buffer("pos", n as u64 * 16);
    g.queue.write_buffer(&pos_buf, 0, bytemuck::cast_slice(&pos4));
    let cell_buf = g.storage_buffer("cell", n as u64 * 4);
    let count_buf = g.storage_buffer("count", (cells as u64 + 1) * 4);
    let kind_buf = g.storage_buffer("kind", n as u64 * 4);
    let start_buf = g.storage_buffer("start", (cells as u64 + 1) * 4);
    let order_buf = g.storage_buffer("order", n as u64 * 4);
    let b = GpuBin::new(g, GridUniform::new(&grid, n as u32, 0), &pos_buf, &kind_buf, &cell_buf, &count_buf).unwrap();
    let s = GpuScan::new(g, &count_buf, &start_buf, cells as u32).unwrap();
    let sc = GpuScatter::new(g, n as u32, cells as u32, &cell_buf, &start_buf, &order_buf).unwrap();
    let mut encoder = g.device.create_command_encoder(&Default::default());
    b.record(&mut encoder);
    s.record(&mut encoder);
    sc.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    let gpu_start: Vec<u32> = bytemuck::cast_slice(&g.read_back(&start_buf, (cells as u64 + 1) * 4).unwrap()).to_vec();
    let gpu_order: Vec<u32> = bytemuck::cast_slice(&g.read_back(&order_buf, n as u64 * 4).unwrap()).to_vec();
    assert_eq!(gpu_start, start, "cell starts differ");
    // The atomics fill a cell in the device's order; `order_cells` makes it the CPU's stable one.
    let first_difference = (0..n).find(|&s| gpu_order[s] != order[s]);
    assert_eq!(first_difference, None, "the sort orders differ (from this slot on)");
}

#[test]
fn gather_matches_cpu() {
    let Some(g) = gpu() else { return };
    use plumesph::cpu::gather::gather_one;
    use plumesph::gpu::gather::GpuGather;
    let n = 70_001usize;
    let mut rng = Rng(4242);
    let src: Vec<[f32; 4]> = (0..n).map(|_| [rng.unit(), rng.unit(), rng.unit(), rng.unit()]).collect();
    // A random permutation (Fisher-Yates).
    let mut order: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        order.swap(i, (rng.next() % (i as u64 + 1)) as usize);
    }
    let mut expected = vec![[0.0f32; 4]; n];
    gather_one(&src, &order, &mut expected);
    let src_buf = g.storage_buffer("src", n as u64 * 16);
    let dst_buf = g.storage_buffer("dst", n as u64 * 16);
    let order_buf = g.storage_buffer("order", n as u64 * 4);
    g.queue.write_buffer(&src_buf, 0, bytemuck::cast_slice(&src));
    g.queue.write_buffer(&order_buf, 0, bytemuck::cast_slice(&order));
    let stage = GpuGather::new(g, n as u32, &order_buf, &src_buf, &dst_buf).unwrap();
    let mut encoder = g.device.create_command_encoder(&Default::default());
    stage.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    let got: Vec<[f32; 4]> = bytemuck::cast_slice(&g.read_back(&dst_buf, n as u64 * 16).unwrap()).to_vec();
    assert!(got == expected, "gathered arrays differ");
}

#[test]
fn kick_predict_drift_match_cpu() {
    let Some(g) = gpu() else { return };
    use plumesph::cpu::inject::Predicted;
    use plumesph::cpu::integrate::{Wrap, drift, kick, predict};
    use plumesph::cpu::{Particles, Rates};
    use plumesph::gpu::integrate::{GpuIntegrate, ParticleBuffers, StepUniform};
    use plumesph::step::{FIXED, FLUID};
    let n = 20_000usize;
    let mut rng = Rng(99);
    let mut s = Particles::<f32, 2>::with_len(n);
    let mut r = Rates::<f32, 2>::with_len(n, false);
    for i in 0..n {
        s.pos[i] = [rng.unit(), rng.unit()];
        s.vel[i] = [rng.unit() * 2.0 - 1.0, rng.unit() * 2.0 - 1.0];
        s.rho[i] = 1.0 + 0.01 * rng.unit();
        s.mass[i] = 1e-4;
        s.kind[i] = if i % 10 == 0 { FIXED } else { FLUID };
        r.acc[i] = if s.kind[i] == FLUID { [rng.unit() * 10.0 - 5.0, rng.unit() * 10.0 - 5.0] } else { [0.0; 2] };
        r.drho[i] = rng.unit() - 0.5;
    }
    let dt = 0.02f32; // large, so that many particles cross the periodic seam
    let wrap = Wrap { periodic: [true, false], lo: [0.0, 0.0], length: [1.0, 1.0] };
    let to4 =
        |a: &[[f32; 2]], w: &[f32]| -> Vec<[f32; 4]> { a.iter().zip(w).map(|(v, w)| [v[0], v[1], 0.0, *w]).collect() };
    let buffer = |label: &str, data: &[u8]| {
        let b = g.storage_buffer(label, data.len() as u64);
        g.queue.write_buffer(&b, 0, data);
        b
    };
    let pos = buffer("pos", bytemuck::cast_slice(&to4(&s.pos, &s.mass)));
    let vel = buffer("vel", bytemuck::cast_slice(&to4(&s.vel, &s.rho)));
    let acc = buffer("acc", bytemuck::cast_slice(&to4(&r.acc, &r.drho)));
    let pred = g.storage_buffer("pred", n as u64 * 16);
    let kinds: Vec<u32> = s.kind.iter().map(|&k| k as u32).collect();
    let kind = buffer("kind", bytemuck::cast_slice(&kinds));
    let base = StepUniform {
        dt: glam::Vec4::ZERO,
        lo: glam::Vec4::ZERO,
        length: glam::Vec4::new(1.0, 1.0, 1.0, 0.0),
        counts: glam::UVec4::new(n as u32, 0b01, 0, 0),
    };
    let stage = GpuIntegrate::new(
        g,
        base,
        &ParticleBuffers { pos: &pos, vel: &vel, acc: &acc, pred: &pred, kind: &kind, scalars: None },
    )
    .unwrap();
    // The step's dt / 2 and dt, as a step copies them in from the control stage's clock.
    g.queue.write_buffer(stage.params(), 0, bytemuck::cast_slice(&[0.5 * dt, dt]));
    let mut encoder = g.device.create_command_encoder(&Default::default());
    stage.record_first_half(&mut encoder);
    g.queue.submit([encoder.finish()]);

    let mut p = Predicted { vel: vec![[0.0f32; 2]; n], rho: vec![0.0f32; n], scalars: Vec::new() };
    kick(&mut s, &r, 0.5 * dt);
    predict(&s, &r, 0.5 * dt, &mut p);
    let (vp, rp) = (p.vel, p.rho);
    drift(&mut s, dt, &wrap);

    let read4 =
        |b: &wgpu::Buffer| -> Vec<[f32; 4]> { bytemuck::cast_slice(&g.read_back(b, n as u64 * 16).unwrap()).to_vec() };
    let (gpos, gvel, gpred) = (read4(&pos), read4(&vel), read4(&pred));
    // One rounding apart at most (the GPU may fuse a multiply-add): 2^-22 of the magnitude.
    let close = |a: f32, b: f32, scale: f32| (a - b).abs() <= 2.5e-7 * scale.max(1.0);
    for i in 0..n {
        for k in 0..2 {
            assert!(close(gvel[i][k], s.vel[i][k], 1.0), "vel[{i}][{k}]: {} vs {}", gvel[i][k], s.vel[i][k]);
            assert!(close(gpred[i][k], vp[i][k], 1.0), "pred[{i}][{k}]");
            assert!(close(gpos[i][k], s.pos[i][k], 1.0), "pos[{i}][{k}]: {} vs {}", gpos[i][k], s.pos[i][k]);
        }
        assert!(close(gvel[i][3], s.rho[i], 1.0) && close(gpred[i][3], rp[i], 1.0), "density of {i}");
        assert_eq!(gpos[i][3], s.mass[i], "mass of {i} changed");
    }
}

/// Runs the GPU eos + rates on a CPU f32 solver's sorted state and compares with the CPU's rates.
fn check_rates<const D: usize>(g: &GpuContext, case: &plumesph::scene::Case) {
    check_rates_of::<D>(g, case, plumesph::init::initial_particles::<f32, D>(case));
}

/// The same on given particles.
fn check_rates_of<const D: usize>(
    g: &GpuContext,
    case: &plumesph::scene::Case,
    particles: plumesph::cpu::Particles<f32, D>,
) {
    use plumesph::cpu::Solver;
    use plumesph::gpu::eos::{EosBuffers, GpuEos};
    use plumesph::gpu::rates::{GpuRates, RatesBuffers};
    let s = Solver::<f32, D>::new(case, particles).unwrap();
    let st = &s.state;
    let n = st.len();
    let grid = Grid::<f32, D>::new(&case.grid_lo(), &case.hi, &case.periodic, 2.0 * case.h);
    let (mut cell, mut count, mut start) = (vec![0; n], vec![0; grid.cell_count()], vec![0; grid.cell_count() + 1]);
    bin(&grid, &st.pos, &mut cell, &mut count);
    scan(&count, &mut start);
    assert!(cell.windows(2).all(|w| w[0] <= w[1]), "the solver's state is sorted by cell");
    let vec4 = |v: &[f32; D], w: f32| -> [f32; 4] {
        std::array::from_fn(|k| {
            if k < D {
                v[k]
            } else if k == 3 {
                w
            } else {
                0.0
            }
        })
    };
    let pos4: Vec<[f32; 4]> = (0..n).map(|i| vec4(&st.pos[i], st.mass[i])).collect();
    let pred4: Vec<[f32; 4]> = (0..n).map(|i| vec4(&st.vel[i], st.rho[i])).collect();
    let kinds: Vec<u32> = st.kind.iter().map(|&k| k as u32).collect();
    let buffer = |label: &str, data: &[u8]| {
        let b = g.storage_buffer(label, data.len() as u64);
        g.queue.write_buffer(&b, 0, data);
        b
    };
    let (start_b, pos_b, pred_b, kind_b) = (
        buffer("start", bytemuck::cast_slice(&start)),
        buffer("pos", bytemuck::cast_slice(&pos4)),
        buffer("pred", bytemuck::cast_slice(&pred4)),
        buffer("kind", bytemuck::cast_slice(&kinds)),
    );
    let p_term = g.storage_buffer("p_term", n as u64 * 4);
    let acc = g.storage_buffer("acc", n as u64 * 16);
    let eos = GpuEos::new(g, case, n as u32, &EosBuffers { pred: &pred_b, p_term: &p_term, pos: &pos_b }).unwrap();
    let b = RatesBuffers {
        diffusion: &eos.diffusion,
        start: &start_b,
        pos: &pos_b,
        pred: &pred_b,
        p_term: &p_term,
        kind: &kind_b,
        acc: &acc,
        shift_grad: None,
        scalars: None,
        correction: None,
    };
    let stage = GpuRates::new(g, case, GridUniform::new(&grid, n as u32, 0), &b).unwrap();
    let mut encoder = g.device.create_command_encoder(&Default::default());
    eos.record(&mut encoder);
    stage.record(&mut encoder);
    g.queue.submit([encoder.finish()]);
    let got: Vec<[f32; 4]> = bytemuck::cast_slice(&g.read_back(&acc, n as u64 * 16).unwrap()).to_vec();
    // At rest under gravity the acceleration is the residual of pressure against gravity: measure its
    // error on the scale of the terms that cancel, |g|, where that is larger.
    let g_norm = case.effects.body_force.as_ref().map_or(0.0, |b| b.iter().map(|x| x * x).sum::<f64>().sqrt()) as f32;
    let max_a = s.rates.acc.iter().flatten().fold(g_norm, |m, x| m.max(x.abs()));
    let max_d = s.rates.drho.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    let (mut worst_a, mut worst_d) = (0.0f32, 0.0f32);
    for i in 0..n {
        for k in 0..D {
            worst_a = worst_a.max((got[i][k] - s.rates.acc[i][k]).abs() / max_a);
        }
        worst_d = worst_d.max((got[i][3] - s.rates.drho[i]).abs() / max_d);
    }
    eprintln!(
        "GPU vs CPU f32 rates, {}: acceleration {worst_a:.2e}, density rate {worst_d:.2e} of the largest",
        case.path.display()
    );
    // The same sums in another order in f32 (about 50-300 terms with cancellation), and powf against
    // powi in the equation of state: 1e-4 of the largest value leaves 5x over the 2e-5 measured.
    assert!(worst_a < 1e-4 && worst_d < 1e-4, "acceleration {worst_a}, density rate {worst_d}");
}

#[test]
fn rates_match_cpu_taylor_green_and_hydrostatic() {
    let Some(g) = gpu() else { return };
    use plumesph::scene::{Case, override_key, remove_key};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text = remove_key(&text, "effects.particle_shifting").unwrap();
    text = override_key(&text, "particles.fill.perturbation", toml::Value::Float(0.2)).unwrap();
    let mut av = toml::Table::new();
    av.insert("alpha".into(), toml::Value::Float(0.1));
    text = override_key(&text, "effects.artificial_viscosity", toml::Value::Table(av)).unwrap();
    check_rates::<2>(g, &Case::from_text(&path, &text).unwrap());
    let hs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
    check_rates::<2>(g, &Case::load(&hs).unwrap());
}

#[test]
fn rates_match_cpu_with_density_diffusion() {
    let Some(g) = gpu() else { return };
    use plumesph::scene::{Case, override_key};
    let dd = |text: &str, hydrostatic: bool| {
        let mut t = toml::Table::new();
        t.insert("delta".into(), toml::Value::Float(0.5));
        t.insert("hydrostatic".into(), toml::Value::Boolean(hydrostatic));
        override_key(text, "effects.density_diffusion", toml::Value::Table(t)).unwrap()
    };
    // Noisy densities (0.5 %), so that the diffusion is a large part of the density rate.
    let noisy = |case: &Case, seed: u64| {
        let mut p = plumesph::init::initial_particles::<f32, 2>(case);
        let mut rng = Rng(seed);
        for i in 0..p.len() {
            if p.kind[i] == plumesph::step::FLUID {
                p.rho[i] *= 1.0 + 0.01 * (rng.unit() - 0.5);
            }
        }
        p
    };
    for hydrostatic in [true, false] {
        let hs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml");
        let text = dd(&std::fs::read_to_string(&hs).unwrap(), hydrostatic);
        let text = override_key(&text, "particles.fill.perturbation", toml::Value::Float(0.2)).unwrap();
        let case = Case::from_text(&hs, &text).unwrap();
        check_rates_of::<2>(g, &case, noisy(&case, 5));
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml");
    let text = plumesph::scene::remove_key(&std::fs::read_to_string(&path).unwrap(), "effects.particle_shifting");
    let case = Case::from_text(&path, &dd(&text.unwrap(), true)).unwrap();
    check_rates_of::<2>(g, &case, noisy(&case, 6));
}

#[test]
fn control_reduction_matches_cpu() {
    let Some(g) = gpu() else { return };
    use plumesph::gpu::control::{ControlBuffers, GpuControl, TimeStepRule};
    use plumesph::scene::{DtLimit, DtRule};
    let n = 300_001usize; // several partial blocks, not a multiple of 256
    let mut rng = Rng(31337);
    let rho0 = 1000.0f32;
    let vec =
        |rng: &mut Rng, s: f32, w: f32| [s * (rng.unit() - 0.5), s * (rng.unit() - 0.5), s * (rng.unit() - 0.5), w];
    let mut pos: Vec<[f32; 4]> = (0..n).map(|_| vec(&mut rng, 1.0, 1e-3)).collect();
    // Two fluid particles outside the guard box: the guard reports the lower index.
    pos[8][2] = -0.75;
    pos[99_999][0] = 0.6;
    let mut vel: Vec<[f32; 4]> = (0..n)
        .map(|_| {
            let rho = rho0 * (1.0 + 0.02 * (rng.unit() - 0.5));
            vec(&mut rng, 2.0, rho)
        })
        .collect();
    let acc: Vec<[f32; 4]> = (0..n).map(|_| vec(&mut rng, 50.0, 0.0)).collect();
    let kind: Vec<u32> = (0..n).map(|i| (i % 7 == 0) as u32).collect();
    // The base's top layer: fixed particles from z = 0.3 up, 0.5 +- 0.25 denser than a linear ambient.
    let base = plumesph::gpu::control::BaseLayer { bottom: 0.3, vertical: 2, ambient: [0.1, 0.5, 1.0] };
    let ambient = |z: f64| rho0 as f64 * (1.0 + 0.1 * (0.5 - z));
    let in_layer = |i: usize, pos: &[[f32; 4]]| kind[i] == 1 && pos[i][2] >= 0.3;
    for i in 0..n {
        if in_layer(i, &pos) {
            vel[i][3] = (ambient(pos[i][2] as f64) + 0.5 + 0.5 * (rng.unit() as f64 - 0.5)) as f32;
        }
    }
    let ids: Vec<u32> = (0..n as u32).map(|i| 1000 + 3 * i).collect();
    // Tait (gamma = 7) with c0 = 20 and h = 0.01: the acoustic limit, 1.1e-4, is the shortest.
    let tait = DtRule {
        cfl_h: 0.0025,
        c0: 20.0,
        rho0: rho0 as f64,
        sound_exponent: 3.0,
        h: 0.01,
        viscous: f64::INFINITY,
        density_diffusion: f64::INFINITY,
        buoyancy: 0.01,
        sponge: f64::INFINITY,
    };
    let run_with = |vel: &[[f32; 4]], rule: &TimeStepRule| {
        let buffer = |label: &str, data: &[u8]| {
            let b = g.storage_buffer(label, data.len() as u64);
            g.queue.write_buffer(&b, 0, data);
            b
        };
        let (p, v, a, k) = (
            buffer("pos", bytemuck::cast_slice(&pos)),
            buffer("vel", bytemuck::cast_slice(vel)),
            buffer("acc", bytemuck::cast_slice(&acc)),
            buffer("kind", bytemuck::cast_slice(&kind)),
        );
        let id = buffer("id", bytemuck::cast_slice(&ids));
        let counters = buffer("counters", &[0; 4 * plumesph::step::layout::counter::COUNT]);
        // Positions lie in [-0.5, 0.5)^3; the guard box holds them, bar particles 8 and 99,999.
        let guard = (vec![-0.5, -0.5, -0.5], vec![0.5, 0.5, 0.5]);
        let stage = GpuControl::new(
            g,
            n as u32,
            &guard,
            Some(&base),
            rule,
            &ControlBuffers { pos: &p, vel: &v, acc: &a, kind: &k, id: &id, counters: &counters },
        )
        .unwrap();
        let mut encoder = g.device.create_command_encoder(&Default::default());
        // The read-back's last slot, so that the ring's slots are not all slot 0.
        let ring = plumesph::gpu::control::RING - 1;
        stage.record(&mut encoder, ring);
        let submission = g.queue.submit([encoder.finish()]);
        stage.read(g, ring, submission, stage.request(ring)).unwrap()
    };
    let run = |vel: &[[f32; 4]]| run_with(vel, &TimeStepRule { rule: tait, fixed: None });
    let got = run(&vel);
    let outside = got.outside.expect("fluid outside the guard box");
    assert_eq!(outside.slot, 8, "the lowest index of fluid outside the guard box");
    assert_eq!(
        (outside.id, outside.position, outside.density),
        (ids[8], [pos[8][0], pos[8][1], pos[8][2]], vel[8][3]),
        "the particle the guard names, as the step left it"
    );
    let dot3 = |v: &[f32; 4]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let fluid = |i: &usize| kind[*i] == 0;
    let max = |it: &mut dyn Iterator<Item = f32>| it.fold(0.0f32, f32::max);
    assert_eq!(got.max_speed_sq, max(&mut (0..n).filter(fluid).map(|i| dot3(&vel[i]))));
    assert_eq!(got.max_accel_sq, max(&mut (0..n).filter(fluid).map(|i| dot3(&acc[i]))));
    assert_eq!(got.max_density, max(&mut (0..n).map(|i| vel[i][3])));
    let deviation = |i: usize| (vel[i][3] * (1.0 / rho0) - 1.0).abs();
    let dev = max(&mut (0..n).filter(fluid).map(deviation));
    assert!((got.max_density_deviation - dev).abs() <= 1e-7, "{} vs {dev}", got.max_density_deviation);
    let farthest = got.deviation.expect("the fluid particle farthest from rho0");
    assert_eq!(deviation(farthest.slot as usize), got.max_density_deviation, "the farthest particle's own deviation");
    assert_eq!(
        farthest.slot as usize,
        (0..n).filter(fluid).find(|&i| deviation(i) == got.max_density_deviation).unwrap()
    );
    assert_eq!((farthest.id, farthest.density), (ids[farthest.slot as usize], vel[farthest.slot as usize][3]));
    // The next time step, chosen on the device: the host's rule on the same maxima, within f32's
    // rounding of a few operations (pow, a division, a square root: 1e-6), and the same limit. The
    // rule's four cases: the acoustic limit, the acceleration's, a flow-independent one, a fixed step.
    let host = |rule: &DtRule, c: &plumesph::gpu::control::ControlResult| {
        rule.dt((c.max_speed_sq as f64).sqrt(), (c.max_accel_sq as f64).sqrt(), c.max_density as f64)
    };
    let force = DtRule { cfl_h: 1.0, ..tait };
    let viscous = DtRule { viscous: 5e-5, ..tait };
    for (rule, limit) in [(tait, DtLimit::Acoustic), (force, DtLimit::Force), (viscous, DtLimit::Viscous)] {
        let got = run_with(&vel, &TimeStepRule { rule, fixed: None });
        let (dt, which) = host(&rule, &got);
        assert_eq!((got.next.limit, which), (limit, limit), "{rule:?}");
        assert!(
            (got.next.dt as f64 - dt).abs() <= 1e-6 * dt,
            "{rule:?}: dt {} on the device, {dt} on the host",
            got.next.dt
        );
        assert_eq!(got.next.max_speed, got.max_speed_sq.sqrt(), "the speed the next step's shifting uses");
    }
    let fixed = run_with(&vel, &TimeStepRule { rule: tait, fixed: Some(3e-5) });
    assert_eq!((fixed.next.dt, fixed.next.limit), (3e-5f32, DtLimit::Fixed));
    assert_eq!(got.non_finite, None);
    // The layer's mean excess, summed in f32 on the GPU: each term carries at most 2 ulp of rho0
    // (1.2e-4: the density and the ambient's value), and the mean of the terms no more; the tree sum
    // of about 8,600 terms of size 10 adds at most a few 1e-6 to the mean: 1.5e-4 in all.
    let layer: Vec<usize> = (0..n).filter(|&i| in_layer(i, &pos)).collect();
    let want = layer.iter().map(|&i| vel[i][3] as f64 - ambient(pos[i][2] as f64)).sum::<f64>() / layer.len() as f64;
    let excess = f32::from_bits(got.counters[plumesph::step::layout::counter::BASE_EXCESS]) as f64;
    assert!(layer.len() > 5000 && (excess - want).abs() <= 1.5e-4, "base excess {excess} vs {want}");
    vel[123_457][1] = f32::NAN;
    vel[200_000][3] = f32::INFINITY;
    let bad = run(&vel).non_finite.expect("a non-finite particle");
    assert_eq!((bad.slot, bad.id), (123_457, ids[123_457]), "the lowest non-finite particle");
}

/// The accelerations' bound, of the largest acceleration or |g|: the pressure terms of a column under
/// gravity are about g H/h, 60 |g| in the quick plumes, and cancel to the residual; at the periodic seam,
/// where a pair's separation is taken across the wrap and loses the bits of the box length, their f32
/// round-off depends on how the shader variant is compiled: 2.0e-4 of |g| at the start of the quick
/// plume and 3.4e-4 a step later in the stratified one with density diffusion, 2.0e-5 on the same
/// state with the artificial viscosity's (zero, at rest) term compiled in (session 22). A wrong term
/// differs by a percent or more.
const ACCELERATION_BOUND: f64 = 6e-4;

/// The density rates' bound in the stage walk, of the largest density rate: density diffusion acts on
/// rho - rho_H, about 1e-4 of rho in the quick plumes, so in f32 it carries a relative error of about
/// 6e-8 / 1e-4 = 6e-4 on either backend (each rounds rho_H and the difference its own way): measured
/// 4.7e-4 in the stratified plume a step after the start, 1.6e-4 in the plume (session 22).
const DENSITY_RATE_BOUND: f64 = 1e-3;

/// Walks `steps` steps of a scene stage by stage on both backends from the same state (the CPU's
/// f32 solver after `warm_up` steps, uploaded) and compares every field after every stage, so that a
/// stage whose twin disagrees is named, not found later as a drifting run.
fn walk_stages<const D: usize>(g: &GpuContext, case: &plumesph::scene::Case, warm_up: usize, steps: usize) {
    use plumesph::step::{Plan, Stage};
    let mut cpu: plumesph::cpu::Solver<f32, D> =
        plumesph::cpu::Solver::new(case, plumesph::init::initial_particles(case)).unwrap();
    for _ in 0..warm_up {
        let dt = cpu.dt;
        cpu.advance(dt).unwrap();
    }
    let mut gpu = plumesph::gpu::solver::GpuSolver::<D>::from_cpu(g, &cpu).unwrap();
    let name = case.path.display().to_string();
    let plan = Plan::of(case);
    // f32 round-off in sums of ~20-80 neighbour terms taken in another order (docs/performance.md:
    // 1.5e-5 of the largest rate on identical input), compounded over the stages of a few steps.
    let bound = 2e-4;
    let mut worst = (0.0f64, String::new());
    for step in 0..steps {
        let dt = cpu.dt;
        for &stage in plan.stages() {
            cpu.run_stage(stage, dt).unwrap_or_else(|b| panic!("{name}: CPU {stage:?}: {b}"));
            gpu.run_stage(stage, dt).unwrap().unwrap_or_else(|b| panic!("{name}: GPU {stage:?}: {b}"));
            if stage == Stage::Control {
                // The next step's length on both: the CPU's, as `compare` does.
                assert!((gpu.dt - cpu.dt).abs() <= 1e-4 * cpu.dt, "{name}: dt {} against {}", gpu.dt, cpu.dt);
                continue;
            }
            let (fields, mismatched) = field_differences(case, &gpu.snapshot().unwrap(), &cpu.snapshot(), &[]);
            assert_eq!(mismatched, 0, "{name}, step {step}, after {}: particles differ", stage.name());
            for (field, d) in &fields {
                let bound = match field.as_str() {
                    "acceleration" => ACCELERATION_BOUND,
                    "density_rate" if case.effects.density_diffusion.is_some() => DENSITY_RATE_BOUND,
                    _ => bound,
                };
                assert!(*d <= bound, "{name}, step {step}, after {}: {field} differs by {d:.2e}", stage.name());
                if *d > worst.0 {
                    worst = (*d, format!("{field} after {}", stage.name()));
                }
            }
        }
    }
    eprintln!("{name}: largest GPU-CPU difference over the stages {:.2e} ({}), bound {bound:.0e}", worst.0, worst.1);
}

#[test]
fn every_stage_of_a_step_matches_its_cpu_twin() {
    let Some(g) = gpu() else { return };
    // Between them: inject, outlet transfer, remove (outlet and open top), outlet, buoyancy with and
    // without stratification, sponge, shift, and the stages every scene runs.
    let plume = crate::common::load("plume_2d_quick.toml");
    walk_stages::<2>(g, &plume, 150, 2);
    let stratified = crate::common::load("stratified_plume_2d_quick.toml");
    walk_stages::<2>(g, &stratified, 150, 2);
    let vortex = crate::common::load("taylor_green_2d.toml");
    walk_stages::<2>(g, &vortex, 20, 2);
}

#[test]
fn the_kernel_gradient_correction_matches_its_cpu_twin_in_2d_and_3d() {
    let Some(g) = gpu() else { return };
    // The correction stage's 2 x 2 and 3 x 3 inverses and the rates pass's corrected pressure (and
    // continuity) terms, on a disordered vortex and on a coarse round jet (its base, inflow and outlet
    // keep the identity).
    // The vortex with the normalised diffusion operator as well (`laplacian = true`).
    let mut all = toml::Table::new();
    all.insert("laplacian".into(), toml::Value::Boolean(true));
    let on = ("effects.gradient_correction", toml::Value::Table(all));
    let vortex =
        crate::common::variant("taylor_green_2d.toml", &[("particles.fill.perturbation", toml::Value::Float(0.2)), on]);
    assert!(vortex.effects.gradient_correction.is_some_and(|g| g.continuity && g.laplacian));
    walk_stages::<2>(g, &vortex, 5, 2);
    // The round jet with the pressure term's correction alone (`continuity = false`).
    let mut alone = toml::Table::new();
    alone.insert("continuity".into(), toml::Value::Boolean(false));
    let jet = crate::common::variant(
        "jet_3d_quick.toml",
        &[
            ("particles.spacing", toml::Value::Float(0.04)),
            ("source.width", toml::Value::Float(0.16)),
            ("effects.gradient_correction", toml::Value::Table(alone)),
        ],
    );
    assert!(
        jet.effects.gradient_correction.is_some()
            && plumesph::step::Plan::of(&jet).contains(plumesph::step::Stage::Correction)
    );
    walk_stages::<3>(g, &jet, 20, 2);
}

#[test]
fn the_potential_core_s_capped_eddy_viscosity_matches_its_cpu_twin() {
    let Some(g) = gpu() else { return };
    // The round jet's nu_T grows over a core a third of the column tall and is constant above it.
    // Random velocities everywhere make the viscous term a large part of every particle's
    // acceleration, so that the pairs below, across and above the cap's height are all compared
    // (without the cap the GPU's nu_T would be 2.7 times the CPU's at the top).
    let case = crate::common::variant(
        "jet_3d_quick.toml",
        &[
            ("particles.spacing", toml::Value::Float(0.04)),
            ("source.width", toml::Value::Float(0.16)),
            ("effects.viscosity.profile", toml::Value::String("potential_core".into())),
            ("effects.viscosity.core_length", toml::Value::Float(0.3)),
        ],
    );
    assert!(case.effects.eddy_profile.is_some_and(|p| p.is_potential_core()));
    let mut p = plumesph::init::initial_particles::<f32, 3>(&case);
    let mut rng = Rng(11);
    for i in 0..p.len() {
        if p.kind[i] == plumesph::step::FLUID {
            p.vel[i] = std::array::from_fn(|_| 0.2 * (rng.unit() - 0.5));
        }
    }
    check_rates_of::<3>(g, &case, p);
}

/// The GPU solver built from the scene's initial particles (`GpuSolver::new`: no CPU solver) runs the
/// plan's start on the device, its own sort included. Its state, rates and first time step must be
/// the CPU solver's start, and a few steps on (each with the CPU's dt, as `compare` does) every
/// field must still agree within the stage walk's bound.
fn check_start<const D: usize>(g: &GpuContext, scene: &str, steps: usize) {
    use plumesph::gpu::solver::GpuSolver;
    let case = crate::common::load(scene);
    let mut cpu = plumesph::cpu::Solver::<f32, D>::new(&case, plumesph::init::initial_particles(&case)).unwrap();
    let mut gpu = GpuSolver::<D>::new(g, &case, plumesph::init::initial_particles(&case), case.t_end).unwrap();
    // The stage walk's bound: f32 sums in another order, over a few steps.
    let bound = 2e-4;
    assert_eq!((gpu.time, gpu.step), (0.0, 0), "{scene}");
    assert_eq!(gpu.dt_limit, cpu.dt_limit, "{scene}: the first step's limit");
    let dt_error = (gpu.dt - cpu.dt).abs() / cpu.dt;
    assert!(dt_error < bound, "{scene}: first dt {} on the GPU, {} on the CPU", gpu.dt, cpu.dt);
    for step in 0..=steps {
        if step > 0 {
            let dt = cpu.dt;
            cpu.advance(dt).unwrap();
            gpu.advance(dt).unwrap().unwrap();
        }
        let (cpu_snap, gpu_snap) = (cpu.snapshot(), gpu.snapshot().unwrap());
        // Rates that are sums of large terms cancelling to a small residual are measured on a term's
        // size, since their f32 round-off is a fraction of a term, not of the residual: a
        // divergence-free start's (Taylor-Green) density rates, pair terms of rho0 |u| / h; a column
        // at rest's accelerations, pressure gradients that balance gravity, |g|, and so its velocities,
        // their sum over the steps, |g| t.
        let speed = cpu_snap.field("velocity").unwrap().data.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let gravity = case.effects.body_force.as_ref().map_or(0.0, |g| g.iter().map(|x| x * x).sum::<f64>().sqrt());
        let velocity_floor = gravity * cpu_snap.time;
        let floors = [
            ("density_rate", case.rho0 * speed.max(velocity_floor) / case.h),
            ("acceleration", gravity),
            ("velocity", velocity_floor),
        ];
        let (fields, mismatched) = field_differences(&case, &gpu_snap, &cpu_snap, &floors);
        assert_eq!(mismatched, 0, "{scene}, step {step}: particles on one side only or of another kind");
        assert!(fields.iter().any(|(f, _)| f == "acceleration"), "{scene}: the rates are compared");
        let worst = fields.iter().cloned().fold((String::new(), 0.0f64), |w, f| if f.1 > w.1 { f } else { w });
        if step == 0 || step == steps {
            eprintln!("{scene}: started on the GPU, step {step}: largest difference {:.1e} ({})", worst.1, worst.0);
        }
        for (field, d) in &fields {
            let bound = if field == "acceleration" { ACCELERATION_BOUND } else { bound };
            assert!(*d < bound, "{scene}, step {step}: {field} differs by {d:.2e} (bound {bound:.0e})");
        }
    }
}

#[test]
fn the_gpu_starts_from_the_scene_as_the_cpu_does() {
    let Some(g) = gpu() else { return };
    // A source with an outlet, buoyancy, a tracer and the eddy profile; stratification and a sponge;
    // periodic shifting; a base under gravity; and a 3-D source.
    check_start::<2>(g, "plume_2d_quick.toml", 3);
    check_start::<2>(g, "stratified_plume_2d_quick.toml", 3);
    check_start::<2>(g, "taylor_green_2d.toml", 3);
    check_start::<2>(g, "hydrostatic_2d.toml", 3);
    check_start::<3>(g, "stratified_plume_3d_quick.toml", 1);
}

/// `bench --stages` on a device that writes timestamps inside an encoder: each stage is timed by the
/// device inside the step's one submission. Every stage of the plan gets a time, and the stages'
/// device time lies within the step's wall time (the device cannot take longer than the host waits).
#[test]
fn stage_timestamps_time_every_stage_inside_one_submission() {
    let Some(g) = gpu() else { return };
    if !g.timestamps {
        return eprintln!("GPU TEST DID NOT RUN: {} writes no timestamps inside encoders", g.info.name);
    }
    use plumesph::gpu::solver::GpuSolver;
    let case = crate::common::load("plume_2d_quick.toml");
    let mut s = GpuSolver::<2>::new(g, &case, plumesph::init::initial_particles(&case), case.t_end).unwrap();
    s.clock.start();
    let steps = 5;
    let wall = std::time::Instant::now();
    for _ in 0..steps {
        let dt = s.dt;
        s.advance(dt).unwrap().unwrap();
    }
    let wall = wall.elapsed().as_secs_f64() / steps as f64;
    assert!(s.clock.device_timed);
    let times = s.clock.per_step();
    assert_eq!(times.iter().map(|t| t.0).collect::<Vec<_>>(), s.plan().names());
    let device: f64 = times.iter().map(|t| t.1).sum();
    assert!(times.iter().all(|t| t.1 >= 0.0), "{times:?}");
    let rates = times.iter().find(|t| t.0 == "rates").unwrap().1;
    assert!(rates > 0.0 && device <= wall, "device {device:.3e} s per step, wall {wall:.3e} s: {times:?}");
}
