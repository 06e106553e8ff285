// Stage `halo` (CPU twin: src/cpu/domain.rs, `Domain::halo`; host: src/gpu/domain.rs): on one rank of
// several, copies of its particles within the halo's depth of a face go to the neighbouring rank
// whose window holds them, and the neighbours' copies arrive. `mark` flags a particle with a bit per
// neighbour that needs it; `pack` writes the records in one rank's order (the scan numbers slots in
// slot order; the arrivals from lower ranks, which one rank's order puts first, are rotated to the
// front as the sort's `order_key` does); after the exchange, `unpack` puts the copies in the last
// slots, in the order they arrived (`trim` frees them after the step).
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/particle.wgsl
//#include common/counters.wgsl
//#include common/record.wgsl


struct HaloParams {
    // x: slots, y: the first layer of this rank's slab, z: the layer after it, w: the neighbours (0-2)
    counts: vec4<u32>,
    // The neighbours' windows, unwrapped layers [x, y) and [z, w) (src/cpu/domain.rs, `window`)
    windows: vec4<i32>,
    // xy: this step's arrivals from lower ranks, slots [x, y); z: the records `records` holds;
    // w: the copies received
    order: vec4<u32>,
    // `renumber`: the new particles of this step in slots [x, x + y) take ids z higher
    numbering: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: HaloParams;
@group(0) @binding(12) var<storage, read_write> counters: array<atomic<u32>>;

// Whether the window [a, b) holds layer l or, on a periodic axis, an image of it.
fn holds(a: i32, b: i32, l: i32) -> bool {
    let n = grid.window.y;
    let periodic = (grid.counts.z & (1u << grid.counts.w)) != 0u;
    return (l >= a && l < b) || (periodic && ((l - n >= a && l - n < b) || (l + n >= a && l + n < b)));
}

@compute @workgroup_size(64)
fn mark(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x) {
        return;
    }
    var to = 0u;
    if (kind[i] != FREE) {
        // The neighbours' windows reach as deep into this slab as its halo goes (REACH layers, twice
        // that with the gradient correction: src/cpu/domain.rs, `halo_layers`).
        let l = i32(global_layer(grid, pos[i]));
        let w = params.windows;
        if (params.counts.w > 0u && holds(w.x, w.y, l)) {
            to = to | 1u;
        }
        if (params.counts.w > 1u && holds(w.z, w.w, l)) {
            to = to | 2u;
        }
    }
    flags[i] = select(0u, 1u, to != 0u);
    dest[i] = to;
}

@compute @workgroup_size(64)
fn pack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    // A flagged slot is one the scan counts (the flags are not bound here).
    if (i >= params.counts.x || rank[i + 1u] == rank[i]) {
        return;
    }
    // One rank's order: the arrivals from below [a, b), then the slots before them, then the rest.
    let a = params.order.x;
    let b = params.order.y;
    var r = rank[i];
    if (i < a) {
        r = r + (rank[b] - rank[a]);
    } else if (i < b) {
        r = r - rank[a];
    }
    if (r < params.order.z) {
        write_record(r, i, dest[i]);
    }
}

// The copies go into the last slots, which a rank's particles never reach while it has room: a
// copy that would land on one stops the step as a shortage of slots (`NEEDED`).
@compute @workgroup_size(64)
fn unpack(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let k = item_index(wid, nwg, lid);
    let received = params.order.w;
    if (k >= received) {
        return;
    }
    let slot = params.counts.x - received + k;
    if (kind[slot] != FREE) {
        atomicMax(&counters[NEEDED], params.counts.x + received);
        return;
    }
    read_record(k, slot);
}

// The ids this rank gave its new particles of the step (injection or the outlet's entries), which
// lie in the slots after the arrivals, move up by what the lower ranks gave theirs: one rank numbers
// the injections before the outlet's entries (src/gpu/domain.rs).
@compute @workgroup_size(64)
fn renumber(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let k = item_index(wid, nwg, lid);
    let n = params.numbering;
    if (k < n.y) {
        id[n.x + k] = id[n.x + k] + n.z;
    }
}
