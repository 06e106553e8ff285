//! What a scene's plan holds beside its stages (`step::plan`): the specialised variants of the rates
//! pass (const generics on the CPU, override constants on the GPU) and every per-particle array with
//! its size. `plumesph check --plan` prints it; the CPU memory estimate and the GPU's override
//! constants are taken from here, so the report is what runs.

use crate::scene::Case;
use std::fmt::Write;

/// One per-particle array: `reals` values of the working precision plus `fixed_bytes` of integers.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    pub name: String,
    pub reals: usize,
    pub fixed_bytes: usize,
}

impl Array {
    fn new(name: &str, reals: usize, fixed_bytes: usize) -> Self {
        Array { name: name.to_string(), reals, fixed_bytes }
    }

    pub fn bytes(&self, real_bytes: usize) -> usize {
        self.reals * real_bytes + self.fixed_bytes
    }
}

/// The CPU solver's per-particle arrays (src/cpu/solver.rs) for this scene.
pub fn cpu_arrays(case: &Case) -> Vec<Array> {
    let d = case.dimension;
    let ns = case.scalar_count();
    let mut a = vec![
        // The state and its sorted copy (the counting sort gathers into the copy and swaps).
        Array::new("state: position, velocity, density, mass (+ sorted copy)", 2 * (2 * d + 2), 0),
        Array::new("state: kind u8, id u64 (+ sorted copy)", 0, 2 * 9),
        Array::new("rates: acceleration, density rate", d + 1, 0),
        Array::new("predicted velocity, density (+ sorted copy)", 2 * (d + 1), 0),
        Array::new("neighbour records: position, velocity, density, mass, p/rho^2", 2 * d + 3, 0),
        Array::new("sort: cell key, order (u32)", 0, 8),
    ];
    // The rates pass evaluates each pair once and keeps per-chunk sums (src/cpu/rates.rs): at most
    // twice the particles' records.
    a.push(Array::new(
        "rates pass: pair sums per chunk (density rate, acceleration, scalar rates; up to 2 per particle)",
        2 * (1 + d + ns),
        0,
    ));
    if case.effects.particle_shifting.is_some() {
        a.push(Array::new("shifting gradients: grad C, grad rho, grad u", 2 * d + d * d, 0));
        a.push(Array::new(
            "rates pass: pair sums of the shift's gradients (up to 2 per particle)",
            2 * (2 * d + d * d),
            0,
        ));
    }
    if case.effects.density_diffusion.is_some() {
        a.push(Array::new("density diffusion: rho - rho_H (cell order)", 1, 0));
    }
    if case.effects.gradient_correction.is_some() {
        a.push(Array::new("kernel gradient correction: L (D x D) and the Laplacian's n (cell order)", d * d + 1, 0));
    }
    let names = [(case.effects.buoyancy.is_some(), "buoyancy"), (case.effects.tracer.is_some(), "tracer")];
    for (_, name) in names.iter().filter(|(on, _)| *on) {
        a.push(Array::new(&format!("{name}: value, prediction (+ sorted copies), rate"), 5, 0));
    }
    debug_assert_eq!(ns, names.iter().filter(|(on, _)| *on).count());
    a
}

/// The GPU solver's per-particle buffers (src/gpu/solver.rs): vec4 layouts (shaders/common/particle.wgsl).
pub fn gpu_arrays(case: &Case) -> Vec<Array> {
    let mut a = vec![
        Array::new("pos+mass, vel+rho, acc+drho, pred (vec4 f32)", 0, 64),
        Array::new("kind, id (u32)", 0, 8),
        Array::new("sorted copies of pos, vel, pred, kind, id", 0, 56),
        Array::new("cell key, order, p/rho^2", 0, 12),
    ];
    if case.effects.particle_shifting.is_some() {
        a.push(Array::new("shifting gradients (5 vec4 f32)", 0, 80));
    }
    if case.scalar_count() > 0 {
        a.push(Array::new("scalars + predictions (vec4 f32, + sorted copy), scalar rates (vec2)", 0, 40));
    }
    if case.effects.density_diffusion.is_some() {
        a.push(Array::new("density diffusion: rho - rho_H (f32)", 0, 4));
    }
    if case.effects.gradient_correction.is_some() {
        a.push(Array::new("kernel gradient correction: rows of L (3 vec4 f32)", 0, 48));
    }
    a
}

pub fn bytes_per_particle(arrays: &[Array], real_bytes: usize) -> usize {
    arrays.iter().map(|a| a.bytes(real_bytes)).sum()
}

/// Bytes the CPU solver holds per particle, in reals of `real_bytes` ([`cpu_arrays`]).
pub fn cpu_bytes_per_particle(case: &Case, real_bytes: usize) -> usize {
    bytes_per_particle(&cpu_arrays(case), real_bytes)
}

/// Memory the CPU solver holds for the scene's particles and its cell grid.
pub fn cpu_memory(case: &Case, real_bytes: usize) -> usize {
    case.particle_count() * cpu_bytes_per_particle(case, real_bytes) + 12 * case.cell_count() as usize
}

/// The override constants of shaders/eos.wgsl (it also writes rho - rho_H for density diffusion).
pub fn eos_constants(case: &Case) -> Vec<(&'static str, f64)> {
    vec![("DENSITY_DIFFUSION", if case.effects.density_diffusion.is_some() { 1.0 } else { 0.0 })]
}

/// The widest per-slot GPU array of every scene (a vec4<f32>: position and mass, velocity and density).
pub const GPU_VEC4_BYTES: u64 = 16;

/// The largest single GPU buffer of a run with `slots` particle slots, which the adapter's
/// max_storage_buffer_binding_size must hold: the widest per-slot array (particle shifting's five
/// gradient vec4s, the gradient correction's three, else a vec4) or the cell counts of a large grid.
pub fn gpu_largest_buffer(case: &Case, slots: u64) -> (u64, &'static str) {
    let per_slot = if case.effects.particle_shifting.is_some() {
        (5 * GPU_VEC4_BYTES, "the shifting gradients, 80 B per slot")
    } else if case.effects.gradient_correction.is_some() {
        (3 * GPU_VEC4_BYTES, "the kernel gradient corrections, 48 B per slot")
    } else {
        (GPU_VEC4_BYTES, "a vec4 array, 16 B per slot")
    };
    let cells = (case.cell_count() as u64 + 1) * 4;
    if cells > slots * per_slot.0 { (cells, "the cell counts, 4 B per cell") } else { (slots * per_slot.0, per_slot.1) }
}

/// Why the GPU path cannot run this scene, if it cannot (every effect has its GPU twin now).
pub fn gpu_unsupported(_case: &Case) -> Option<&'static str> {
    None
}

/// The plan as `check --plan` prints it.
pub fn report(case: &Case) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "plan for {}:", case.path.display());
    let _ = writeln!(s, "stages per step:");
    for (i, st) in crate::step::Plan::of(case).describe(case).iter().enumerate() {
        let _ = writeln!(s, "  {}. {st}", i + 1);
    }
    let _ = writeln!(s, "CPU rates pass: {}", super::terms::cpu_variant(case));
    match gpu_unsupported(case) {
        Some(why) => {
            let _ = writeln!(s, "GPU: not available for this scene ({why})");
        }
        None => {
            let constants: Vec<String> =
                super::terms::rates_constants(case).iter().map(|(k, v)| format!("{k}={v}")).collect();
            let _ = writeln!(s, "GPU rates shader overrides: {}", constants.join(", "));
            let periodic = case.periodic.iter().any(|&p| p);
            let _ = writeln!(s, "GPU drift shader overrides: PERIODIC={}", periodic as u8);
            let eos: Vec<String> = eos_constants(case).iter().map(|(k, v)| format!("{k}={v}")).collect();
            let _ = writeln!(s, "GPU eos shader overrides: {}", eos.join(", "));
        }
    }
    let n = case.particle_count();
    let cells = case.cell_count() as usize;
    let mib = |b: usize| b as f64 / 1048576.0;
    let cpu = cpu_arrays(case);
    let _ = writeln!(s, "CPU per-particle arrays (f64 / f32 bytes):");
    for a in &cpu {
        let _ = writeln!(s, "  {:<70} {:>4} / {:>4}", a.name, a.bytes(8), a.bytes(4));
    }
    let (b64, b32) = (bytes_per_particle(&cpu, 8), bytes_per_particle(&cpu, 4));
    let _ = writeln!(
        s,
        "  total {b64} / {b32} B per particle; {n} particles and {cells} cells: {:.1} / {:.1} MiB",
        mib(cpu_memory(case, 8)),
        mib(cpu_memory(case, 4))
    );
    if gpu_unsupported(case).is_none() {
        let gpu = gpu_arrays(case);
        let _ = writeln!(s, "GPU per-particle buffers (bytes):");
        for a in &gpu {
            let _ = writeln!(s, "  {:<70} {:>4}", a.name, a.bytes(4));
        }
        let g = bytes_per_particle(&gpu, 4);
        let slots = case.capacity(n, case.t_end);
        if slots > n {
            let _ = writeln!(
                s,
                "  {slots} slots: {n} particles + {} for injection to t = {} with nothing leaving",
                slots - n,
                case.t_end
            );
        }
        let _ = writeln!(s, "  total {g} B per slot: {:.1} MiB with the grid", mib(slots * g + 12 * cells));
        let (largest, which) = gpu_largest_buffer(case, slots as u64);
        let _ = writeln!(
            s,
            "  largest buffer {:.1} MiB ({which}): the adapter's storage binding limit must hold it (`plumesph adapters` lists each adapter's)",
            mib(largest as usize)
        );
    }
    s
}
