//! The layout of src/: the core's modules form layers, each using only those below it (no import
//! loop), and the commands sit on top. Read from the sources, so a new `use` that breaks the layering
//! fails here with the two modules named.

use std::collections::BTreeMap;
use std::path::Path;

/// The top-level modules from the bottom up. A module may use those before it, never one after.
const LAYERS: &[&str] = &[
    "real", "ranks", "kernel", "output", "scene", "step", "memory", "cpu", "init", "gpu", "run", "analyse", "commands",
];

/// Every `crate::MODULE` a file names, outside comments and its unit tests.
fn uses(source: &str) -> Vec<String> {
    let code: String = source
        .split("#[cfg(test)]")
        .next()
        .unwrap_or("")
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let mut found = Vec::new();
    let mut rest = code.as_str();
    while let Some(at) = rest.find("crate::") {
        rest = &rest[at + 7..];
        let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        found.push(name);
    }
    found
}

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn the_core_is_layered_and_has_no_import_loop() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut edges: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "main" || top == "lib" {
            continue;
        }
        assert!(LAYERS.contains(&top.as_str()), "src/{top} is in no layer: add it to LAYERS where it belongs");
        let level = LAYERS.iter().position(|l| *l == top).unwrap();
        for used in uses(&std::fs::read_to_string(file).unwrap()) {
            if used == top {
                continue;
            }
            let Some(at) = LAYERS.iter().position(|l| *l == used) else { continue };
            assert!(
                at < level,
                "{} uses crate::{used}, a layer above {top}: the core's layers are {LAYERS:?}",
                rel.display()
            );
            edges.entry(top.clone()).or_default().push(used);
        }
    }
    // The layering holds only if the core is really used from the top: the commands reach the solvers.
    assert!(edges.get("commands").is_some_and(|e| e.iter().any(|m| m == "cpu")), "{edges:?}");
}
