//! Memory the machine can give, and the one way every memory refusal is worded (CPU solver state,
//! the GPU's host-side copies, sweeps and benches).

use crate::scene::Case;
use anyhow::Result;

/// Memory the system can give now (MemAvailable), where the system says.
pub fn available_memory() -> Option<usize> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses a scene whose solver state (reals of `real_bytes`) would not fit in the memory the system
/// can give now, before anything is allocated; `fix` says what to change.
pub fn ensure_memory(case: &Case, real_bytes: usize, fix: &str) -> Result<()> {
    let what = format!(
        "{}: the run needs about {{}} ({} particles in {})",
        case.path.display(),
        case.particle_count(),
        if real_bytes == 8 { "f64" } else { "f32" }
    );
    ensure_fits(crate::step::resources::cpu_memory(case, real_bytes), &what, fix)
}

/// Refuses `need` bytes where the system cannot give them now. `what` says what needs them, with `{}`
/// where the size goes; `fix` what to change. Every memory refusal says it this one way.
pub fn ensure_fits(need: usize, what: &str, fix: &str) -> Result<()> {
    if let Some(free) = available_memory() {
        let gib = |b: usize| format!("{:.1} GiB", b as f64 / (1u64 << 30) as f64);
        anyhow::ensure!(
            need < free,
            "{} but only {} is available; {fix}",
            what.replacen("{}", &gib(need), 1),
            gib(free)
        );
    }
    Ok(())
}
