// The run's counters, kept on the GPU (CPU side: src/gpu/inject.rs, same places) and read back with
// the step's control reduction. A shader that includes this module declares `counters` as
// array<atomic<u32>>.
const NEXT_ID: u32 = 0u;
const INJECTED: u32 = 1u;
const REMOVED: u32 = 2u;
// Particles (the slots before the first free one) after the last sort.
const LIVE: u32 = 3u;
// Slots a step needed when they exceeded the capacity (0: never).
const NEEDED: u32 = 4u;
// Mass injected and removed since t = 0, in units of 2^-20 of the largest initial particle mass, as
// 64-bit integers (low word, then high word): exact sums whatever the order, to 2^-21 of a particle's
// mass each (f32 has no atomic add).
const INJECTED_MASS: u32 = 5u;
const REMOVED_MASS: u32 = 7u;
// The base's excess density over the ambient's at rest (f32 bits), which the inflow buffer adds:
// written by stage `control` at the end of each step (CPU twin: cpu::inject::base_excess), read by the
// next step's `inject`.
const BASE_EXCESS: u32 = 9u;
// This step's injections, for the outlet's replacements that take the slots after them.
const STEP_INJECTED: u32 = 10u;
// Particles that entered through the outlet and their mass (64-bit, as above), and the step's
// crossings out of the outlet's bottom (shaders/outlet.wgsl).
const ENTERED: u32 = 11u;
const ENTERED_MASS: u32 = 12u;
const CROSSINGS: u32 = 14u;

// Adds mass m, in units of 1/inv_unit, to the 64-bit tally at word `at`.
fn tally_mass(at: u32, m: f32, inv_unit: f32) {
    let q = u32(round(m * inv_unit));
    let old = atomicAdd(&counters[at], q);
    if (old > 0xffffffffu - q) {
        atomicAdd(&counters[at + 1u], 1u);
    }
}
