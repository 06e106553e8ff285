//! Bad scene input: every broken scene in tests/bad_scenes is refused with an error naming the file,
//! the key and its line; missing, empty and directory paths are refused; and no variant of a
//! shipped scene (a line deleted, a number replaced by -1, 0, 1e308 or nan) makes loading or `check` panic.
//!
//! Each file in tests/bad_scenes starts with `# expect: TEXT` or `# expect: TEXT @ KEY`. The error
//! must contain TEXT, and, where KEY (TEXT when no `@` is given) is written in the file, the line
//! of KEY as `:LINE`.

use plumesph::scene::{Case, SceneError};
use std::panic::catch_unwind;
use std::path::{Path, PathBuf};

fn manifest_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// `Case::load`, with a panic turned into a test failure naming the file.
fn load(path: &Path) -> Result<Case, SceneError> {
    catch_unwind(|| Case::load(path)).unwrap_or_else(|_| panic!("Case::load panicked on {}", path.display()))
}

fn load_err(path: &Path) -> String {
    match load(path) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e.to_string(),
    }
}

/// 1-based line on which the dotted `key` (or a dotted tail of it, e.g. `model` for
/// `effects.viscosity.model`) is written: as `name = ...` inside its table, or as a `[table]` header.
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let mut table = String::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim_start();
        let path = if line.starts_with('#') {
            continue;
        } else if let Some(header) = line.strip_prefix('[') {
            table = header.split(']').next().unwrap_or("").trim().to_string();
            table.clone()
        } else if let Some((name, _)) = line.split_once('=') {
            if table.is_empty() { name.trim().to_string() } else { format!("{table}.{}", name.trim()) }
        } else {
            continue;
        };
        if path == key || path.ends_with(&format!(".{key}")) {
            return Some(i + 1);
        }
    }
    None
}

fn bad_scenes() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(manifest_path("tests/bad_scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 14, "expected the bad scenes in tests/bad_scenes, found {}", files.len());
    files
}

#[test]
fn bad_scenes_are_refused_naming_file_key_and_line() {
    let mut failures = Vec::new();
    for path in bad_scenes() {
        let text = std::fs::read_to_string(&path).unwrap();
        let spec = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect:"))
            .unwrap_or_else(|| panic!("{}: the first line must be `# expect: TEXT [@ KEY]`", path.display()));
        let (expect, key) = match spec.split_once('@') {
            Some((t, k)) => (t.trim(), k.trim()),
            None => (spec.trim(), spec.trim()),
        };
        let msg = load_err(&path);
        let name = path.file_name().unwrap().to_str().unwrap();
        let mut problems = Vec::new();
        if !msg.contains(name) {
            problems.push(format!("does not name the file `{name}`"));
        }
        if !msg.contains(expect) {
            problems.push(format!("does not contain `{expect}`"));
        }
        if let Some(line) = line_of_key(&text, key) {
            if !msg.contains(&format!("{name}:{line}:")) {
                problems.push(format!("does not give line {line} (of `{key}`)"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!("{name}: error {} in: {msg}", problems.join(", ")));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn missing_file_is_refused_naming_it() {
    let path = manifest_path("tests/bad_scenes/no_such_scene.toml");
    let msg = load_err(&path);
    assert!(msg.contains("no_such_scene.toml") && msg.contains("cannot read"), "{msg}");
}

#[test]
fn empty_file_is_refused() {
    let path = std::env::temp_dir().join(format!("plumesph-empty-{}.toml", std::process::id()));
    std::fs::write(&path, "").unwrap();
    let msg = load_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(msg.contains("plumesph-empty-") && msg.contains("missing field"), "{msg}");
}

#[test]
fn directory_is_refused() {
    let path = manifest_path("tests/bad_scenes");
    let msg = load_err(&path);
    assert!(msg.contains("bad_scenes") && msg.contains("is a directory"), "{msg}");
}

#[test]
fn a_device_is_refused_without_reading_it() {
    // /dev/zero never ends: reading it would fill the memory.
    let msg = load_err(Path::new("/dev/zero"));
    assert!(msg.contains("/dev/zero") && msg.contains("not a regular file"), "{msg}");
}

#[test]
fn a_byte_order_mark_is_read_past() {
    // Editors on Windows start UTF-8 files with U+FEFF; it is not part of the first key.
    let path = std::env::temp_dir().join(format!("plumesph-bom-{}.toml", std::process::id()));
    let scene = std::fs::read_to_string(manifest_path("cases/taylor_green_2d.toml")).unwrap();
    std::fs::write(&path, format!("\u{feff}{scene}")).unwrap();
    let loaded = load(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(loaded.is_ok(), "{}", loaded.unwrap_err());
}

#[test]
fn text_that_is_not_utf8_is_refused_naming_its_line() {
    let path = std::env::temp_dir().join(format!("plumesph-latin1-{}.toml", std::process::id()));
    std::fs::write(&path, b"dimension = 2\n# caf\xe9\n").unwrap();
    let msg = load_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(msg.contains("not UTF-8") && msg.contains("line 2"), "{msg}");
}

/// Byte ranges of the numeric literals in a `key = value` line (none in comments or strings).
fn numbers(line: &str) -> Vec<(usize, usize)> {
    let Some(eq) = line.find('=') else { return vec![] };
    if line.trim_start().starts_with('#') {
        return vec![];
    }
    let end = line.find('#').unwrap_or(line.len());
    let value = &line[..end];
    if value.contains('"') {
        return vec![];
    }
    let b = value.as_bytes();
    let mut out = Vec::new();
    let mut i = eq + 1;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len()
                && (b[j].is_ascii_digit()
                    || b[j] == b'.'
                    || b[j] == b'e'
                    || b[j] == b'E'
                    || ((b[j] == b'-' || b[j] == b'+') && matches!(b[j - 1], b'e' | b'E')))
            {
                j += 1;
            }
            out.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// What a loaded variant implies, where that is plainly unusable: a particle count that disagrees
/// with the box and spacing, or a start time step that is not a finite number > 0.
fn implausible(case: &Case) -> Option<String> {
    let boxed: f64 =
        (0..case.dimension).map(|k| ((case.fill_hi[k] - case.fill_lo[k]) / case.dx + 1e-9).floor()).product();
    let (u, a) = case.initial_scales();
    let (dt, _) = case.stable_dt(u, a, case.rho0);
    if boxed != case.fluid_count() as f64 {
        Some(format!("{} fluid particles, but the fill box holds {boxed:e}", case.fluid_count()))
    } else if !(dt.is_finite() && dt > 0.0) {
        Some(format!("start time step {dt:e}"))
    } else {
        None
    }
}

/// The scene with each line deleted in turn, and with each number replaced by -1, 0, 1e308 and nan.
fn variants(text: &str) -> Vec<(String, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let mut deleted = lines.clone();
        deleted.remove(i);
        out.push((format!("line {} deleted", i + 1), deleted.join("\n")));
        for (a, b) in numbers(line) {
            for replacement in ["-1", "0", "1e308", "nan"] {
                let new_line = format!("{}{replacement}{}", &line[..a], &line[b..]);
                let mut changed = lines.clone();
                changed[i] = &new_line;
                out.push((format!("line {}: `{}`", i + 1, new_line.trim()), changed.join("\n")));
            }
        }
    }
    out
}

#[test]
fn variants_of_the_shipped_scenes_never_panic() {
    for name in ["taylor_green_2d.toml", "hydrostatic_2d.toml"] {
        let path = manifest_path(&format!("cases/{name}"));
        let variants = variants(&std::fs::read_to_string(&path).unwrap());
        assert!(variants.len() > 100, "{name}: only {} variants", variants.len());
        let (mut accepted, mut panicked, mut implausible_ok) = (0, Vec::new(), Vec::new());
        for (what, variant) in &variants {
            let outcome = catch_unwind(|| {
                Case::from_text(&path, variant)
                    .map(|case| (implausible(&case), plumesph::commands::check::report(&case)))
            });
            match outcome {
                Err(_) => panicked.push(what.clone()),
                Ok(Err(e)) => assert!(e.to_string().contains(name), "{name}, {what}: {e}"),
                Ok(Ok((suspect, _))) => {
                    accepted += 1;
                    if let Some(why) = suspect {
                        implausible_ok.push(format!("{what}: {why}"));
                    }
                }
            }
        }
        println!("{name}: {} variants, {accepted} accepted", variants.len());
        assert!(panicked.is_empty(), "{name}: panicked on:\n{}", panicked.join("\n"));
        assert!(implausible_ok.is_empty(), "{name}: accepted but unusable:\n{}", implausible_ok.join("\n"));
    }
}

/// f32 (the GPU's precision) resolves positions to 1.2e-7 of their distance from the origin: a domain
/// far from it, or steps that move the flow by less than a few of those units, are refused for f32
/// before any particle is made, and run in f64.
#[test]
fn f32_refuses_domains_and_steps_it_cannot_resolve() {
    use plumesph::scene::override_key;
    let variant = |name: &str, overrides: &[(&str, toml::Value)]| {
        let path = manifest_path(&format!("cases/{name}"));
        let mut text = std::fs::read_to_string(&path).unwrap();
        for (key, value) in overrides {
            text = override_key(&text, key, value.clone()).unwrap();
        }
        Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"))
    };
    let floats = |v: &[f64]| toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect());
    // dx = 0.02 at 1e5 from the origin: f32 steps of 0.012 m, 0.6 dx.
    let far = variant(
        "taylor_green_2d.toml",
        &[("domain.max", floats(&[1e5 + 1.0, 1e5 + 1.0])), ("domain.min", floats(&[1e5, 1e5]))],
    );
    let err = far.check_precision(4).expect_err("f32 cannot resolve dx = 0.02 at 1e5");
    assert!(err.contains("from the origin") && err.contains("domain"), "{err}");
    assert!(far.check_precision(8).is_ok());
    // Mach 1e-4: c0 = 1e4, a step of 4e-7 moves the jet by 4e-7 m, near 3 m where f32 resolves 3.6e-7.
    let slow = variant("jet_2d_quick.toml", &[("fluid.mach", toml::Value::Float(1e-4))]);
    let err = format!("{:#}", plumesph::run::make_solver::<f32, 2>(&slow, None).err().expect("f32 accepted"));
    assert!(err.contains("third of that motion") && err.contains("fluid.mach"), "{err}");
    assert!(slow.check_precision(8).is_ok());
    let shipped = variant("jet_2d_quick.toml", &[("fluid.mach", toml::Value::Float(0.1))]);
    assert!(shipped.check_precision(4).is_ok(), "the shipped Mach 0.1 jet runs in f32");
    for item in std::fs::read_dir(manifest_path("cases")).unwrap() {
        let path = item.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let case = Case::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(case.check_precision(4).is_ok(), "{}: {:?}", path.display(), case.check_precision(4));
        }
    }
}

/// A refusal echoes a huge or tiny number as the user would write it (1e30), not as thirty digits.
#[test]
fn refusals_show_extreme_numbers_with_an_exponent() {
    let path = manifest_path("cases/jet_2d_quick.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    for (key, value, shown) in [("source.velocity", 1e30, "is 1e30"), ("particles.h_over_dx", 1e-9, "is 1e-9")] {
        let text = plumesph::scene::override_key(&text, key, toml::Value::Float(value)).unwrap();
        let err = Case::from_text(&path, &text).err().unwrap_or_else(|| panic!("{key} = {value} accepted")).to_string();
        assert!(err.contains(shown) && !err.contains("0000000"), "{err}");
    }
}
