// Stages `inject` and `remove` (CPU twin: src/cpu/inject.rs, where the inflow buffer is explained):
// inflow particles that crossed the top of the base become fluid and a replacement appears one buffer
// depth lower; fluid (and outlet particles) at or above the open top is removed. The particle buffers hold a fixed number of
// slots: after the last sort the particles fill slots [0, live) and the free slots follow, so the
// k-th injection of a step takes slot live + k. k is the rank of the crossing particle's inflow id
// among this step's crossings (`mark` flags by id, a scan ranks the flags), so the new ids, the slots
// and the CPU twin's ids agree whatever order the particles are stored in.
//#include common/dispatch.wgsl
//#include common/particle.wgsl
//#include common/ambient.wgsl
//#include common/counters.wgsl

// Whether the particles carry scalars (buoyancy, tracer); without, `scal` is a placeholder.
override SCALARS: bool = false;

struct InjectParams {
    // x: top of the base, y: buffer depth, z: inflow speed, w: rho0 (the densities: `ambient`)
    inflow: vec4<f32>,
    // The scalars injected fluid carries (xy, record order), as scal holds them (zw: predictions).
    scalars: vec4<f32>,
    // x: slots (capacity), y: first inflow id, z: inflow particles, w: vertical axis
    counts: vec4<u32>,
    // x: height of the open top, y: 1 / the unit of the mass tallies
    top: vec4<f32>,
    // The ambient's density at rest (common/ambient.wgsl), which the buffer carries with the base's excess
    ambient: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: InjectParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pred: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> kind: array<u32>;
@group(0) @binding(5) var<storage, read_write> id: array<u32>;
// One flag per inflow particle, by id - first inflow id: 1 if it crossed the base top this step.
@group(0) @binding(6) var<storage, read_write> flags: array<u32>;
// The exclusive scan of flags (inflow particles + 1 values, the last the step's total).
@group(0) @binding(7) var<storage, read> rank: array<u32>;
@group(0) @binding(8) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> scal: array<vec4<f32>>;

// The buffer's density at height z: the ambient's at rest plus the base's excess.
fn buffer_density(z: f32) -> f32 {
    return ambient_density(z, params.inflow.w, params.ambient) + bitcast<f32>(atomicLoad(&counters[BASE_EXCESS]));
}

fn crossed(i: u32) -> bool {
    return kind[i] == INFLOW && pos[i][params.counts.w] >= params.inflow.x;
}

@compute @workgroup_size(64)
fn mark(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || kind[i] != INFLOW) {
        return;
    }
    let c = crossed(i);
    flags[id[i] - params.counts.y] = select(0u, 1u, c);
    if (!c) {
        // The buffer is a pipe at the pressure of the base around it.
        let rho = buffer_density(pos[i][params.counts.w]);
        vel[i].w = rho;
        pred[i].w = rho;
    }
}

// The replacement inflow particle in `slot`: one buffer depth below particle i, with its id.
fn spawn(i: u32, slot: u32) {
    let v = params.counts.w;
    var x = pos[i];
    x[v] = x[v] - params.inflow.y;
    pos[slot] = x;
    var u = vec4<f32>(0.0, 0.0, 0.0, buffer_density(x[v]));
    u[v] = params.inflow.z;
    vel[slot] = u;
    pred[slot] = u;
    kind[slot] = INFLOW;
    id[slot] = id[i];
}

// Only particles in [0, live) can have crossed: the slots this pass fills lie beyond them.
@compute @workgroup_size(64)
fn inject(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    let live = atomicLoad(&counters[LIVE]);
    if (i >= live || !crossed(i)) {
        return;
    }
    let k = rank[id[i] - params.counts.y];
    let slot = live + k;
    if (slot >= params.counts.x) {
        // The run stops at this step (the host reads NEEDED); nothing is half-injected.
        atomicMax(&counters[NEEDED], live + rank[params.counts.z]);
        return;
    }
    spawn(i, slot);
    // The new inflow particle is the mass that enters (the one that crossed goes on as fluid).
    tally_mass(INJECTED_MASS, pos[i].w, params.top.y);
    if (SCALARS) {
        scal[slot] = vec4<f32>(params.scalars.xy, params.scalars.xy);
    }
    kind[i] = FLUID;
    id[i] = atomicLoad(&counters[NEXT_ID]) + k;
}

// One invocation, after `inject`: the step's injections added to the counters.
@compute @workgroup_size(1)
fn tally() {
    let total = rank[params.counts.z];
    let live = atomicLoad(&counters[LIVE]);
    if (live + total <= params.counts.x) {
        atomicAdd(&counters[NEXT_ID], total);
        atomicAdd(&counters[INJECTED], total);
        atomicStore(&counters[STEP_INJECTED], total);
    }
}

// Fluid and outlet particles at or above the open top leave: their slots become free.
@compute @workgroup_size(64)
fn remove(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || (kind[i] != FLUID && kind[i] != OUTLET) || pos[i][params.counts.w] < params.top.x) {
        return;
    }
    kind[i] = FREE;
    atomicAdd(&counters[REMOVED], 1u);
    tally_mass(REMOVED_MASS, pos[i].w, params.top.y);
}
