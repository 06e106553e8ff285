//! Runs over MPI ranks against one rank (issue 26): `mpirun -np N plumesph run` must give the
//! particles one rank gives, to the bit. Why to the bit, not within a round-off bound: every
//! per-particle sum is added in one rank's order (cpu::domain's notes: the cell order is the ranks'
//! slabs end to end, the halo keeps positions and image offsets, the rates pass chunks by fixed
//! layers of the whole grid, dt and the guard come from maxima), so any difference is a bug, not
//! round-off. Built with `--features mpi` (the README's test command); needs Open MPI's `mpirun`.
#![cfg(feature = "mpi")]

use crate::common::{case_path, temp_dir};
use plumesph::output::Snapshot;
use plumesph::output::snapshot::read_snapshot;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `plumesph run` on `ranks` ranks (one without mpirun), one thread each, and returns its
/// combined output.
fn run_on(ranks: usize, scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    run_with(Backend::Cpu, ranks, scene, out, extra)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Backend {
    Cpu,
    Gpu,
}

fn run_with(backend: Backend, ranks: usize, scene: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let exe = env!("CARGO_BIN_EXE_plumesph");
    let backend = if backend == Backend::Gpu { "gpu" } else { "cpu" };
    let mut args: Vec<String> =
        ["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1", "--backend", backend]
            .iter()
            .map(|s| s.to_string())
            .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut cmd = if ranks == 1 {
        Command::new(exe)
    } else {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-np", &ranks.to_string(), exe]);
        c
    };
    cmd.args(&args).env("OMPI_MCA_rmaps_base_oversubscribe", "1").output().expect("mpirun (Open MPI) on PATH")
}

fn ran(ranks: usize, scene: &Path, out: &Path, extra: &[&str]) {
    let o = run_on(ranks, scene, out, extra);
    assert!(
        o.status.success(),
        "{ranks} ranks: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn last_snapshot(dir: &Path) -> Snapshot {
    let last = crate::common::snapshots(dir).pop().expect("a snapshot");
    read_snapshot(&last).unwrap()
}

/// Every field, kind, id, counter and cell start equal to the bit.
fn assert_same(one: &Snapshot, many: &Snapshot, what: &str) {
    assert_eq!((one.step, one.time.to_bits()), (many.step, many.time.to_bits()), "{what}: step and time");
    assert_eq!(one.len(), many.len(), "{what}: particle count");
    assert_eq!(one.counters, many.counters, "{what}: counters");
    assert_eq!(one.id, many.id, "{what}: ids in order");
    assert_eq!(one.kind, many.kind, "{what}: kinds");
    for (a, b) in one.fields.iter().zip(&many.fields) {
        assert_eq!(a.name, b.name);
        if let Some(k) = a.data.iter().zip(&b.data).position(|(x, y)| x.to_bits() != y.to_bits()) {
            panic!(
                "{what}: {} differs first at value {k} (particle id {}): {} against {} on one rank",
                a.name,
                one.id[k / a.components],
                b.data[k],
                a.data[k]
            );
        }
    }
    assert_eq!(one.cell_starts, many.cell_starts, "{what}: cell starts");
}

/// The quick 2-D jet in a box 1.0 wide and 0.4 tall, from a slot `width` wide, so that in 2,000 steps
/// its fluid reaches the outlet and leaves through the top, and particles cross the slab faces.
fn short_jet(dir: &Path, width: f64) -> PathBuf {
    let mut text = std::fs::read_to_string(case_path("jet_2d_quick.toml")).unwrap();
    text = plumesph::scene::override_key(&text, "source.width", toml::Value::Float(width)).unwrap();
    for (key, value) in [("domain.max", vec![1.0, 0.4]), ("source.centre", vec![0.5])] {
        let value = toml::Value::Array(value.into_iter().map(toml::Value::Float).collect());
        text = plumesph::scene::override_key(&text, key, value).unwrap();
    }
    let path = dir.join("short_jet.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn counter(s: &Snapshot, name: &str) -> u64 {
    s.counters.iter().find(|(n, _)| n == name).unwrap().1
}

/// One rank, then each of `ranks`, `steps` steps of the scene at `path`: the same last snapshot.
/// Returns it and the runs' reports of what the ranks sent.
fn same_on_ranks(path: &Path, dir: &Path, steps: u64, ranks: &[usize]) -> (Snapshot, String) {
    same_on_ranks_with(Backend::Cpu, path, dir, steps, ranks)
}

fn same_on_ranks_with(backend: Backend, path: &Path, dir: &Path, steps: u64, ranks: &[usize]) -> (Snapshot, String) {
    let steps = steps.to_string();
    let one_dir = dir.join("1");
    let o = run_with(backend, 1, path, &one_dir, &["--steps", &steps]);
    assert!(o.status.success(), "1 rank: {}", String::from_utf8_lossy(&o.stderr));
    let one = last_snapshot(&one_dir);
    let mut sent = String::new();
    for &n in ranks {
        let d = dir.join(n.to_string());
        let o = run_with(backend, n, path, &d, &["--steps", &steps]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{n} ranks: {err}");
        sent.extend(err.lines().filter(|l| l.starts_with("sent per step")).map(|l| format!("{l}\n")));
        assert_same(&one, &last_snapshot(&d), &format!("{}, {n} ranks", path.display()));
    }
    (one, sent)
}

/// Whether some rank's migration sent anything (the runs' `sent per step` lines).
fn migrated(sent: &str) -> bool {
    sent.split("migration ")
        .skip(1)
        .any(|t| t.split(' ').next().and_then(|b| b.parse::<f64>().ok()).is_some_and(|b| b > 0.0))
}

#[test]
fn taylor_green_on_two_three_and_five_ranks_is_one_ranks_to_the_bit() {
    // Periodic along the split axis: the halo and the migration cross the ends.
    let dir = temp_dir("ranks-taylor-green");
    let (_, sent) = same_on_ranks(&case_path("taylor_green_2d.toml"), &dir, 300, &[2, 3, 5]);
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_2d_jet_on_two_and_three_ranks_is_one_ranks_to_the_bit() {
    let dir = temp_dir("ranks-jet");
    let (one, sent) = same_on_ranks(&short_jet(&dir, 0.05), &dir, 2000, &[2, 3]);
    assert!(counter(&one, "injected") > 0, "the source injected nothing in the steps compared");
    assert!(counter(&one, "removed") > 0, "nothing left through the top in the steps compared");
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Whether a GPU adapter (lavapipe in CI) opens here; the GPU tests say so and stop where none does.
fn gpu_here() -> bool {
    plumesph::gpu::GpuContext::new(None).map_err(|e| eprintln!("GPU TEST DID NOT RUN: {e:#}")).is_ok()
}

// The GPU path over ranks gives the GPU's one-rank bits for the same reasons as the CPU's
// (src/gpu/domain.rs): the window's own cells first, the arrivals from below sorted first, the
// halo packed in one rank's order, the time step chosen on the device from every rank's maxima.

#[test]
fn taylor_green_on_the_gpu_over_two_and_three_ranks_is_its_one_rank_run_to_the_bit() {
    if !gpu_here() {
        return;
    }
    // Periodic along the split axis: the window's image offsets and the halo across the ends.
    let dir = temp_dir("ranks-gpu-taylor-green");
    let (_, sent) = same_on_ranks_with(Backend::Gpu, &case_path("taylor_green_2d.toml"), &dir, 300, &[2, 3]);
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_2d_jet_on_the_gpu_over_two_and_three_ranks_is_its_one_rank_run_to_the_bit() {
    if !gpu_here() {
        return;
    }
    // The source on rank 0, the outlet on the last: injection, the outlet's entries numbered after
    // the injections, removal through the top, and particles crossing the faces.
    let dir = temp_dir("ranks-gpu-jet");
    let (one, sent) = same_on_ranks_with(Backend::Gpu, &short_jet(&dir, 0.05), &dir, 2000, &[2, 3]);
    assert!(counter(&one, "injected") > 0, "the source injected nothing in the steps compared");
    assert!(counter(&one, "removed") > 0, "nothing left through the top in the steps compared");
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_kernel_gradient_correction_on_the_gpu_over_two_ranks_is_its_one_rank_run_to_the_bit() {
    // The GPU's halo marks what the neighbours' deeper windows hold (shaders/halo.wgsl).
    if !gpu_here() {
        return;
    }
    let dir = temp_dir("ranks-gpu-correction");
    let scene = corrected(&case_path("taylor_green_2d.toml"), &dir);
    let (_, sent) = same_on_ranks_with(Backend::Gpu, &scene, &dir.join("tg"), 300, &[2]);
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_3d_plume_on_two_ranks_is_one_ranks_to_the_bit() {
    let dir = temp_dir("ranks-plume-3d");
    let (one, _) = same_on_ranks(&case_path("plume_3d_quick.toml"), &dir, 150, &[2]);
    assert!(counter(&one, "injected") > 0, "the source injected nothing in the steps compared");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_3d_plume_on_the_gpu_over_two_ranks_is_its_one_rank_run_to_the_bit() {
    // The 3-D window: a layer of cells is a plane, and the slab's rotation of the cell order
    // (shaders/common/grid.wgsl) moves whole planes.
    if !gpu_here() {
        return;
    }
    let dir = temp_dir("ranks-gpu-plume-3d");
    let (one, _) = same_on_ranks_with(Backend::Gpu, &case_path("plume_3d_quick.toml"), &dir, 150, &[2]);
    assert!(counter(&one, "injected") > 0, "the source injected nothing in the steps compared");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_restart_on_another_number_of_ranks_continues_one_ranks_run() {
    let dir = temp_dir("ranks-restart");
    let path = short_jet(&dir, 0.05);
    let one_dir = dir.join("1");
    ran(1, &path, &one_dir, &["--steps", "1600"]);
    let one = last_snapshot(&one_dir);
    // 2 ranks to step 800, then 3 ranks from there (past the jet's arrival at the outlet).
    let two = dir.join("2");
    ran(2, &path, &two, &["--steps", "800"]);
    let half: PathBuf = crate::common::snapshots(&two).pop().unwrap();
    ran(3, &path, &two, &["--steps", "800", "--restart", half.to_str().unwrap()]);
    assert_same(&one, &last_snapshot(&two), "the short jet, 2 ranks then 3 from a restart");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_gpu_restart_on_another_number_of_ranks_continues_its_one_rank_run() {
    if !gpu_here() {
        return;
    }
    let dir = temp_dir("ranks-gpu-restart");
    let path = short_jet(&dir, 0.05);
    let gpu = |ranks: usize, out: &Path, extra: &[&str]| {
        let o = run_with(Backend::Gpu, ranks, &path, out, extra);
        assert!(o.status.success(), "{ranks} ranks: {}", String::from_utf8_lossy(&o.stderr));
    };
    let one_dir = dir.join("1");
    gpu(1, &one_dir, &["--steps", "1600"]);
    // 3 ranks to step 800, then 2 from there; the snapshot's rates and cell starts carry on.
    let many = dir.join("many");
    gpu(3, &many, &["--steps", "800"]);
    let half: PathBuf = crate::common::snapshots(&many).pop().unwrap();
    gpu(2, &many, &["--steps", "800", "--restart", half.to_str().unwrap()]);
    assert_same(&last_snapshot(&one_dir), &last_snapshot(&many), "the short jet on the GPU, 3 ranks then 2");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The names in a run directory, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

#[test]
fn each_rank_writes_its_own_part_and_a_rerun_on_fewer_ranks_leaves_none_of_the_old_ones() {
    let dir = temp_dir("ranks-parts");
    let path = case_path("taylor_green_2d.toml");
    let out = dir.join("run");
    ran(3, &path, &out, &["--steps", "300"]);
    let snaps: Vec<String> = names(&out).into_iter().filter(|n| n.starts_with("snap_")).collect();
    let mut want = Vec::new();
    for step in ["00000000", "00000150", "00000300"] {
        want.push(format!("snap_{step}.h5"));
        want.extend((0..3).map(|r| format!("snap_{step}.rank000{r}.h5")));
    }
    assert_eq!(snaps, want, "a manifest and three parts per snapshot");
    let series = std::fs::read_to_string(out.join("series.xdmf")).unwrap();
    assert_eq!(series.matches("CollectionType=\"Spatial\"").count(), 3, "{series}");
    assert!(series.contains("snap_00000300.rank0002.h5:/position"), "{series}");
    // One rank from the middle snapshot: its later snapshot is written whole, the parts it replaces go,
    // the middle snapshot's parts stay (it is the restart's).
    let middle = out.join("snap_00000150.h5");
    ran(1, &path, &out, &["--steps", "150", "--restart", middle.to_str().unwrap()]);
    let snaps: Vec<String> = names(&out).into_iter().filter(|n| n.starts_with("snap_")).collect();
    assert!(!snaps.iter().any(|n| n.starts_with("snap_00000300.rank")), "{snaps:?}");
    assert!(snaps.contains(&"snap_00000150.rank0002.h5".to_string()), "{snaps:?}");
    assert!(read_snapshot(&middle).is_ok() && read_snapshot(&out.join("snap_00000300.h5")).is_ok());
    // Two ranks afresh over it: the first snapshot's third part, which no manifest lists now, goes too.
    ran(2, &path, &out, &["--steps", "150", "--overwrite"]);
    let snaps: Vec<String> = names(&out).into_iter().filter(|n| n.starts_with("snap_")).collect();
    let want: Vec<String> = ["00000000", "00000150"]
        .iter()
        .flat_map(|step| {
            [format!("snap_{step}.h5"), format!("snap_{step}.rank0000.h5"), format!("snap_{step}.rank0001.h5")]
        })
        .collect();
    assert_eq!(snaps, want);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rank_that_cannot_write_its_part_stops_the_run_before_the_snapshot_is_listed() {
    let dir = temp_dir("ranks-part-fails");
    let out = dir.join("run");
    // A directory where rank 1's part of the second snapshot goes: its rename onto it fails.
    std::fs::create_dir_all(out.join("snap_00000150.rank0001.h5")).unwrap();
    let o = run_on(2, &case_path("taylor_green_2d.toml"), &out, &["--steps", "300"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "the run went on: {err}");
    assert!(err.contains("error on rank 1 of 2") && err.contains("snap_00000150.rank0001.h5"), "{err}");
    assert!(!out.join("snap_00000150.h5").exists(), "a manifest lists a part that was never written");
    assert!(read_snapshot(&out.join("snap_00000000.h5")).is_ok(), "the first snapshot stays good");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn too_many_ranks_for_the_box_are_refused_with_the_most_it_takes() {
    let dir = temp_dir("ranks-thin");
    // 20 x 20 particles: h = 0.065, 15 cell layers of at least h, room for 7 slabs of REACH = 2.
    let text = std::fs::read_to_string(case_path("taylor_green_2d.toml")).unwrap();
    let text = plumesph::scene::override_key(&text, "particles.spacing", toml::Value::Float(0.05)).unwrap();
    let text = plumesph::scene::override_key(&text, "particles.h_over_dx", toml::Value::Float(1.3)).unwrap();
    let scene = dir.join("coarse_taylor_green.toml");
    std::fs::write(&scene, text).unwrap();
    let o = run_on(8, &scene, &dir.join("out"), &["--steps", "1"]);
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "8 ranks on 15 layers ran");
    assert!(text.contains("use at most 7 ranks"), "{text}");
    assert!(text.contains("at least") && text.contains("use at most"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `scene` with the kernel gradient correction and the normalised diffusion operator switched on.
fn corrected(scene: &Path, dir: &Path) -> PathBuf {
    let mut table = toml::Table::new();
    table.insert("laplacian".into(), toml::Value::Boolean(true));
    let text = std::fs::read_to_string(scene).unwrap();
    let text = plumesph::scene::override_key(&text, "effects.gradient_correction", toml::Value::Table(table)).unwrap();
    let path = dir.join(format!("corrected_{}", scene.file_name().unwrap().to_str().unwrap()));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_kernel_gradient_correction_on_two_and_three_ranks_is_one_ranks_to_the_bit() {
    // The halo twice as deep (cpu::domain::halo_layers): a neighbour's correction matrix needs that
    // neighbour's whole support. Periodic along the split axis (Taylor-Green), and with the source,
    // the base and the outlet (the short jet).
    let dir = temp_dir("ranks-correction");
    let (_, sent) = same_on_ranks(&corrected(&case_path("taylor_green_2d.toml"), &dir), &dir.join("tg"), 300, &[2, 3]);
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let jet = corrected(&short_jet(&dir, 0.05), &dir);
    let (one, sent) = same_on_ranks(&jet, &dir.join("jet"), 1000, &[2, 3]);
    assert!(counter(&one, "injected") > 0, "the source injected nothing in the steps compared");
    assert!(migrated(&sent), "no particle crossed a face: {sent}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn slabs_split_again_during_the_run_keep_one_ranks_bits() {
    split_again_keeps_one_ranks_bits(Backend::Cpu);
}

#[test]
fn slabs_split_again_on_the_gpu_keep_its_one_rank_bits() {
    // The GPU path rebuilds each rank's solver from its new part (src/gpu/rebalance.rs).
    if gpu_here() {
        split_again_keeps_one_ranks_bits(Backend::Gpu);
    }
}

/// A threshold of 1 splits the slabs again at every check (every 100 steps) where the split by the
/// particles now differs. A slot 0.4 wide in the box 1.0 wide injects at the bottom and the outlet
/// removes at the top fast enough to move the faces within 1,500 steps: the particles between an
/// old face and a new one move to their new ranks.
fn split_again_keeps_one_ranks_bits(backend: Backend) {
    let dir = temp_dir(&format!("ranks-rebalance-{backend:?}"));
    let path = short_jet(&dir, 0.4);
    let one_dir = dir.join("1");
    let o = run_with(backend, 1, &path, &one_dir, &["--steps", "1500"]);
    assert!(o.status.success(), "1 rank: {}", String::from_utf8_lossy(&o.stderr));
    let many = dir.join("3");
    let o = run_with(backend, 3, &path, &many, &["--steps", "1500", "--rebalance-above", "1.0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let times: u64 = err
        .split("slabs split again ")
        .nth(1)
        .and_then(|t| t.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no rebalance count in {err}"));
    assert!(times > 0, "the slabs were never split again: {err}");
    assert_same(
        &last_snapshot(&one_dir),
        &last_snapshot(&many),
        &format!("the short jet, 3 ranks rebalanced, {backend:?}"),
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn under_mpirun_the_commands_that_run_on_one_rank_refuse_with_the_way_out() {
    let exe = env!("CARGO_BIN_EXE_plumesph");
    let scene = case_path("taylor_green_2d.toml");
    let dir = temp_dir("ranks-refused");
    let mpirun = |args: &[&str]| {
        let o = Command::new("mpirun")
            .args(["--allow-run-as-root", "--oversubscribe", "-np", "2", exe])
            .args(args)
            .output()
            .expect("mpirun (Open MPI) on PATH");
        assert!(!o.status.success(), "{args:?} ran over 2 ranks");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let check = mpirun(&["check", scene.to_str().unwrap()]);
    assert!(check.contains("only `plumesph run` runs over several"), "{check}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 26's faults: a rank killed from outside (as the out-of-memory killer or a failing node would)
/// stops every rank, the launcher names the rank and the cause, no snapshot is left half-written, and
/// the last one restarts. Open MPI's launcher does the stopping and the naming (by default one
/// process's abnormal end aborts the job); plumesph's part is that every snapshot is written under a
/// temporary name and renamed, so each file the killed run left under a snapshot's name reads back.
#[test]
fn a_rank_killed_from_outside_stops_every_rank_and_its_snapshots_read_back() {
    let exe = env!("CARGO_BIN_EXE_plumesph");
    let dir = temp_dir("ranks-killed");
    let scene = short_jet(&dir, 0.05);
    let out = dir.join("run");
    let log_path = dir.join("mpirun.log");
    let log = std::fs::File::create(&log_path).unwrap();
    let tag = dir.to_string_lossy().into_owned();
    let mut mpirun = Command::new("mpirun")
        .args(["--allow-run-as-root", "--oversubscribe", "-np", "2", "-x", "PLUMESPH_KILL_TEST", exe, "run"])
        .args([scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1", "--backend", "cpu"])
        .args(["--until", "100"])
        .env("PLUMESPH_KILL_TEST", &tag)
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .expect("mpirun (Open MPI) on PATH");
    let wait = |what: &str, done: &mut dyn FnMut() -> bool| {
        let start = std::time::Instant::now();
        while !done() {
            assert!(start.elapsed().as_secs() < 120, "waited 2 min for {what}");
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    };
    // Under way: the first snapshot after the initial one is on disk.
    wait("the run's second snapshot", &mut || out.exists() && crate::common::snapshots(&out).len() >= 2);
    // Rank 1's process, found by the rank Open MPI puts in each process's environment and this test's tag.
    let rank_one = std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .find(|e| {
            let env = std::fs::read(e.path().join("environ")).unwrap_or_default();
            let env = String::from_utf8_lossy(&env);
            let vars: Vec<&str> = env.split('\0').collect();
            vars.contains(&"OMPI_COMM_WORLD_RANK=1") && vars.contains(&format!("PLUMESPH_KILL_TEST={tag}").as_str())
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .expect("rank 1's process");
    assert!(Command::new("kill").args(["-9", &rank_one]).status().unwrap().success());
    let mut status = None;
    wait("mpirun to stop after rank 1 was killed", &mut || {
        status = mpirun.try_wait().unwrap();
        status.is_some()
    });
    let text = std::fs::read_to_string(&log_path).unwrap();
    assert!(!status.unwrap().success(), "mpirun succeeded after a rank was killed: {text}");
    assert!(
        text.contains("rank 1") && text.contains("signal 9"),
        "the launcher's message names rank 1 and the signal: {text}"
    );
    // Named snapshots only (`snapshots` skips the hidden temporary a write the kill cut short leaves).
    let snaps: Vec<PathBuf> = crate::common::snapshots(&out);
    assert!(snaps.len() >= 2, "{snaps:?}");
    for snap in &snaps {
        read_snapshot(snap).unwrap_or_else(|e| panic!("{} does not read back: {e:#}", snap.display()));
    }
    // The last snapshot continues, here on one rank.
    let restarted = dir.join("restarted");
    let last = snaps.last().unwrap().to_str().unwrap().to_string();
    ran(1, &scene, &restarted, &["--restart", &last, "--steps", "20"]);
    let _ = std::fs::remove_dir_all(&dir);
}
