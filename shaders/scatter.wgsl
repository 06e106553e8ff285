// Stage `scatter` (CPU twin: src/cpu/scatter.rs, `scatter_order`): the last pass of the counting sort.
// `main`: each particle takes the next free slot of its cell, order[slot] = particle, in the order the
// atomics run, which is the device's. `order_cells`, after it: each cell's run of slots is put back in
// increasing particle order, so the order is stable as the CPU twin's (the same on every device and
// every run: a run repeats itself bit for bit and a restart repeats the uninterrupted run). Cells hold
// a few particles; the free slots' sentinel cell, whose order nothing reads, is left as it is.
// `next` must be zeroed before `main`.
//#include common/dispatch.wgsl

struct ScatterParams {
    // x: particle count, y: the grid's cells (the sentinel after them not counted), zw: on one rank of
    // several, the slots [z, w) of the particles that arrived from lower ranks this step (`migrate`):
    // one rank's array holds them before this rank's own, so a cell lists them first (`order_key`).
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: ScatterParams;
@group(0) @binding(1) var<storage, read> cell: array<u32>;
@group(0) @binding(2) var<storage, read> start: array<u32>;
@group(0) @binding(3) var<storage, read_write> next: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> order: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.n.x) {
        return;
    }
    let c = cell[i];
    order[start[c] + atomicAdd(&next[c], 1u)] = i;
}

// A slot's place in one rank's order: the slots [z, w) of the arrivals from below come first, then
// those before them, then the rest (identity on one rank, where z = w = 0).
fn order_key(i: u32) -> u32 {
    let a = params.n.z;
    let b = params.n.w;
    if (i < a) {
        return i + (b - a);
    }
    if (i < b) {
        return i - a;
    }
    return i;
}

// One invocation per cell: an insertion sort of the cell's slots by `order_key`.
@compute @workgroup_size(64)
fn order_cells(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let c = item_index(wid, nwg, lid);
    if (c >= params.n.y) {
        return;
    }
    let first = start[c];
    let end = start[c + 1u];
    for (var a = first + 1u; a < end; a = a + 1u) {
        let particle = order[a];
        let key = order_key(particle);
        var b = a;
        while (b > first && order_key(order[b - 1u]) > key) {
            order[b] = order[b - 1u];
            b = b - 1u;
        }
        order[b] = particle;
    }
}
