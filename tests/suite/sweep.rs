//! The accuracy-cost sweep: file validation, a tiny Taylor-Green sweep with its outputs and resume, and
//! the convergence order of the kernel interpolation.

use plumesph::commands::sweep::{Sweep, SweepOptions, interpolation_errors, run, slope};
use plumesph::kernel::KernelKind;
use std::path::Path;

fn write_sweep(dir: &Path, text: &str) -> std::path::PathBuf {
    let scene = crate::common::case_path("taylor_green_2d.toml");
    let path = dir.join("s.toml");
    std::fs::write(&path, text.replace("SCENE", &scene.display().to_string())).unwrap();
    path
}

fn load_err(dir: &Path, text: &str) -> String {
    let path = write_sweep(dir, text);
    format!("{:#}", Sweep::load(&path).expect_err("the sweep file should be refused"))
}

#[test]
fn sweep_file_errors_name_the_file_and_key() {
    let dir = crate::common::temp_dir("sweep-errors");
    let cases = [
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\nbogus = 1\n", "`bogus`"),
        ("study = \"taylor_green\"\n", "`scene`"),
        ("scene = \"nowhere.toml\"\nstudy = \"taylor_green\"\n", "`scene`"),
        ("scene = \"SCENE\"\nstudy = \"tg\"\n", "`study`"),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\nuntil = -1.0\n", "`until`"),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\n[axes]\n\"particles.spacing\" = [-0.1]\n", "particles.spacing"),
        (
            "scene = \"SCENE\"\nstudy = \"taylor_green\"\n[axes]\n\"particles.kernel\" = [\"gauss\"]\n",
            "particles.kernel",
        ),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\n[axes]\nbackend = [\"cpu-f16\"]\n", "backend"),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\nmode = \"random\"\n", "`mode`"),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\n[axes]\n\"particles.spacing\" = [0.05, 0.05]\n", "twice"),
        ("scene = \"SCENE\"\nstudy = \"taylor_green\"\n[axes]\nbackend = [\"gpu\", \"cpu-f32\", \"gpu\"]\n", "twice"),
    ];
    for (text, key) in cases {
        let e = load_err(&dir, text);
        assert!(e.contains("s.toml") && e.contains(key), "{text:?}: the error should name s.toml and {key}: {e}");
    }
}

#[test]
fn shipped_sweeps_are_valid() {
    for name in ["kernel_interpolation", "taylor_green", "taylor_green_backends", "jet_2d", "stratified_plume_2d"] {
        let path = crate::common::case_path(&format!("sweeps/{name}.toml"));
        let s = Sweep::load(&path).unwrap_or_else(|e| panic!("{e:#}"));
        assert!(s.variants().unwrap().len() >= 2, "{name}");
    }
}

#[test]
fn taylor_green_sweep_writes_tables_and_plot_falls_with_resolution_and_resumes() {
    let dir = crate::common::temp_dir("sweep-tg");
    let path = write_sweep(
        &dir,
        "scene = \"SCENE\"\nstudy = \"taylor_green\"\nuntil = 0.1\n[axes]\n\"particles.spacing\" = [0.0625, 0.03125]\n",
    );
    let sweep = Sweep::load(&path).unwrap();
    let opts = SweepOptions { out: dir.join("out"), jobs: 1, progress: false, adapter: None };
    let report = run(&sweep, &opts).unwrap();
    assert_eq!((report.ran, report.skipped), (2, 0));
    for f in ["results.csv", "results.md", "convergence.txt", "taylor_green.png"] {
        let p = opts.out.join(f);
        assert!(p.exists() && std::fs::metadata(&p).unwrap().len() > 0, "{f} missing");
    }
    let csv = std::fs::read_to_string(opts.out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    let o = &report.outcomes;
    assert!(o.iter().all(|o| o.failure.is_empty()), "{:?}", o.iter().map(|o| &o.failure).collect::<Vec<_>>());
    let threads = format!("cpu, {} threads", rayon::current_num_threads());
    assert!(o.iter().all(|o| o.device == threads), "each row names its device: {:?}", o[0].device);
    assert!(
        csv.lines().nth(1).unwrap().starts_with(&format!("taylor_green,cpu-f64,{},", threads.replace(',', ";"))),
        "{csv}"
    );
    let (coarse, fine) = if o[0].dx > o[1].dx { (&o[0], &o[1]) } else { (&o[1], &o[0]) };
    assert!(fine.error < coarse.error, "error should fall with resolution: {} -> {}", coarse.error, fine.error);
    assert!(fine.particle_steps > coarse.particle_steps && fine.memory_bytes > coarse.memory_bytes);
    assert_eq!(report.orders.len(), 1);
    // A rerun redoes nothing; a changed axis value runs only the new variant.
    let again = run(&sweep, &opts).unwrap();
    assert_eq!((again.ran, again.skipped), (0, 2));
    assert_eq!(again.outcomes[0].error, report.outcomes[0].error);
    // A variant kept from a build whose error meant something else is run again, not mixed in.
    let kept = opts.out.join("variants").join(format!("{}.toml", report.outcomes[0].key));
    let text = std::fs::read_to_string(&kept).unwrap();
    let mut stale: toml::Table = toml::from_str(&text).unwrap();
    stale.insert("error_meaning".into(), "max |u| error".into());
    std::fs::write(&kept, toml::to_string(&stale).unwrap()).unwrap();
    let redone = run(&sweep, &opts).unwrap();
    assert_eq!((redone.ran, redone.skipped), (1, 1));
    // So is one from before the definition was stored: Taylor-Green's error changed since.
    let mut old: toml::Table = toml::from_str(&std::fs::read_to_string(&kept).unwrap()).unwrap();
    old.remove("error_meaning");
    std::fs::write(&kept, toml::to_string(&old).unwrap()).unwrap();
    assert_eq!(run(&sweep, &opts).unwrap().ran, 1);
    let path = write_sweep(
        &dir,
        "scene = \"SCENE\"\nstudy = \"taylor_green\"\nuntil = 0.1\n[axes]\n\"particles.spacing\" = [0.0625, 0.05]\n",
    );
    let third = run(&Sweep::load(&path).unwrap(), &opts).unwrap();
    assert_eq!((third.ran, third.skipped), (1, 1));
}

/// A sweep's gpu rows run the f32 algorithm of the cpu-f32 rows on the adapter and name it. Without
/// particle shifting (whose particle paths amplify round-off: docs/verification.md) the GPU and the f32
/// CPU velocities agree to 3e-4 U per component after 200 steps (tests/suite/gpu_run.rs), so their L1 errors,
/// sums over both components of |u - u_exact| over the same of |u_exact| (2 x 0.405 U per particle),
/// agree to 2 x 3e-4 / 0.81 = 7.4e-4 over this shorter run, far below the error itself (0.1 here;
/// measured difference below 1e-5): a GPU row measures the same accuracy, only its time differs.
#[test]
fn gpu_rows_of_a_sweep_name_the_adapter_and_match_the_cpu_f32_error() {
    let ctx = match plumesph::gpu::GpuContext::new(None) {
        Ok(c) => c,
        Err(e) => return eprintln!("GPU TEST DID NOT RUN: {e:#}"),
    };
    let dir = crate::common::temp_dir("sweep-gpu");
    let scene = crate::common::case_path("taylor_green_2d.toml");
    let text = plumesph::scene::remove_key(&std::fs::read_to_string(&scene).unwrap(), "effects.particle_shifting");
    std::fs::write(dir.join("tg.toml"), text.unwrap()).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        "scene = \"tg.toml\"\nstudy = \"taylor_green\"\nuntil = 0.1\n[axes]\n\"particles.spacing\" = [0.0625]\nbackend = [\"cpu-f32\", \"gpu\"]\n",
    )
    .unwrap();
    let opts = SweepOptions { out: dir.join("out"), jobs: 1, progress: false, adapter: None };
    let report = run(&Sweep::load(&path).unwrap(), &opts).unwrap();
    let row = |b: &str| report.outcomes.iter().find(|o| o.backend == b).unwrap();
    let (cpu, gpu) = (row("cpu-f32"), row("gpu"));
    assert!(cpu.failure.is_empty() && gpu.failure.is_empty(), "{} / {}", cpu.failure, gpu.failure);
    assert_eq!(gpu.device, ctx.info.name);
    assert!(cpu.device.starts_with("cpu, "), "{}", cpu.device);
    assert!(
        gpu.error > 1e-3 && (gpu.error - cpu.error).abs() < 7.5e-4,
        "gpu {} against cpu-f32 {}",
        gpu.error,
        cpu.error
    );
    let md = std::fs::read_to_string(opts.out.join("results.md")).unwrap();
    assert!(md.contains(&format!("| gpu | {} |", ctx.info.name)), "{md}");
}

/// On a regular periodic lattice the interpolation error of a smooth function is the kernel's smoothing
/// error, W^(kh) - 1 ~ (kh)^2 (the second moment of a symmetric kernel: order 2 at fixed h/dx), plus the
/// lattice (aliasing) error, the partition-of-unity deficit sum_m W^(2 pi m h/dx), which does not fall
/// with dx at fixed h/dx. At h/dx = 1.3 that deficit (~1e-2 for Wendland C2) hides the order altogether
/// (the shipped kernel_interpolation sweep shows the plateau); at h/dx = 3 it is far below the smoothing
/// error for n <= 128, and the measured slopes are 1.98 (value) and 1.95 (gradient). The tolerance
/// 1.85..2.2 allows the deficit's small contribution while a first-order error or a normalisation bug
/// (order 0) fails.
#[test]
fn kernel_interpolation_converges_at_second_order_for_wendland_c2() {
    let ns = [32usize, 64, 128];
    let mut value = Vec::new();
    let mut gradient = Vec::new();
    for &n in &ns {
        let (e, g, _) = interpolation_errors::<2>(KernelKind::WendlandC2, n, 3.0, 0.0, 1);
        value.push((1.0 / n as f64, e));
        gradient.push((1.0 / n as f64, g));
    }
    let (p, q) = (slope(&value), slope(&gradient));
    assert!((1.85..2.2).contains(&p), "value order {p}: {value:?}");
    assert!((1.85..2.2).contains(&q), "gradient order {q}: {gradient:?}");
}
