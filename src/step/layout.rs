//! The contracts both backends share, defined once here: the particle kinds, the record of
//! transported scalars, the run's counters and the neighbour search's reach. The WGSL side is
//! generated from these ([`wgsl`], included by the shaders as `common/layout.wgsl`), never copied.

use crate::scene::Case;

/// Fluid particles move; fixed (base) particles take part in density and pressure but never move;
/// inflow particles (the source's buffer in the base) move at the inflow velocity, unaffected by forces,
/// and become fluid as they cross the top of the base.
pub const FLUID: u8 = 0;
pub const FIXED: u8 = 1;
pub const INFLOW: u8 = 2;
/// A particle slot that holds no particle (the GPU path's buffers have a fixed number of slots).
pub const FREE_SLOT: u8 = 3;
/// Outlet particles (the buffer under an open top) move with the fluid's velocity one h below the
/// buffer, unaffected by forces, and carry the ambient's density (`cpu::outlet`).
pub const OUTLET: u8 = 4;

/// The kinds with their WGSL names.
pub const KINDS: [(&str, u8); 5] =
    [("FLUID", FLUID), ("FIXED", FIXED), ("INFLOW", INFLOW), ("FREE", FREE_SLOT), ("OUTLET", OUTLET)];

/// How many cells away a neighbour can be: cells are at least half the kernel's support (h) wide
/// (`cpu::grid`).
pub const REACH: usize = 2;

/// Places in the run's counters (a GPU buffer of u32 words; the CPU solver keeps the same tallies as
/// fields). Masses are 64-bit integers, low word first, in units of `gpu::inject::mass_unit`.
pub mod counter {
    pub const NEXT_ID: usize = 0;
    pub const INJECTED: usize = 1;
    pub const REMOVED: usize = 2;
    /// Particles (the slots before the first free one) after the last sort.
    pub const LIVE: usize = 3;
    /// Slots a step needed when they exceeded the capacity (0: never).
    pub const NEEDED: usize = 4;
    pub const INJECTED_MASS: usize = 5;
    pub const REMOVED_MASS: usize = 7;
    /// The base's excess density over the ambient's (f32 bits), which the inflow buffer adds
    /// (`cpu::inject::base_excess`): written by `control`, read by the next step's `inject`.
    pub const BASE_EXCESS: usize = 9;
    /// This step's injections (the outlet's replacements take the slots after them).
    pub const STEP_INJECTED: usize = 10;
    /// Particles that entered through the outlet and their mass, and the step's crossings out of the
    /// outlet's bottom.
    pub const ENTERED: usize = 11;
    pub const ENTERED_MASS: usize = 12;
    pub const CROSSINGS: usize = 14;
    /// Words in the counters buffer.
    pub const COUNT: usize = 15;

    /// The counters with their WGSL names.
    pub const ALL: [(&str, usize); 13] = [
        ("NEXT_ID", NEXT_ID),
        ("INJECTED", INJECTED),
        ("REMOVED", REMOVED),
        ("LIVE", LIVE),
        ("NEEDED", NEEDED),
        ("INJECTED_MASS", INJECTED_MASS),
        ("REMOVED_MASS", REMOVED_MASS),
        ("BASE_EXCESS", BASE_EXCESS),
        ("STEP_INJECTED", STEP_INJECTED),
        ("ENTERED", ENTERED),
        ("ENTERED_MASS", ENTERED_MASS),
        ("CROSSINGS", CROSSINGS),
        ("COUNTERS", COUNT),
    ];
}

/// Which transported scalars a scene carries, and where each sits in a particle's scalar record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Scalars {
    pub buoyancy: Option<usize>,
    pub tracer: Option<usize>,
}

impl Scalars {
    pub fn new(buoyancy: bool, tracer: bool) -> Self {
        Scalars { buoyancy: buoyancy.then_some(0), tracer: tracer.then_some(buoyancy as usize) }
    }

    pub fn of(case: &Case) -> Self {
        Scalars::new(case.effects.buoyancy.is_some(), case.effects.tracer.is_some())
    }

    pub fn count(&self) -> usize {
        self.buoyancy.is_some() as usize + self.tracer.is_some() as usize
    }
}

/// The codes of the time-step limits as the GPU's control stage writes them (its `clock`).
pub const DT_LIMITS: [(&str, crate::scene::DtLimit); 7] = {
    use crate::scene::DtLimit::*;
    [
        ("LIMIT_ACOUSTIC", Acoustic),
        ("LIMIT_VISCOUS", Viscous),
        ("LIMIT_FORCE", Force),
        ("LIMIT_BUOYANCY", Buoyancy),
        ("LIMIT_SPONGE", Sponge),
        ("LIMIT_DENSITY_DIFFUSION", DensityDiffusion),
        ("LIMIT_FIXED", Fixed),
    ]
};

/// The WGSL module `common/layout.wgsl`: these constants as the shaders see them.
pub fn wgsl() -> String {
    let mut s = String::from("// Generated from src/step/layout.rs (step::layout::wgsl): edit it there.\n");
    for (name, code) in KINDS {
        s.push_str(&format!("const {name}: u32 = {code}u;\n"));
    }
    for (name, at) in counter::ALL {
        s.push_str(&format!("const {name}: u32 = {at}u;\n"));
    }
    for (code, (name, _)) in DT_LIMITS.iter().enumerate() {
        s.push_str(&format!("const {name}: u32 = {code}u;\n"));
    }
    s.push_str(&format!("const REACH: i32 = {REACH};\n"));
    s
}

/// Every name [`wgsl`] defines (no shader may define one of its own).
pub fn wgsl_names() -> Vec<&'static str> {
    KINDS
        .iter()
        .map(|k| k.0)
        .chain(counter::ALL.iter().map(|c| c.0))
        .chain(DT_LIMITS.iter().map(|l| l.0))
        .chain(["REACH"])
        .collect()
}
