// Stage `buoyancy` (CPU twin: src/cpu/buoyancy.rs, where the equations are): the Boussinesq coupling
// local to each fluid particle, with the predicted w and b, after the rates pass:
//   Du/Dt += b e_z,   Db/Dt -= w N^2.
//#include common/dispatch.wgsl
//#include common/particle.wgsl

struct BuoyancyParams {
    // x: N^2
    n_squared: vec4<f32>,
    // x: slots, y: vertical axis, z: the buoyancy's place in the scalar record (0 or 1)
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: BuoyancyParams;
@group(0) @binding(1) var<storage, read> kind: array<u32>;
@group(0) @binding(2) var<storage, read> pred: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> scal: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> dscal: array<vec2<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || kind[i] != FLUID) {
        return;
    }
    let v = params.counts.y;
    let slot = params.counts.z;
    var a = acc[i];
    a[v] = a[v] + scal[i][2u + slot];
    acc[i] = a;
    var ds = dscal[i];
    ds[slot] = ds[slot] - pred[i][v] * params.n_squared.x;
    dscal[i] = ds;
}
