// Stage `migrate` (CPU twin: src/cpu/domain.rs, `Domain::migrate`; host: src/gpu/domain.rs): on one
// rank of several, the particles that crossed a face of its slab go to the rank whose slab holds
// them. `mark` flags them with their destination; the flags' scan numbers them in slot order, which
// after the last sort is one rank's order; `pack` writes their records for the host to send. After
// the exchange, `free` empties their slots and `unpack` puts the arrivals (lower ranks' first, then
// higher ranks', each in its sender's order) into the slots after the live ones.
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/particle.wgsl
//#include common/record.wgsl


struct MigrateParams {
    // x: slots, y: the first layer of this rank's slab, z: the layer after it, w: ranks
    counts: vec4<u32>,
    // x: the first slot the arrivals take, y: how many arrived, z: the records `records` holds
    arrivals: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: MigrateParams;
// The slabs' first layers, one per rank, then the whole grid's layers.
@group(0) @binding(12) var<storage, read> starts: array<u32>;

fn rank_of(layer: u32) -> u32 {
    var r = 0u;
    while (r + 1u < params.counts.w && starts[r + 1u] <= layer) {
        r = r + 1u;
    }
    return r;
}

@compute @workgroup_size(64)
fn mark(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x) {
        return;
    }
    var leaves = 0u;
    if (kind[i] != FREE) {
        let l = global_layer(grid, pos[i]);
        if (l < params.counts.y || l >= params.counts.z) {
            leaves = 1u;
            dest[i] = rank_of(l);
        }
    }
    flags[i] = leaves;
}

// Records beyond the buffer's are not written: the host sees the total and stops the run, naming the shortage.
@compute @workgroup_size(64)
fn pack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    // A flagged slot is one the scan counts (the flags are not bound here).
    if (i >= params.counts.x || rank[i + 1u] == rank[i] || rank[i] >= params.arrivals.z) {
        return;
    }
    write_record(rank[i], i, dest[i]);
}

@compute @workgroup_size(64)
fn free(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i < params.counts.x && flags[i] != 0u) {
        kind[i] = FREE;
    }
}

// One invocation per record received (the host checked that the slots exist).
@compute @workgroup_size(64)
fn unpack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let k = item_index(wid, nwg, lid);
    if (k >= params.arrivals.y) {
        return;
    }
    read_record(k, params.arrivals.x + k);
}
