// Stage `trim` (CPU twin: src/cpu/solver.rs, `Solver::trim`; host: src/gpu/domain.rs): on one rank of
// several, the halo's copies are dropped after the step. The window's cells are stored with the
// rank's own first (common/grid.wgsl), so after the sort its own particles fill slots [0, own), own =
// start[own cells]; `main` frees the slots after them and `starts` empties the halo's cells.
//#include common/dispatch.wgsl
//#include common/particle.wgsl
//#include common/counters.wgsl

struct TrimParams {
    // x: slots, y: this rank's own cells (the first ones), z: the window's cells
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: TrimParams;
@group(0) @binding(1) var<storage, read_write> kind: array<u32>;
@group(0) @binding(2) var<storage, read_write> start: array<u32>;
@group(0) @binding(3) var<storage, read_write> counters: array<atomic<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    let own = start[params.counts.y];
    if (i == 0u) {
        atomicStore(&counters[LIVE], own);
    }
    if (i >= own && i < params.counts.x) {
        kind[i] = FREE;
    }
}

// After `main`: the halo's cells and the free slots' sentinel start where this rank's particles end.
@compute @workgroup_size(64)
fn starts(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let c = params.counts.y + 1u + item_index(wid, nwg, lid);
    if (c <= params.counts.z) {
        start[c] = start[params.counts.y];
    }
}
