// Stage `control` (CPU twin: src/cpu/control.rs; the guard on its result: src/step/guard.rs): the reductions the time step
// and the step guard need, so that the host reads back 24 bytes per step (84 with the run's 15
// counters; src/gpu/control.rs READ_BACK_BYTES), never the particles: max |u|^2 and max |a|^2 over moving (fluid and inflow) particles, max density,
// max |rho/rho0 - 1| over fluid, and the lowest index of a particle holding a non-finite value, and of a
// fluid particle outside the guard box (Case::guard_box: through the base or a closed side)
// (0xffffffff if none). In scenes with a source it also sums rho - rho_ambient(z) over the base's top
// layer of fixed particles and leaves their mean in the counters for the next step's inflow buffer
// (CPU twin: cpu::inject::base_excess).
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

var<workgroup> maxima: array<vec4<f32>, 256>;
var<workgroup> sums: array<vec2<f32>, 256>;

fn finite(v: vec4<f32>) -> bool {
    let e = bitcast<vec4<u32>>(v) & vec4<u32>(0x7f800000u);
    return all(e != vec4<u32>(0x7f800000u));
}

fn reduce_in_workgroup(lid: u32) {
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        workgroupBarrier();
        if (lid < stride) {
            maxima[lid] = max(maxima[lid], maxima[lid + stride]);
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
        }
        let z = pos[i][params.counts.z];
        if (params.counts.w != 0u && kind[i] == FIXED && z >= params.layer.x) {
            excess = vec2<f32>(v.w - ambient_density(z, params.layer.y, params.ambient), 1.0);
        }
    }
    maxima[lid] = m;
    sums[lid] = excess;
    reduce_in_workgroup(lid);
    if (lid == 0u) {
        partial[2u * block] = maxima[0];
        partial[2u * block + 1u] = vec4<f32>(sums[0], 0.0, 0.0);
    }
}

@compute @workgroup_size(256)
fn finish(@builtin(local_invocation_index) lid: u32) {
    var m = vec4<f32>(0.0);
    var excess = vec2<f32>(0.0);
    for (var k = lid; k < params.counts.y; k = k + 256u) {
        m = max(m, partial[2u * k]);
        excess = excess + partial[2u * k + 1u].xy;
    }
    maxima[lid] = m;
    sums[lid] = excess;
    reduce_in_workgroup(lid);
    if (lid == 0u) {
        result[0] = maxima[0];
        if (params.counts.w != 0u) {
            atomicStore(&counters[BASE_EXCESS], bitcast<u32>(sums[0].x / max(sums[0].y, 1.0)));
        }
    }
}
