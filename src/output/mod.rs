//! Output: HDF5 snapshots with an XDMF sidecar (ParaView opens the series), written so that a crash
//! never leaves a half-written file where a good one was.

pub mod snapshot;
pub mod xdmf;

/// `v` to `digits` significant digits (no exponent), for tables a reader compares by eye.
pub fn significant(v: f64, digits: i32) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let decimals = if v == 0.0 { 0 } else { (digits - 1 - v.abs().log10().floor() as i32).max(0) as usize };
    format!("{v:.decimals$}")
}

/// A named per-particle field of `components` values per particle, stored row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub name: String,
    pub components: usize,
    pub data: Vec<f64>,
}

/// One snapshot: the particle state at a time, precision-independent (f64; an f32 run converts
/// exactly), and the scene text that made it.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub dimension: usize,
    pub time: f64,
    pub step: u64,
    /// The scene file's text, stored so a snapshot says how it was made.
    pub scene: String,
    /// The scene file's name (e.g. `jet_2d.toml`), so a run directory says which scene owns it;
    /// empty in snapshots written before it was stored.
    pub scene_file: String,
    /// Fields in a fixed order: position, velocity, density, pressure, mass, acceleration,
    /// density_rate, then any field an effect adds.
    pub fields: Vec<Field>,
    /// 0 fluid, 1 fixed (base), 2 inflow (the source's buffer).
    pub kind: Vec<u8>,
    pub id: Vec<u64>,
    /// Run counters stored as root attributes (see [`snapshot::COUNTERS`]), e.g. particles injected.
    pub counters: Vec<(String, u64)>,
    /// Where each cell's particles begin in this snapshot's order after the step's sort (and the
    /// count at the end): the next step's outlet transfer looks buffer particles up through them, so
    /// an exact restart of a scene with an outlet needs them. Empty without an outlet.
    pub cell_starts: Vec<u32>,
}

impl Snapshot {
    pub fn len(&self) -> usize {
        self.id.len()
    }

    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    pub fn field(&self, name: &str) -> Option<&Field> {
        self.fields.iter().find(|f| f.name == name)
    }

    pub fn counter(&self, name: &str) -> Option<u64> {
        self.counters.iter().find(|(n, _)| n == name).map(|&(_, v)| v)
    }
}
