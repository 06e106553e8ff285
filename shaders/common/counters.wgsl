// The run's counters, kept on the GPU (places defined in src/step/layout.rs) and read back with
// the step's control reduction. A shader that includes this module declares `counters` as
// array<atomic<u32>>.
// The places (NEXT_ID, INJECTED, REMOVED, LIVE, NEEDED, INJECTED_MASS, REMOVED_MASS, BASE_EXCESS,
// STEP_INJECTED, ENTERED, ENTERED_MASS, CROSSINGS) are defined once, in src/step/layout.rs
// (`counter`), with what each holds: masses are 64-bit integers (low word, then high word) in units of
// 2^-20 of the largest initial particle mass, exact sums whatever the order (f32 has no atomic add).
//#include common/layout.wgsl

// Adds mass m, in units of 1/inv_unit, to the 64-bit tally at word `at`.
fn tally_mass(at: u32, m: f32, inv_unit: f32) {
    let q = u32(round(m * inv_unit));
    let old = atomicAdd(&counters[at], q);
    if (old > 0xffffffffu - q) {
        atomicAdd(&counters[at + 1u], 1u);
    }
}
