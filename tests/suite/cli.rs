//! The `plumesph` command line: `check`, `run` and `--help`, as a user runs them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn plumesph(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_plumesph"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cannot start plumesph")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A fresh directory for one test, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("plumesph-cli-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn check_prints_particles_time_step_and_stages() {
    let out = plumesph(&["check", "cases/taylor_green_2d.toml"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("particles: 2500"), "{stdout}");
    assert!(stdout.contains("time step:"), "{stdout}");
    assert!(stdout.contains("stages per step:") && stdout.contains("1. kick"), "{stdout}");
}

/// A scene the f32 path cannot resolve (Mach 1e-4: a step moves the jet by less than f32 rounding
/// near its 3 m domain) passes `check`, which warns that the GPU path will refuse it.
#[test]
fn check_warns_of_a_scene_the_gpu_path_would_refuse() {
    let dir = TempDir::new("check-f32");
    let scene = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/jet_2d_quick.toml")).unwrap();
    let slow = dir.0.join("slow_jet.toml");
    std::fs::write(&slow, scene.replace("mach = 0.1", "mach = 1e-4")).unwrap();
    let out = plumesph(&["check", slow.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("warning: cannot run in f32") && stdout.contains("third of that motion"), "{stdout}");
    let shipped = text(&plumesph(&["check", "cases/jet_2d_quick.toml"]).stdout);
    assert!(!shipped.contains("cannot run in f32"), "{shipped}");
}

/// `check` says what the model's alpha gives in the measures experiments report: the round plume of
/// alpha 0.19 has the literature's Gaussian-core 0.12 (0.630 alpha, scene::similarity) and d b_1/2/dz
/// 0.085 (0.445 alpha); a scene with a constant nu (Taylor-Green) has no such model.
#[test]
fn check_prints_what_the_model_alpha_measures_as() {
    let plume = text(&plumesph(&["check", "cases/plume_3d_quick.toml"]).stdout);
    assert!(plume.contains("Gaussian-core alpha 0.120, d b_1/2/dz 0.085 (for the model's alpha 0.19"), "{plume}");
    let jet = text(&plumesph(&["check", "cases/jet_3d_quick.toml"]).stdout);
    assert!(jet.contains("Gaussian-core alpha 0.080, d b_1/2/dz 0.094 (for the model's alpha 0.127"), "{jet}");
    let laminar = text(&plumesph(&["check", "cases/taylor_green_2d.toml"]).stdout);
    assert!(!laminar.contains("Gaussian-core alpha"), "{laminar}");
}

#[test]
fn check_refuses_a_bad_scene_on_stderr_without_panicking() {
    let out = plumesph(&["check", "tests/bad_scenes/cfl_above_one.toml"]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success(), "a bad scene was accepted");
    assert!(stderr.contains("cfl_above_one.toml:") && stderr.contains("`time.cfl`"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!text(&out.stdout).contains("valid"));
}

#[test]
fn run_writes_snapshots_and_a_series() {
    let dir = TempDir::new("run");
    let out_dir = dir.0.to_str().unwrap();
    let out = plumesph(&["run", "cases/taylor_green_2d.toml", "--steps", "30", "--out", out_dir]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    assert!(stdout.lines().any(|l| l.contains("particle-steps/s") && l.contains("30 steps")), "{stdout}");
    assert!(dir.0.join("series.xdmf").is_file());
    let mut snaps: Vec<PathBuf> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.file_name().unwrap().to_str().unwrap().starts_with("snap_") && p.extension().unwrap() == "h5")
        .collect();
    snaps.sort();
    assert!(snaps.len() >= 2, "snapshots: {snaps:?}");
    h5dump_lists_the_layout(snaps.last().unwrap());
}

/// `h5dump -H` of a snapshot shows the datasets and the scene attribute; skipped without h5dump.
fn h5dump_lists_the_layout(snapshot: &Path) {
    let Ok(out) = Command::new("h5dump").arg("-H").arg(snapshot).output() else {
        println!("h5dump not found: the snapshot layout check was skipped");
        return;
    };
    let header = text(&out.stdout);
    assert!(out.status.success(), "h5dump -H failed: {}", text(&out.stderr));
    for name in ["position", "velocity", "density", "pressure", "kind", "id"] {
        assert!(header.contains(&format!("DATASET \"{name}\"")), "no dataset `{name}` in:\n{header}");
    }
    assert!(header.contains("ATTRIBUTE \"scene\""), "no attribute `scene` in:\n{header}");
}

#[test]
fn help_mentions_run_and_check() {
    let out = plumesph(&["--help"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success());
    assert!(stdout.contains("run") && stdout.contains("check"), "{stdout}");
}

fn snapshots_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("snap_") && n.ends_with(".h5"))
        .collect();
    names.sort();
    names
}

#[test]
fn a_rerun_into_the_same_directory_leaves_no_snapshot_of_the_earlier_run() {
    let dir = TempDir::new("rerun");
    let out_dir = dir.0.to_str().unwrap();
    let run = |steps: &str| {
        let out =
            plumesph(&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--steps", steps, "--out", out_dir]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        out
    };
    run("40");
    let first = snapshots_in(&dir.0);
    assert!(first.contains(&"snap_00000040.h5".to_string()), "{first:?}");
    let out = run("10");
    // analyse and ParaView read every snapshot in the directory: only the second run's may be there.
    assert_eq!(snapshots_in(&dir.0), ["snap_00000000.h5", "snap_00000010.h5"]);
    assert!(text(&out.stderr).contains("removed"), "the removal is said: {}", text(&out.stderr));
}

#[test]
fn a_run_into_another_scenes_directory_is_refused_unless_overwrite_is_given() {
    let dir = TempDir::new("other-scene");
    let out_dir = dir.0.to_str().unwrap();
    let run = |scene: &str, extra: &[&str]| {
        let args = ["run", scene, "--backend", "cpu", "--steps", "2", "--out", out_dir];
        plumesph(&[&args[..], extra].concat())
    };
    let out = run("cases/taylor_green_2d.toml", &[]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let made = snapshots_in(&dir.0);

    let out = run("cases/hydrostatic_2d.toml", &[]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success(), "a run of another scene replaced this one's snapshots");
    assert!(stderr.contains("taylor_green_2d.toml") && stderr.contains("--overwrite"), "{stderr}");
    assert_eq!(snapshots_in(&dir.0), made, "the refused run touched the directory");

    // The same scene file, edited elsewhere, is the same scene: rerunning it replaces its own run.
    let edited = dir.0.join("edited");
    std::fs::create_dir_all(&edited).unwrap();
    let text_of = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml"));
    std::fs::write(edited.join("taylor_green_2d.toml"), text_of.unwrap()).unwrap();
    let out = run(edited.join("taylor_green_2d.toml").to_str().unwrap(), &[]);
    assert!(out.status.success(), "{}", text(&out.stderr));

    let out = run("cases/hydrostatic_2d.toml", &["--overwrite"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let last = plumesph(&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--steps", "1", "--out", out_dir]);
    assert!(
        !last.status.success() && text(&last.stderr).contains("hydrostatic_2d.toml"),
        "the directory now belongs to the overwriting scene: {}",
        text(&last.stderr)
    );
}

#[test]
fn a_restart_to_a_time_before_its_snapshot_is_refused() {
    let dir = TempDir::new("restart-early");
    let out_dir = dir.0.to_str().unwrap();
    let out = plumesph(&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--until", "0.02", "--out", out_dir]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let last = dir.0.join(snapshots_in(&dir.0).pop().unwrap());
    let cont = dir.0.join("cont");
    let args = ["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--until", "0.01", "--restart"];
    let out = plumesph(&[&args[..], &[last.to_str().unwrap(), "--out", cont.to_str().unwrap()]].concat());
    let stderr = text(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--until 0.01 is before the start"), "{stderr}");
}

/// The end time's rounding slack is relative: a run in small units still takes its steps (an absolute
/// 1e-12 ended this one, whose end is a fifth of that, before its first step).
#[test]
fn a_run_to_a_tiny_end_time_takes_its_step() {
    let dir = TempDir::new("tiny-end");
    let out_dir = dir.0.to_str().unwrap();
    let out =
        plumesph(&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--until", "2e-13", "--out", out_dir]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(snapshots_in(&dir.0).last().map(String::as_str), Some("snap_00000001.h5"), "{}", text(&out.stdout));
}

#[test]
fn commands_refuse_scenes_and_settings_they_cannot_use() {
    let dir = TempDir::new("refusals");
    let sweep = dir.0.join("jet_on_taylor_green.toml");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml");
    std::fs::write(&sweep, format!("scene = {:?}\nstudy = \"jet\"\n", scene.to_str().unwrap())).unwrap();
    // An end time a scene's time.end would be refused for is refused from a sweep or --until too.
    let far = dir.0.join("until_far.toml");
    std::fs::write(&far, format!("scene = {:?}\nstudy = \"taylor_green\"\nuntil = 1e9\n", scene.to_str().unwrap()))
        .unwrap();
    let out = dir.0.join("out");
    let out = out.to_str().unwrap();
    let tg = "cases/taylor_green_2d.toml";
    let missing = dir.0.join("no_such_snapshot.h5");
    let missing = missing.to_str().unwrap();
    let cases: [(&[&str], &str); 11] = [
        (&["sweep", sweep.to_str().unwrap()], "`study` = \"jet\" needs a jet scene"),
        (&["sweep", far.to_str().unwrap()], "until 1e9:"),
        (&["verify-taylor-green", "cases/plume_2d_quick.toml", "--particles", "16"], "needs a Taylor-Green scene"),
        // 2.1e9 particles (just under the index limit): about 1 TB in f64.
        (&["verify-taylor-green", tg, "--particles", "46000"], "lower --particles"),
        (&["compare", tg, "--steps", "0"], "--steps 0: give at least 1"),
        (&["run", tg, "--backend", "cpu", "--steps", "0", "--out", out], "--steps 0: give at least 1"),
        (&["run", tg, "--backend", "cpu", "--until", "1e10", "--out", out], "more than 1e10"),
        (&["run", tg, "--backend", "cpu", "--until", "1e5", "--out", out], "snapshots"),
        (&["run", tg, "--backend", "cpu", "--adapter", "llvmpipe", "--out", out], "--backend cpu runs no GPU"),
        // Refused before the adapters are probed (no --backend: auto would look for a GPU first).
        (&["run", tg, "--restart", missing, "--out", out], "no such file; give a snapshot"),
        (&["run", tg, "--restart", dir.0.to_str().unwrap(), "--out", out], "is a directory; give a snapshot"),
    ];
    for (args, expected) in cases {
        let out = plumesph(args);
        let stderr = text(&out.stderr);
        assert!(!out.status.success() && stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    assert!(!Path::new(out).exists(), "a refused run wrote {out}");
}

#[test]
fn probing_the_adapters_on_a_headless_machine_prints_no_error() {
    // The Vulkan loader's Wayland probe said "error: XDG_RUNTIME_DIR is invalid or not set" twice
    // before every command that looks for a GPU, on any machine without a desktop session.
    let out = Command::new(env!("CARGO_BIN_EXE_plumesph"))
        .arg("adapters")
        .env_remove("XDG_RUNTIME_DIR")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cannot start plumesph");
    let stderr = text(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR") && !stderr.contains("error"), "{stderr}");
}

/// A child process killed when the test ends, so that a failing assertion leaves no run behind.
struct KilledOnDrop(std::process::Child);

impl Drop for KilledOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Two runs given the same `--out` at once: the second is refused at once, naming the first's pid, and
/// touches nothing of the first run's; a run killed with SIGKILL leaves the directory free.
#[test]
fn a_second_run_into_a_directory_in_use_is_refused_and_a_killed_run_leaves_it_free() {
    let dir = TempDir::new("in-use");
    let out_dir = dir.0.to_str().unwrap();
    let args = ["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--out", out_dir];
    let mut first = KilledOnDrop(
        Command::new(env!("CARGO_BIN_EXE_plumesph"))
            .args(args)
            .args(["--until", "1000"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("cannot start plumesph"),
    );
    // Running: its first snapshots are written.
    let started = std::time::Instant::now();
    while snapshots_in(&dir.0).len() < 2 {
        assert!(started.elapsed().as_secs() < 120, "the first run wrote no snapshots");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let second = plumesph(&[&args[..], &["--until", "0.01"]].concat());
    let stderr = text(&second.stderr);
    assert!(!second.status.success(), "the second run was let in: {stderr}");
    let holder = format!("in use by another plumesph run (pid {})", first.0.id());
    assert!(stderr.contains(&holder), "{stderr}");
    first.0.kill().unwrap();
    first.0.wait().unwrap();
    // The first run's series lists only snapshots that exist: the second removed none of them.
    let series = std::fs::read_to_string(dir.0.join("series.xdmf")).unwrap();
    // Its data items read `snap_NNNNNNNN.h5:/field`.
    let files: Vec<&str> =
        series.split('>').filter_map(|s| s.split(":/").next().filter(|f| f.ends_with(".h5"))).collect();
    assert!(!files.is_empty(), "{series}");
    for name in files {
        assert!(dir.0.join(name).is_file(), "series.xdmf lists {name}, which is gone");
    }
    // Killed, the first run holds nothing: the next run goes ahead.
    let third = plumesph(&[&args[..], &["--until", "0.01"]].concat());
    assert!(third.status.success(), "{}", text(&third.stderr));
}

/// The earlier run in a directory is recognised by its scene's content, not its file name: another
/// scene under the same file name is refused, an edit of the same scene is not.
#[test]
fn a_directory_is_claimed_by_the_scene_it_holds_not_by_the_file_name() {
    let dir = TempDir::new("claimed");
    let out_dir = dir.0.join("out");
    let out_dir = out_dir.to_str().unwrap();
    let tg = plumesph(&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--until", "0.01", "--out", out_dir]);
    assert!(tg.status.success(), "{}", text(&tg.stderr));
    // A jet under the Taylor-Green's file name.
    let other = dir.0.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let jet = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/jet_2d_quick.toml")).unwrap();
    let impostor = other.join("taylor_green_2d.toml");
    std::fs::write(&impostor, jet).unwrap();
    let out = plumesph(&["run", impostor.to_str().unwrap(), "--backend", "cpu", "--steps", "1", "--out", out_dir]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success() && stderr.contains("holds the run of"), "{stderr}");
    assert!(stderr.contains("--overwrite"), "{stderr}");
    // The same scene edited (a later end time) reruns into its own directory.
    let tg_text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    let edited = other.join("taylor_green_2d_edited.toml");
    std::fs::write(&edited, tg_text.replace("[time]", "[time]\n# edited")).unwrap();
    let out = plumesph(&["run", edited.to_str().unwrap(), "--backend", "cpu", "--until", "0.01", "--out", out_dir]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// Odd flags and files are refused for what they are, with numbers a person can read.
#[test]
fn odd_flags_and_restart_files_are_refused_for_what_they_are() {
    let dir = TempDir::new("odd");
    let out_dir = dir.0.join("out");
    let out = out_dir.to_str().unwrap();
    let run = |extra: &[&str]| {
        plumesph(&[&["run", "cases/taylor_green_2d.toml", "--backend", "cpu", "--out", out], extra].concat())
    };
    // Thousands of threads: refused at once (starting them hung), naming the most that make sense.
    let many = run(&["--threads", "100000"]);
    let e = text(&many.stderr);
    assert!(!many.status.success() && e.contains("--threads 100000") && e.contains("give at most"), "{e}");
    // A device or a FIFO is not a missing file.
    let mut not_files = vec![PathBuf::from("/dev/zero")];
    let fifo = dir.0.join("fifo");
    if Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        not_files.push(fifo);
    }
    for path in &not_files {
        let odd = run(&["--restart", path.to_str().unwrap()]);
        let e = text(&odd.stderr);
        assert!(!odd.status.success() && e.contains("is not a regular file") && !e.contains("no such file"), "{e}");
    }
    // An end no run reaches is printed as 1e300, not as its 301 digits.
    let far = run(&["--until", "1e300"]);
    let e = text(&far.stderr);
    assert!(!far.status.success() && e.contains("--until 1e300") && !e.contains("0000000000"), "{e}");
    // A restart past the scene's end without --until names time.end, the end it was given.
    let first = run(&["--until", "0.02"]);
    assert!(first.status.success(), "{}", text(&first.stderr));
    let last = out_dir.join(snapshots_in(&out_dir).last().unwrap());
    let scene =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green_2d.toml")).unwrap();
    let short = dir.0.join("short.toml");
    std::fs::write(&short, scene.replace("end = 1.0", "end = 0.01")).unwrap();
    let again_dir = dir.0.join("again");
    let again = plumesph(&[
        "run",
        short.to_str().unwrap(),
        "--backend",
        "cpu",
        "--restart",
        last.to_str().unwrap(),
        "--out",
        again_dir.to_str().unwrap(),
    ]);
    let e = text(&again.stderr);
    assert!(
        !again.status.success() && e.contains("time.end = 0.01 is before the start") && !e.contains("--until 0.01"),
        "{e}"
    );
}
