//! `run --restart SNAPSHOT` continues a run and reproduces the uninterrupted run exactly.

use crate::common::*;
use plumesph::output::snapshot::read_snapshot;
use plumesph::run::{Precision, RunOptions, run};

fn check_restart(name: &str, spacing: f64, end: f64, interval: f64, precision: Precision) {
    check_restart_on(name, spacing, end, interval, precision, None);
}

/// The same on the GPU when `gpu` is given (f32).
fn check_restart_on(
    name: &str,
    spacing: f64,
    end: f64,
    interval: f64,
    precision: Precision,
    gpu: Option<std::sync::Arc<plumesph::gpu::GpuContext>>,
) {
    let case = variant(
        name,
        &[
            ("particles.spacing", toml::Value::Float(spacing)),
            ("time.end", toml::Value::Float(end)),
            ("time.snapshot_interval", toml::Value::Float(interval)),
        ],
    );
    let full_dir = temp_dir(&format!("restart-full-{name}-{precision:?}"));
    let mut opts = RunOptions::new(&full_dir);
    opts.precision = precision;
    opts.gpu = gpu.clone();
    let full = run(&case, &opts).unwrap();
    let full_last = read_snapshot(full.last_snapshot.as_ref().unwrap()).unwrap();

    // Restart from every snapshot but the initial and the last one, each into another directory.
    let snaps = snapshots(&full_dir);
    assert!(snaps.len() >= 3, "expected several snapshots, got {snaps:?}");
    for (k, from) in snaps.iter().enumerate().take(snaps.len() - 1).skip(1) {
        let restart_dir = temp_dir(&format!("restart-cont-{name}-{precision:?}-{k}"));
        let mut opts = RunOptions::new(&restart_dir);
        opts.precision = precision;
        opts.gpu = gpu.clone();
        opts.restart = Some(from.clone());
        let cont = run(&case, &opts).unwrap();
        let cont_last = read_snapshot(cont.last_snapshot.as_ref().unwrap()).unwrap();
        assert_eq!(full_last.step, cont_last.step, "{name}: restarted from {}", from.display());
        assert_eq!(full_last.time.to_bits(), cont_last.time.to_bits(), "{name}: the end time differs");
        assert!(
            full_last == cont_last,
            "{name}: the run restarted from {} differs from the uninterrupted one",
            from.display()
        );
        let _ = std::fs::remove_dir_all(restart_dir);
    }
    let _ = std::fs::remove_dir_all(full_dir);
}

#[test]
fn restart_reproduces_taylor_green_exactly() {
    check_restart("taylor_green_2d.toml", 1.0 / 25.0, 0.06, 0.02, Precision::F64);
}

#[test]
fn restart_reproduces_f32_hydrostatic_exactly() {
    check_restart("hydrostatic_2d.toml", 0.02, 0.03, 0.01, Precision::F32);
}

#[test]
fn restart_reproduces_a_jet_with_injection_and_removal_exactly() {
    // Injection, removal and the tracer all carry over: counters, ids and scalars.
    check_restart("jet_2d_quick.toml", 0.025, 0.06, 0.02, Precision::F64);
}

#[test]
fn a_restart_from_any_snapshot_is_exact_with_an_interval_binary_cannot_hold() {
    // 0.007 and 0.0075 are not binary fractions: snapshot times summed interval by interval round
    // differently from those a restart computes, and the run after the restart departed by 1e-16.
    check_restart("taylor_green_2d.toml", 1.0 / 25.0, 0.035, 0.007, Precision::F64);
    // f32, with the outlet's transfers (their lookup uses the last sort's cell starts, which the
    // snapshot keeps for the restart).
    check_restart("jet_2d_quick.toml", 0.025, 0.045, 0.0075, Precision::F32);
}

#[test]
fn a_gpu_restart_reproduces_the_uninterrupted_gpu_run_exactly() {
    // The GPU solver is built from the snapshot's state alone (no CPU solver); its step guard on the
    // device sets the next step as the uninterrupted run's did. Injection, removal, the outlet and
    // the tracer carry over.
    let gpu = match plumesph::gpu::GpuContext::new(None) {
        Ok(g) => std::sync::Arc::new(g),
        Err(e) => return eprintln!("GPU TEST DID NOT RUN: {e:#}"),
    };
    check_restart_on("jet_2d_quick.toml", 0.025, 0.06, 0.02, Precision::F32, Some(gpu));
}

#[test]
fn a_restart_snapshot_with_bad_masses_kinds_ids_rates_or_positions_is_refused() {
    let case = plumesph::scene::Case::load(&case_path("taylor_green_2d.toml")).unwrap();
    let solver =
        plumesph::cpu::Solver::<f64, 2>::new(&case, plumesph::init::initial_particles::<f64, 2>(&case)).unwrap();
    let good = solver.snapshot();
    assert!(plumesph::cpu::Solver::<f64, 2>::from_snapshot(&case, &good).is_ok());
    let refused = |bad: plumesph::output::Snapshot| -> String {
        match plumesph::cpu::Solver::<f64, 2>::from_snapshot(&case, &bad) {
            Ok(_) => panic!("a corrupt snapshot was accepted"),
            Err(e) => format!("{e:#}"),
        }
    };
    let mut negative_mass = good.clone();
    negative_mass.fields.iter_mut().find(|f| f.name == "mass").unwrap().data[3] = -0.5;
    assert!(refused(negative_mass).contains("has mass -0.5"));
    let mut unknown_kind = good.clone();
    unknown_kind.kind[7] = 9;
    assert!(refused(unknown_kind).contains("has kind 9"));
    let mut repeated_id = good.clone();
    repeated_id.id[5] = repeated_id.id[4];
    assert!(refused(repeated_id).contains("appears more than once"));
    // Fields the step guard does not see are checked on their own.
    let mut nan_rate = good.clone();
    nan_rate.fields.iter_mut().find(|f| f.name == "density_rate").unwrap().data[2] = f64::NAN;
    let e = refused(nan_rate);
    assert!(e.contains(&format!("particle {} has a `density_rate` that is not finite", good.id[2])), "{e}");
    // A position no snapshot of this scene can hold (the unit square).
    let mut far = good.clone();
    far.fields.iter_mut().find(|f| f.name == "position").unwrap().data[0] = 1e300;
    let e = refused(far);
    assert!(e.contains("outside the domain"), "{e}");
    // A `next_id` at or below an id the snapshot holds would give new particles repeated ids.
    let mut stale_next = good.clone();
    let largest = *good.id.iter().max().unwrap();
    stale_next.counters.iter_mut().find(|(n, _)| n == "next_id").unwrap().1 = largest;
    let e = refused(stale_next);
    assert!(e.contains("`next_id` counter") && e.contains(&format!("particle id {largest}")), "{e}");
    // A step no run reaches would wrap the step counter.
    let mut wrapped = good.clone();
    wrapped.step = u64::MAX;
    let e = refused(wrapped);
    assert!(e.contains("beyond any run's"), "{e}");
}

#[test]
fn a_restart_with_another_spacing_is_refused_and_with_another_end_time_runs() {
    let made = |spacing: f64, end: f64| {
        variant(
            "taylor_green_2d.toml",
            &[
                ("particles.spacing", toml::Value::Float(spacing)),
                ("time.end", toml::Value::Float(end)),
                ("time.snapshot_interval", toml::Value::Float(0.02)),
            ],
        )
    };
    let dir = temp_dir("restart-changed-scene");
    run(&made(1.0 / 25.0, 0.04), &RunOptions::new(&dir)).unwrap();
    let snaps = snapshots(&dir);
    let cont_dir = temp_dir("restart-changed-scene-cont");
    let mut opts = RunOptions::new(&cont_dir);
    opts.restart = Some(snaps[1].clone());
    let err = format!("{:#}", run(&made(1.0 / 20.0, 0.04), &opts).err().expect("a finer restart was accepted"));
    assert!(err.contains("particles.spacing is 0.05") && err.contains("was made with 0.04"), "{err}");
    // Another domain would leave the particles where that domain's walls and periodic seams are not.
    let shift = |text: &str, key: &str, x: f64| {
        let v = toml::Value::Array(vec![toml::Value::Float(x), toml::Value::Float(x)]);
        plumesph::scene::override_key(text, key, v).unwrap()
    };
    let moved = shift(&shift(&made(1.0 / 25.0, 0.04).text, "domain.min", 0.5), "domain.max", 1.5);
    let moved = plumesph::scene::Case::from_text(&case_path("taylor_green_2d.toml"), &moved).unwrap();
    let err = format!("{:#}", run(&moved, &opts).err().expect("a restart into a moved domain was accepted"));
    assert!(err.contains("domain.min differs from the scene that made"), "{err}");
    // A longer end time is a plain continuation (only a warning that the scene text differs).
    let cont = run(&made(1.0 / 25.0, 0.06), &opts).unwrap();
    assert!(read_snapshot(cont.last_snapshot.as_ref().unwrap()).unwrap().time >= 0.06 - 1e-12);
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_dir_all(cont_dir);
}
