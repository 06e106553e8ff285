// Stage `shift` (CPU twin: src/cpu/shift.rs): Fickian particle shifting, dr = -A h U dt grad C capped at
// 0.1 h, with the Taylor corrections rho += dr . grad rho and u += grad u . dr, then the periodic wrap.
//#include common/dispatch.wgsl
//#include common/particle.wgsl

struct ShiftParams {
    // x: A h, y: cap 0.1 h
    coefficient: vec4<f32>,
    lo: vec4<f32>,
    length: vec4<f32>,
    // x: particle count, y: bit k set when axis k is periodic
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: ShiftParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> kind: array<u32>;
@group(0) @binding(4) var<storage, read> shift_grad: array<vec4<f32>>;
// The step's time step, from the control stage (shaders/control.wgsl `clock`): y: dt, z: U, the
// largest speed of the step before. Read from storage, not copied into the parameters each step:
// copied there, lavapipe compiled shaders during the run (perf: LLVM in 3 % of a 400-step
// Taylor-Green run's samples, the run 60 % slower; session 19).
@group(0) @binding(5) var<storage, read> clock: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || kind[i] != FLUID) {
        return;
    }
    var dr = -(params.coefficient.x * clock[0].y * clock[0].z) * shift_grad[5u * i].xyz;
    let len = length(dr);
    if (len > params.coefficient.y) {
        dr = dr * (params.coefficient.y / len);
    }
    var v = vel[i];
    v.w = v.w + dot(dr, shift_grad[5u * i + 1u].xyz);
    v.x = v.x + dot(shift_grad[5u * i + 2u].xyz, dr);
    v.y = v.y + dot(shift_grad[5u * i + 3u].xyz, dr);
    v.z = v.z + dot(shift_grad[5u * i + 4u].xyz, dr);
    vel[i] = v;
    var x = pos[i].xyz + dr;
    for (var k = 0u; k < 3u; k = k + 1u) {
        if ((params.counts.y & (1u << k)) != 0u) {
            let rel = x[k] - params.lo[k];
            if (rel < 0.0) {
                x[k] = x[k] + params.length[k];
            } else if (rel >= params.length[k]) {
                x[k] = x[k] - params.length[k];
            }
        }
    }
    pos[i] = vec4<f32>(x, pos[i].w);
}
