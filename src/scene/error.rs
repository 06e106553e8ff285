//! Scene errors, and how a message writes a user's number.

use std::fmt;
use std::path::PathBuf;

/// A scene error: the file, the line, the key, what is wrong and what would be valid.
#[derive(Debug, Clone)]
pub struct SceneError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub key: String,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": `{}`: {}", self.key, self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// A user's number in a message: as written for everyday magnitudes, with an exponent beyond them
/// (1e30, not thirty-one digits), and a `{:.N}` precision kept either way.
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        let everyday = v == 0.0 || !v.is_finite() || (1e-4..1e7).contains(&v.abs());
        match (everyday, f.precision()) {
            (true, Some(p)) => write!(f, "{v:.p$}"),
            (true, None) => write!(f, "{v}"),
            (false, Some(p)) => write!(f, "{v:.p$e}"),
            (false, None) => write!(f, "{v:e}"),
        }
    }
}
