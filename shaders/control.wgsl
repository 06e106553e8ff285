// Stage `control` (CPU twin: src/cpu/control.rs; the guard on its result: src/step/guard.rs): the
// reductions the time step and the step guard need, and the next time step chosen from them on the
// device, so that a step never waits for the host: max |u|^2 and max |a|^2 over moving (fluid and
// inflow) particles, max density, max |rho/rho0 - 1| over fluid and the lowest index holding it, the
// lowest index of a particle holding a non-finite value, and of a fluid particle outside the guard box
// (Case::guard_box: through the base or a closed side) (0xffffffff if none). `finish` turns the maxima
// into the next step's dt (scene::time_step::DtRule, the CPU's rule) in `clock`, which the next step's
// integration and shifting copy into their parameters; `locate` records the id, position and density
// of the particles the guard would name, so that a step found bad several steps after it ran (the
// host reads the results back asynchronously) is reported as it was. In scenes with a source it also
// sums rho - rho_ambient(z) over the base's top layer of fixed particles and leaves their mean in the
// counters for the next step's inflow buffer (CPU twin: cpu::inject::base_excess). What the host reads
// back per step: src/gpu/control.rs READ_BACK_BYTES.
//#include common/dispatch.wgsl
//#include common/particle.wgsl
//#include common/ambient.wgsl
//#include common/counters.wgsl


struct ControlParams {
    // x: 1 / rho0
    rho0: vec4<f32>,
    // x: particle count, y: number of partial results (workgroups of pass 1), z: vertical axis,
    // w: 1 if the scene has a source (the base's excess is measured)
    counts: vec4<u32>,
    // The guard box fluid must stay in.
    box_lo: vec4<f32>,
    box_hi: vec4<f32>,
    // x: lowest height of the base's top layer, y: rho0
    layer: vec4<f32>,
    // The ambient's density law (common/ambient.wgsl).
    ambient: vec4<f32>,
    // The time-step rule (scene::time_step::DtRule): x: cfl h, y: c0, z: h, w: the Tait sound speed's
    // exponent (gamma - 1)/2 (0: a constant sound speed)
    rule: vec4<f32>,
    // The limits that do not depend on the flow: x: viscous, y: density diffusion, z: buoyancy,
    // w: sponge (3e38 where the scene has none)
    limits: vec4<f32>,
    // x: the scene's fixed time step (time.dt), y: 1 if it has one
    fixed: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: ControlParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> kind: array<u32>;
// Per workgroup of pass 1: [2 k] the maxima, [2 k + 1] xy the base layer's sum of excess and count.
@group(0) @binding(5) var<storage, read_write> partial: array<vec4<f32>>;
// [0] lowest non-finite particle index, [1] lowest index of fluid outside the guard box, set with
// atomicMin; the host resets both to 0xffffffff.
@group(0) @binding(6) var<storage, read_write> bad: array<atomic<u32>>;
@group(0) @binding(7) var<storage, read_write> result: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> counters: array<atomic<u32>>;
// The next step's x: dt / 2, y: dt, z: max |u| (the shifting's speed), w: the limit that set dt
// (LIMIT_*, as a float).
@group(0) @binding(9) var<storage, read_write> clock: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read> id: array<u32>;
// Per workgroup of pass 1: the lowest index of its largest density deviation.
@group(0) @binding(11) var<storage, read_write> partial_slot: array<u32>;
// The particles the guard may name: [2 k] position (xyz) and density (w) as bits, [2 k + 1] x: id,
// y: index (0xffffffff: none), for k = 0 the non-finite one, 1 the one outside the box, 2 the largest
// density deviation.
@group(0) @binding(12) var<storage, read_write> found: array<vec4<u32>>;

var<workgroup> maxima: array<vec4<f32>, 256>;
var<workgroup> sums: array<vec2<f32>, 256>;
var<workgroup> slots: array<u32, 256>;

const NONE: u32 = 0xffffffffu;

fn finite(v: vec4<f32>) -> bool {
    let e = bitcast<vec4<u32>>(v) & vec4<u32>(0x7f800000u);
    return all(e != vec4<u32>(0x7f800000u));
}

// Whether (deviation a at index i) goes before (b at j) as the largest: the larger, the lower index on a tie.
fn first_largest(a: f32, i: u32, b: f32, j: u32) -> bool {
    return a > b || (a == b && i < j);
}

fn reduce_in_workgroup(lid: u32) {
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        workgroupBarrier();
        if (lid < stride) {
            let other = lid + stride;
            if (first_largest(maxima[other].w, slots[other], maxima[lid].w, slots[lid])) {
                slots[lid] = slots[other];
            }
            maxima[lid] = max(maxima[lid], maxima[other]);
            sums[lid] = sums[lid] + sums[lid + stride];
        }
    }
    workgroupBarrier();
}

@compute @workgroup_size(256)
fn partials(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_index) lid: u32) {
    let block = linear_workgroup(wid, nwg);
    let i = block * 256u + lid;
    var m = vec4<f32>(0.0);
    var excess = vec2<f32>(0.0);
    var slot = NONE;
    if (i < params.counts.x && kind[i] != FREE) {
        let v = vel[i];
        let a = acc[i];
        if (!(finite(v) && finite(a) && finite(pos[i]))) {
            atomicMin(&bad[0], i);
        }
        m.z = v.w;
        // Inflow particles move too: their speed enters the acoustic limit.
        if (kind[i] != FIXED) {
            m.x = dot(v.xyz, v.xyz);
            m.y = dot(a.xyz, a.xyz);
        }
        if (kind[i] == FLUID) {
            let x = pos[i].xyz;
            if (any(x < params.box_lo.xyz) || any(x > params.box_hi.xyz)) {
                atomicMin(&bad[1], i);
            }
            m.w = abs(v.w * params.rho0.x - 1.0);
            slot = i;
        }
        let z = pos[i][params.counts.z];
        if (params.counts.w != 0u && kind[i] == FIXED && z >= params.layer.x) {
            excess = vec2<f32>(v.w - ambient_density(z, params.layer.y, params.ambient), 1.0);
        }
    }
    maxima[lid] = m;
    sums[lid] = excess;
    slots[lid] = slot;
    reduce_in_workgroup(lid);
    if (lid == 0u) {
        partial[2u * block] = maxima[0];
        partial[2u * block + 1u] = vec4<f32>(sums[0], 0.0, 0.0);
        partial_slot[block] = slots[0];
    }
}

// The stable time step for the maxima and the limit that sets it (CPU twin:
// scene::time_step::DtRule::dt, in the same order of test).
fn stable_dt(max_speed: f32, max_accel: f32, max_density: f32) -> vec2<f32> {
    if (params.fixed.y != 0.0) {
        return vec2<f32>(params.fixed.x, f32(LIMIT_FIXED));
    }
    let c0 = params.rule.y;
    var c = c0;
    let ratio = max_density * params.rho0.x;
    if (params.rule.w != 0.0 && ratio > 0.0) {
        c = max(c0 * pow(ratio, params.rule.w), c0);
    }
    var dt = params.rule.x / (c + max_speed);
    var limit = LIMIT_ACOUSTIC;
    if (params.limits.x < dt) { dt = params.limits.x; limit = LIMIT_VISCOUS; }
    if (params.limits.y < dt) { dt = params.limits.y; limit = LIMIT_DENSITY_DIFFUSION; }
    if (max_accel > 0.0) {
        let da = 0.25 * sqrt(params.rule.z / max_accel);
        if (da < dt) { dt = da; limit = LIMIT_FORCE; }
    }
    if (params.limits.z < dt) { dt = params.limits.z; limit = LIMIT_BUOYANCY; }
    if (params.limits.w < dt) { dt = params.limits.w; limit = LIMIT_SPONGE; }
    return vec2<f32>(dt, f32(limit));
}

// The next step's clock from the maxima (speed^2, acceleration^2, density, deviation).
fn write_clock(top: vec4<f32>) {
    let speed = sqrt(top.x);
    let next = stable_dt(speed, sqrt(top.y), top.z);
    clock[0] = vec4<f32>(0.5 * next.x, next.x, speed, next.y);
}

// On one rank of several, after the host has put every rank's maxima into `result` (their maxima):
// the next step's clock as `finish` chooses it for one rank holding them all.
@compute @workgroup_size(1)
fn choose() {
    write_clock(result[0]);
}

@compute @workgroup_size(256)
fn finish(@builtin(local_invocation_index) lid: u32) {
    var m = vec4<f32>(0.0);
    var excess = vec2<f32>(0.0);
    var slot = NONE;
    for (var k = lid; k < params.counts.y; k = k + 256u) {
        let p = partial[2u * k];
        if (first_largest(p.w, partial_slot[k], m.w, slot)) {
            slot = partial_slot[k];
        }
        m = max(m, p);
        excess = excess + partial[2u * k + 1u].xy;
    }
    maxima[lid] = m;
    sums[lid] = excess;
    slots[lid] = slot;
    reduce_in_workgroup(lid);
    if (lid == 0u) {
        let top = maxima[0];
        result[0] = top;
        found[5].y = slots[0];
        write_clock(top);
        if (params.counts.w != 0u) {
            atomicStore(&counters[BASE_EXCESS], bitcast<u32>(sums[0].x / max(sums[0].y, 1.0)));
        }
    }
}

// One invocation, after `finish`: the particles the guard may name, as they are after this step.
@compute @workgroup_size(1)
fn locate() {
    let at = array<u32, 3>(atomicLoad(&bad[0]), atomicLoad(&bad[1]), found[5].y);
    for (var k = 0u; k < 3u; k = k + 1u) {
        let i = at[k];
        if (i < params.counts.x) {
            found[2u * k] = vec4<u32>(bitcast<vec3<u32>>(pos[i].xyz), bitcast<u32>(vel[i].w));
            found[2u * k + 1u] = vec4<u32>(id[i], i, 0u, 0u);
        } else {
            found[2u * k + 1u] = vec4<u32>(0u, NONE, 0u, 0u);
        }
    }
}
