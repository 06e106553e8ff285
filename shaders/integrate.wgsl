// Stages `kick`, `predict` and `drift` (CPU twin: src/cpu/integrate.rs) of the kick-drift-kick
// leapfrog with predicted rates; see that file for the scheme and why the prediction is needed.
//#include common/dispatch.wgsl
//#include common/particle.wgsl

// Whether any axis is periodic (src/step/resources.rs): a scene without periodic sides compiles no wrap.
override PERIODIC: bool = true;

struct StepParams {
    // x: half dt, y: dt
    dt: vec4<f32>,
    lo: vec4<f32>,
    length: vec4<f32>,
    // x: particle count; y: bit k set when axis k is periodic; z: the vertical axis
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> step: StepParams;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> acc: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> pred: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> kind: array<u32>;
@group(0) @binding(6) var<storage, read_write> scal: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> dscal: array<vec2<f32>>;

// u += dt/2 a, rho += dt/2 Drho (fixed particles have a = 0).
@compute @workgroup_size(64)
fn kick(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= step.counts.x) {
        return;
    }
    vel[i] = vel[i] + step.dt.x * acc[i];
}

// After the first kick: u* = u_half + dt/2 a, rho* = rho_half + dt/2 Drho.
@compute @workgroup_size(64)
fn predict(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= step.counts.x) {
        return;
    }
    pred[i] = vel[i] + step.dt.x * acc[i];
}

// The same for the transported scalars (scenes with buoyancy or a tracer): phi += dt/2 Dphi.
@compute @workgroup_size(64)
fn kick_scalars(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= step.counts.x) {
        return;
    }
    let s = scal[i];
    scal[i] = vec4<f32>(s.xy + step.dt.x * dscal[i], s.zw);
}

// phi* = phi_half + dt/2 Dphi, into scal.zw.
@compute @workgroup_size(64)
fn predict_scalars(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                   @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= step.counts.x) {
        return;
    }
    let s = scal[i];
    scal[i] = vec4<f32>(s.xy, s.xy + step.dt.x * dscal[i]);
}

// x += dt u for fluid and inflow particles (fixed ones and free slots stay), wrapped into the box
// on periodic axes; outlet particles move along the vertical only.
@compute @workgroup_size(64)
fn drift(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
         @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= step.counts.x || kind[i] == FIXED || kind[i] == FREE) {
        return;
    }
    if (kind[i] == OUTLET) {
        let v = step.counts.z;
        var y = pos[i];
        y[v] = y[v] + step.dt.y * vel[i][v];
        pos[i] = y;
        return;
    }
    var x = pos[i].xyz + step.dt.y * vel[i].xyz;
    for (var k = 0u; k < 3u && PERIODIC; k = k + 1u) {
        if ((step.counts.y & (1u << k)) != 0u) {
            let rel = x[k] - step.lo[k];
            if (rel < 0.0) {
                x[k] = x[k] + step.length[k];
            } else if (rel >= step.length[k]) {
                x[k] = x[k] - step.length[k];
            }
        }
    }
    pos[i] = vec4<f32>(x, pos[i].w);
}
