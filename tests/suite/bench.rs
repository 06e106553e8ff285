//! `plumesph bench` as a user runs it: a small CPU table and its CSV copy, a GPU row with its ratio.

use std::process::{Command, Output};

fn bench(args: &[&str]) -> (Output, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_plumesph")).arg("bench").args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    (out, stdout)
}

/// The data rows of the table (the lines after the separator), split into cells.
fn rows(stdout: &str) -> Vec<Vec<String>> {
    stdout
        .lines()
        .skip_while(|l| !l.starts_with("|---"))
        .skip(1)
        .filter(|l| l.starts_with("| "))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

/// A row's throughput, checked positive and finite.
fn throughput(row: &[String]) -> f64 {
    let rate: f64 = row[4].parse().unwrap();
    assert!(rate.is_finite() && rate > 0.0, "{row:?}");
    rate
}

#[test]
fn cpu_bench_prints_both_precisions_and_writes_the_csv() {
    let csv = std::env::temp_dir().join(format!("plumesph-bench-{}.csv", std::process::id()));
    let args = ["--sizes", "2k", "--dims", "2", "--backend", "cpu", "--steps", "2", "--min-seconds", "0", "--csv"];
    let (_, stdout) = bench(&[&args[..], &[csv.to_str().unwrap()]].concat());
    assert!(stdout.contains("CPU threads") && stdout.contains("command: plumesph bench --sizes 2k"), "{stdout}");
    let rows = rows(&stdout);
    assert_eq!(rows.len(), 2, "{stdout}");
    for (row, backend) in rows.iter().zip(["cpu f64", "cpu f32"]) {
        // 2k in 2-D: 45^2 particles.
        assert_eq!(row[..3], ["2-D", "2025", backend], "{stdout}");
        throughput(row);
        assert!(row[5].parse::<f64>().unwrap() > 100.0, "bytes per particle: {row:?}");
        assert!(row[6].is_empty() && row[7].parse::<usize>().unwrap() >= 2, "{row:?}");
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let _ = std::fs::remove_file(&csv);
    assert_eq!(text.lines().count(), 3, "{text}");
    assert!(text.starts_with("dimension,particles,backend,") && text.contains("\n2-D,2025,cpu f64,"), "{text}");
}

#[test]
fn gpu_bench_row_has_its_ratio_to_the_cpu() {
    let args = ["--sizes", "2k", "--dims", "2", "--precision", "f32", "--steps", "2", "--min-seconds", "0"];
    let (_, stdout) = bench(&args);
    if stdout.contains("GPU adapter: not measured") {
        eprintln!("GPU TEST DID NOT RUN: {stdout}");
        return;
    }
    let rows = rows(&stdout);
    assert_eq!(rows.len(), 2, "{stdout}");
    assert!(rows[0][2] == "cpu f32" && rows[1][2].starts_with("gpu f32 "), "{stdout}");
    let ratio: f64 = rows[1][6].parse().unwrap();
    let expected = throughput(&rows[1]) / throughput(&rows[0]);
    assert!((ratio / expected - 1.0).abs() < 0.05, "ratio {ratio}, throughputs give {expected}: {stdout}");
    // The GPU holds at least its 140 bytes of particle arrays per particle (tests/suite/gpu_run.rs).
    assert!(rows[1][5].parse::<f64>().unwrap() > 140.0, "{stdout}");
}

#[test]
fn bench_refuses_a_bad_size_without_panicking() {
    let out = Command::new(env!("CARGO_BIN_EXE_plumesph")).args(["bench", "--sizes", "lots"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("not a particle count") && !stderr.contains("panicked"));
}

/// The `--stages` tables: (backend line, [(stage, ms/step, share %)]) per measured row.
fn stage_tables(stdout: &str) -> Vec<(String, Vec<(String, f64, f64)>)> {
    let mut tables = Vec::new();
    for block in stdout.split("ms per profiled step").skip(1) {
        let header = stdout[..stdout.find(block).unwrap()].lines().last().unwrap_or("").to_string();
        let stages = block
            .lines()
            .skip_while(|l| !l.starts_with("|---"))
            .skip(1)
            .take_while(|l| l.starts_with("| "))
            .map(|l| {
                let c: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
                (c[0].to_string(), c[1].parse().unwrap(), c[2].trim_end_matches(" %").parse().unwrap())
            })
            .collect();
        tables.push((header, stages));
    }
    tables
}

#[test]
fn stage_times_cover_the_step_and_both_backends_run_the_same_stages() {
    let args = ["--sizes", "2k", "--dims", "2", "--precision", "f32", "--steps", "3", "--min-seconds", "0", "--stages"];
    let (_, stdout) = bench(&args);
    let tables = stage_tables(&stdout);
    let gpu_measured = !stdout.contains("GPU adapter: not measured");
    if !gpu_measured {
        eprintln!("GPU TEST DID NOT RUN (the CPU half still ran): {stdout}");
    }
    assert_eq!(tables.len(), 1 + gpu_measured as usize, "{stdout}");
    // The periodic Taylor-Green bench scene: no source, outlet, buoyancy or shifting.
    let expected = ["kick, drift", "bin", "scan", "scatter", "gather", "eos", "rates", "kick", "control"];
    for (header, stages) in &tables {
        let names: Vec<&str> = stages.iter().map(|s| s.0.as_str()).collect();
        assert_eq!(names, expected, "{header}: {stdout}");
        assert!(stages.iter().all(|s| s.1 >= 0.0 && s.1.is_finite()), "{stdout}");
        // The shares are each stage over the stages' sum: 100 % up to the table's rounding.
        let shares: f64 = stages.iter().map(|s| s.2).sum();
        assert!((shares - 100.0).abs() < 0.1 * stages.len() as f64, "{header}: shares sum to {shares}");
    }
    // On the CPU the neighbour pass is most of the step (78 % at 100 k particles; docs/performance.md).
    let cpu = &tables[0].1;
    let rates = cpu.iter().find(|s| s.0 == "rates").unwrap().1;
    assert!(cpu.iter().all(|s| s.1 <= rates), "the rates pass is not the CPU's largest stage: {stdout}");
}

/// The one-shot device report in its quick form: every part written, each with figures a run gives
/// (positive throughputs of both paths, timed stages, GPU-CPU differences within the twin tests'
/// tolerance of a few steps, a timed stretch of the 3-D plume).
#[test]
fn the_quick_device_report_writes_every_part() {
    if plumesph::gpu::GpuContext::new(None).is_err() {
        return eprintln!("GPU TEST DID NOT RUN: no adapter for the device report");
    }
    let dir = std::env::temp_dir().join(format!("plumesph-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_plumesph"))
        .args(["bench", "--report", dir.to_str().unwrap(), "--quick"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for part in [
        "adapter:",
        "driver:",
        "## Throughput, both paths",
        "## Where a GPU step's time goes",
        "## GPU against CPU f32",
        "## A timed stretch",
    ] {
        assert!(report.contains(part), "report.md lacks {part}:\n{report}");
    }
    let throughput = std::fs::read_to_string(dir.join("throughput.csv")).unwrap();
    let backends: Vec<&str> = throughput.lines().skip(1).map(|l| l.split(',').nth(2).unwrap_or("")).collect();
    assert!(
        backends.iter().any(|b| b.starts_with("cpu")) && backends.iter().any(|b| b.contains("gpu")),
        "{throughput}"
    );
    let stages = std::fs::read_to_string(dir.join("stages.csv")).unwrap();
    assert!(stages.lines().any(|l| l.contains(",rates,")), "{stages}");
    // 3 steps from the same start: the stage walk's bound (tests/suite/gpu_stages.rs), no lost particle.
    let compare = std::fs::read_to_string(dir.join("compare.csv")).unwrap();
    let lines: Vec<&str> = compare.lines().skip(1).collect();
    assert_eq!(lines.len(), 2, "{compare}");
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        let worst = c[2..5].iter().map(|x| x.parse::<f64>().unwrap()).fold(0.0, f64::max);
        assert!(worst < 2e-4 && c[7] == "0", "{line}");
    }
    let plume = std::fs::read_to_string(dir.join("plume.csv")).unwrap();
    let rate: f64 = plume.lines().nth(1).unwrap().split(',').nth(4).unwrap().parse().unwrap();
    assert!(rate.is_finite() && rate > 0.0, "{plume}");
    let _ = std::fs::remove_dir_all(&dir);
}
