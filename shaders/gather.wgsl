// Stage `gather` (CPU twin: src/cpu/gather.rs, `gather_one`): reorders a particle array into the
// sort order, dst[slot] = src[order[slot]], so that particles of one cell sit together.
//#include common/dispatch.wgsl

struct GatherParams {
    // x: particle count
    n: vec4<u32>,
}

@group(0) @binding(0) var<uniform> params: GatherParams;
@group(0) @binding(1) var<storage, read> order: array<u32>;
@group(0) @binding(2) var<storage, read> src: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> src_u32: array<u32>;
@group(0) @binding(5) var<storage, read_write> dst_u32: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.n.x) {
        return;
    }
    dst[i] = src[order[i]];
}

// The same for a u32 array (kind, id).
@compute @workgroup_size(64)
fn gather_u32(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.n.x) {
        return;
    }
    dst_u32[i] = src_u32[order[i]];
}
