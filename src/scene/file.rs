//! Case files: reading one, parsing a scene into a [`Case`] (checked by `validate`), and the scene
//! text with one key set or removed (how tests and sweeps make variants).

use super::spec::SceneSpec;
use super::{Case, SceneError, locate, validate};
use std::path::Path;

impl Case {
    /// Reads the scene file at `path` and checks it (`from_text`).
    pub fn load(path: &Path) -> Result<Case, SceneError> {
        let text = read_case_file(path).map_err(|message| SceneError {
            file: path.to_path_buf(),
            line: None,
            key: String::new(),
            message,
        })?;
        Case::from_text(path, &text)
    }

    /// Parses and checks a scene's `text`, read from `path` (which its errors name).
    pub fn from_text(path: &Path, text: &str) -> Result<Case, SceneError> {
        let spec: SceneSpec = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| locate::line_of_offset(text, s.start));
            let key = line.and_then(|l| locate::key_on_line(text, l)).unwrap_or_default();
            let mut message = plain_type_message(e.message().trim());
            if key == "dimension" {
                message = format!("{message}: give 2 or 3");
            }
            SceneError { file: path.to_path_buf(), line, key, message }
        })?;
        validate::resolve(path, text, spec)
    }
}

/// Case files (scenes, sweeps) are a few kB; anything past this is not one (a device such as
/// /dev/zero would otherwise be read until memory runs out).
const MAX_CASE_FILE_BYTES: u64 = 1 << 20;

/// Reads a case file (a scene or a sweep): a regular file (a FIFO would block, a device never end) of
/// at most MAX_CASE_FILE_BYTES, in UTF-8, a byte-order mark dropped. The error says what to fix.
pub fn read_case_file(path: &Path) -> Result<String, String> {
    use std::io::Read as _;
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read the file: {e}"))?;
    if meta.is_dir() {
        return Err("is a directory; give a .toml case file".into());
    }
    if !meta.is_file() {
        return Err("is not a regular file (a device, FIFO or socket); give a .toml case file".into());
    }
    if meta.len() > MAX_CASE_FILE_BYTES {
        return Err(format!("is {} bytes, more than a case file's {MAX_CASE_FILE_BYTES}: not a case file", meta.len()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_CASE_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| format!("cannot read the file: {e}"))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        format!("is not UTF-8 text: line {line} holds a byte that is not (at byte {at}); save the file as UTF-8")
    })?;
    Ok(text.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(text))
}

/// Serde's type names in TOML errors ("expected usize"), said as a scene's author would: the kind of
/// value the key takes.
fn plain_type_message(message: &str) -> String {
    const PLAIN: [(&str, &str); 9] = [
        // An enum (kernel, equation_of_state, profile) given a number.
        ("wanted string or table", "expected one of its names in quotes, e.g. kernel = \"wendland_c2\""),
        ("expected usize", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected u64", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected u32", "expected a whole number >= 0 (no decimal point, no quotes)"),
        ("expected i64", "expected a whole number (no decimal point, no quotes)"),
        ("expected f64", "expected a number"),
        ("expected a boolean", "expected true or false"),
        ("expected a sequence", "expected an array in brackets, e.g. [0.0, 1.0]"),
        ("expected a string", "expected a text in quotes"),
    ];
    let mut m = message.to_string();
    for (serde, plain) in PLAIN {
        m = m.replace(serde, plain);
    }
    // Serde names the struct it wanted ("expected struct EffectsSpec"): a table in the file.
    if let Some(i) = m.find("expected struct ") {
        m.replace_range(i.., "expected a table of settings ([name] with keys under it)");
    }
    m
}

/// The scene text with one key set to a new value (e.g. "particles.spacing" = 0.01): how tests and
/// sweeps make variants of a shipped scene. Comments are not kept.
pub fn override_key(text: &str, key: &str, value: toml::Value) -> Result<String, String> {
    let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let (last, tables) = parts.split_last().ok_or("empty key")?;
    let mut table = &mut root;
    for part in tables {
        table = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{part}` in `{key}` is not a table"))?;
    }
    table.insert(last.to_string(), value);
    toml::to_string(&root).map_err(|e| e.to_string())
}

/// The scene text without one key or table (e.g. "effects.particle_shifting").
pub fn remove_key(text: &str, key: &str) -> Result<String, String> {
    let mut root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let (last, tables) = parts.split_last().ok_or("empty key")?;
    let mut table = &mut root;
    for part in tables {
        table = table.get_mut(*part).and_then(|v| v.as_table_mut()).ok_or_else(|| format!("no table `{part}`"))?;
    }
    table.remove(*last).ok_or_else(|| format!("no key `{key}`"))?;
    toml::to_string(&root).map_err(|e| e.to_string())
}
