// Stages `outlet_transfer` and `outlet` (CPU twin: src/cpu/outlet.rs, where the buffer under the open
// top is explained). Transfer, after `inject`: fluid at or above the buffer's bottom joins the buffer;
// buffer particles below it become fluid, each replaced one buffer depth higher by a new buffer particle
// in a free slot, unless a buffer particle lies within half a spacing of that place already (found
// through the last sort's cells, which the particles still follow). The k-th replacement takes the slot after this step's injections and the id
// next_id + k, where k is the rank of the crossing particle's id among this step's crossings (counted
// over the step's short list of crossings), so slots and ids agree with the CPU twin's whatever order
// the particles are stored in. `main`, after the sort: every buffer particle takes the fluid's
// predicted velocity one smoothing length below the buffer, straight under it (Shepard-normalised), and
// the ambient's density at its height; where that velocity points down, the ambient's scalars (0).
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/kernel.wgsl
//#include common/particle.wgsl
//#include common/ambient.wgsl
//#include common/counters.wgsl

// Whether the particles carry scalars (buoyancy, tracer); without, `scal` is a placeholder.
override SCALARS: bool = false;

struct OutletParams {
    kernel: KernelParams,
    // x: the buffer's bottom, y: its depth, z: the height it samples the fluid at, w: rho0
    layer: vec4<f32>,
    // The ambient's density at rest (common/ambient.wgsl), which the buffer carries
    ambient: vec4<f32>,
    // x: slots, y: vertical axis, z: the crossing list's length
    counts: vec4<u32>,
    // x: 1 / the unit of the mass tallies, y: the squared clearance of a replacement, (dx/2)^2
    tally: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: OutletParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pred: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> kind: array<u32>;
@group(0) @binding(5) var<storage, read_write> id: array<u32>;
// This step's crossings: (id, slot) of each buffer particle that descended out of the buffer.
@group(0) @binding(6) var<storage, read_write> crossing: array<vec2<u32>>;
@group(0) @binding(7) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> scal: array<vec4<f32>>;
@group(0) @binding(9) var<uniform> grid: Grid;
@group(0) @binding(10) var<storage, read> start: array<u32>;

@compute @workgroup_size(64)
fn transfer(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x) {
        return;
    }
    let below = pos[i][params.counts.y] < params.layer.x;
    if (kind[i] == FLUID && !below) {
        kind[i] = OUTLET;
    } else if (kind[i] == OUTLET && below) {
        var x = pos[i];
        x[params.counts.y] = x[params.counts.y] + params.layer.y;
        if (look_around(x, NEAREST_BUFFER).w > 0.0) {
            kind[i] = FLUID;
            return;
        }
        let k = atomicAdd(&counters[CROSSINGS], 1u);
        if (k < params.counts.z) {
            crossing[k] = vec2<u32>(id[i], i);
        }
    }
}

// The two lookups of the buffer over the particles near x, in one neighbour loop. NEAREST_BUFFER:
// w = 1 as soon as a buffer particle lies within the clearance of x (one at or above the bottom that is
// fluid or buffer, which the transfer's kind changes leave as it is: they happen at and below the
// bottom). FLUID_VELOCITY: the fluid's kernel-weighted predicted velocity (xyz) and the weight (w).
const NEAREST_BUFFER: u32 = 0u;
const FLUID_VELOCITY: u32 = 1u;

fn look_around(x: vec4<f32>, mode: u32) -> vec4<f32> {
    let v = params.counts.y;
    let c = cell_coords(grid, x);
    var sum = vec4<f32>(0.0);
    for (var oz = -REACH; oz <= REACH; oz = oz + 1) {
        let nz = neighbour_axis(grid, c.z, oz, 2u);
        if (nz.x < 0.0) { continue; }
        for (var oy = -REACH; oy <= REACH; oy = oy + 1) {
            let ny = neighbour_axis(grid, c.y, oy, 1u);
            if (ny.x < 0.0) { continue; }
            let row = cell_linear(grid, vec3<u32>(0u, u32(ny.x), u32(nz.x)));
            for (var part = 0u; part < 3u; part = part + 1u) {
                let run = row_run(grid, c.x, row, part);
                if (!run.valid) { continue; }
                let xs = x.xyz - vec3<f32>(run.shift, ny.y, nz.y);
                for (var j = start[run.first]; j < start[run.last + 1u]; j = j + 1u) {
                    let r = xs - pos[j].xyz;
                    let r2 = dot(r, r);
                    if (mode == NEAREST_BUFFER) {
                        let buffer = kind[j] == FLUID || kind[j] == OUTLET;
                        if (buffer && pos[j][v] >= params.layer.x && r2 < params.tally.y) {
                            return vec4<f32>(0.0, 0.0, 0.0, 1.0);
                        }
                    } else if (kind[j] == FLUID && r2 < params.kernel.support.x) {
                        let w = kernel_value(params.kernel, sqrt(r2)) * pos[j].w / pred[j].w;
                        sum = sum + vec4<f32>(w * pred[j].xyz, w);
                    }
                }
            }
        }
    }
    return sum;
}

// One invocation per list entry: the entry's rank among this step's crossings, then its replacement.
@compute @workgroup_size(64)
fn spawn(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let e = item_index(wid, nwg, lid);
    let n = atomicLoad(&counters[CROSSINGS]);
    if (e >= min(n, params.counts.z)) {
        return;
    }
    let me = crossing[e];
    var k = 0u;
    for (var f = 0u; f < n; f = f + 1u) {
        k = k + select(0u, 1u, crossing[f].x < me.x);
    }
    let first = atomicLoad(&counters[LIVE]) + atomicLoad(&counters[STEP_INJECTED]);
    let slot = first + k;
    if (slot >= params.counts.x) {
        // The run stops at this step (the host reads NEEDED).
        atomicMax(&counters[NEEDED], first + n);
        return;
    }
    let i = me.y;
    let v = params.counts.y;
    var x = pos[i];
    x[v] = x[v] + params.layer.y;
    pos[slot] = x;
    let u = vec4<f32>(vel[i].xyz, ambient_density(x[v], params.layer.w, params.ambient));
    vel[slot] = u;
    pred[slot] = u;
    kind[slot] = OUTLET;
    id[slot] = atomicLoad(&counters[NEXT_ID]) + k;
    if (SCALARS) {
        scal[slot] = vec4<f32>(0.0);
    }
    kind[i] = FLUID;
    tally_mass(ENTERED_MASS, x.w, params.tally.x);
}

// One invocation, after `spawn`: the step's entries added to the counters, the list emptied.
@compute @workgroup_size(1)
fn tally() {
    let n = atomicLoad(&counters[CROSSINGS]);
    let first = atomicLoad(&counters[LIVE]) + atomicLoad(&counters[STEP_INJECTED]);
    if (n > params.counts.z) {
        // More crossings than the list holds: stop the step as a count overflow.
        atomicMax(&counters[NEEDED], params.counts.x + n);
    } else if (first + n <= params.counts.x) {
        atomicAdd(&counters[NEXT_ID], n);
        atomicAdd(&counters[ENTERED], n);
    }
    atomicStore(&counters[CROSSINGS], 0u);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || kind[i] != OUTLET) {
        return;
    }
    let v = params.counts.y;
    var xs = pos[i];
    xs[v] = params.layer.z;
    let near = look_around(xs, FLUID_VELOCITY);
    let weight = near.w;
    let sum = near.xyz;
    var u = pred[i].xyz;
    if (weight > 0.0) {
        u = sum / weight;
    }
    let rho = ambient_density(pos[i][v], params.layer.w, params.ambient);
    vel[i] = vec4<f32>(u, rho);
    pred[i] = vec4<f32>(u, rho);
    if (SCALARS && u[v] < 0.0) {
        scal[i] = vec4<f32>(0.0);
    }
}
