// Stage `sponge` (CPU twin: src/cpu/sponge.rs, where the layer and its sources are explained): in the
// layer of thickness d under the open top, each fluid particle's vertical velocity and buoyancy are
// relaxed towards the ambient at rest, with the predicted w and b, after the rates pass:
//   Dw/Dt -= s(z) w,   Db/Dt -= s(z) b,   s(z) = rate ((z - (H - d)) / d)^2 above H - d.
//#include common/dispatch.wgsl
//#include common/particle.wgsl

// Whether the scene carries a buoyancy to relax (else scal and dscal are placeholders).
override BUOYANCY: bool = false;

struct SpongeParams {
    // x: bottom of the layer H - d, y: 1/d, z: rate
    layer: vec4<f32>,
    // x: slots, y: vertical axis, z: the buoyancy's place in the scalar record (0 or 1)
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: SpongeParams;
@group(0) @binding(1) var<storage, read> kind: array<u32>;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pred: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> scal: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> dscal: array<vec2<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x || kind[i] != FLUID) {
        return;
    }
    let v = params.counts.y;
    let x = (pos[i][v] - params.layer.x) * params.layer.y;
    if (x <= 0.0) {
        return;
    }
    let s = params.layer.z * x * x;
    var a = acc[i];
    a[v] = a[v] - s * pred[i][v];
    acc[i] = a;
    if (BUOYANCY) {
        let slot = params.counts.z;
        var ds = dscal[i];
        ds[slot] = ds[slot] - s * scal[i][2u + slot];
        dscal[i] = ds;
    }
}
